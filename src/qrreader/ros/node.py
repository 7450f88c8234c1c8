"""The qrreader node: camera frames in, qrreader/QRCodeArray out, never lagging behind the camera.

The subscriber callback only counts, applies ~max_rate and parks the newest frame in a one-slot mailbox
(mailbox.py); a worker thread takes it from there and runs process(): convert, detect, publish. A frame
that arrives while another one waits replaces it (counted as dropped).

Around that (README, ROS section): parameters (params.py, the one table), code poses and TF frames
(posing.py, qrreader.pose), the debug image and rviz markers (viz.py), zbar_ros's `barcode` topic
(barcode.py), lazy processing, diagnostics and dynamic_reconfigure (upkeep.py) and re-registration after
a master restart (master.py).
"""
from __future__ import annotations

import io
import logging
import threading
import time

import numpy as np
import rosgraph.names
import rospy
from cv_bridge import CvBridge
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

import qrreader
from qrreader import pose
from qrreader.msg import QRCodeArray

from . import convert, diagnostics, posing, viz
from .barcode import RepeatThrottle
from .mailbox import Mailbox, RateLimit
from .master import MasterWatch
from .params import DEFAULTS, DETECTOR, check_choices, make_reader
from .upkeep import Upkeep

__all__ = ["DEFAULTS", "DETECTOR", "QRReaderNode", "load_params", "make_reader", "main"]

BUFF_SIZE = 2 ** 24  # rospy's socket buffer: must hold a whole frame (1080p bgr8 is 6.2 MB)
COUNTS = ("received", "processed", "dropped", "limited", "skipped", "idle", "debug", "cut_short")


def load_params(defaults: dict | None = None) -> dict:
    defaults = DEFAULTS if defaults is None else defaults
    return {name: rospy.get_param("~" + name, default) for name, default in defaults.items()}


def transport(params: dict) -> str:
    """~image_transport, with ~compressed: true as its older alias."""
    return "compressed" if params["compressed"] else params["image_transport"]


def _connections(pub) -> int:
    try:
        return pub.get_num_connections() if pub is not None else 0
    except AttributeError:  # unregistered
        return 0


class _Wake(rospy.SubscribeListener):
    """Wakes the subscription watcher when a subscriber comes or goes."""

    def __init__(self, event: threading.Event):
        super().__init__()
        self.event = event

    def peer_subscribe(self, topic_name, topic_publish, peer_publish):
        self.event.set()

    def peer_unsubscribe(self, topic_name, num_peers):
        self.event.set()


class QRReaderNode(Upkeep):
    def __init__(self, params: dict, reader: qrreader.Reader | None = None):
        self.params = dict(DEFAULTS, **params)
        p = self.params
        check_choices(p)
        self.reader = reader or make_reader(p)
        # the compiled stages before the first frame (a cold cache: the first start after an install, ~25 s)
        try:
            self.warm_up_s = qrreader.warm_up(self.reader)
        except Exception as exc:  # noqa: BLE001 - a reader that cannot read its warm-up code still starts
            self.warm_up_s = None
            rospy.logwarn("qrreader: the warm-up failed (%s); the first frames may be slow", exc)
        self._reader_lock = threading.Lock()      # decode and Reader rebuilds (dynamic_reconfigure)
        # workers 2..n: a Reader and a lock each (a Reader holds one frame's state); worker 0 uses self.reader
        self.extra_readers = [[make_reader(p), threading.Lock()] for _ in range(int(p["workers"]) - 1)]
        self.bridge = CvBridge()
        self.mailbox = Mailbox()
        self.rate_limit = RateLimit(p["max_rate"])
        self._count_lock = threading.Lock()
        self.counts = dict.fromkeys(COUNTS, 0)
        self._decode_s = 0.0
        self.stats = diagnostics.Stats()
        self._wake = threading.Event()
        listener = _Wake(self._wake)

        # outputs
        self.pub = rospy.Publisher("qr_codes", QRCodeArray, queue_size=10, subscriber_listener=listener)
        self.debug_pub = rospy.Publisher("~debug_image", Image, queue_size=1, subscriber_listener=listener)
        self.barcode_pub = None
        self.throttle = RepeatThrottle(p["throttle_repeated_barcodes"])
        if p["publish_barcode"]:
            from std_msgs.msg import String
            self._String = String
            self.barcode_pub = rospy.Publisher("barcode", String, queue_size=10, subscriber_listener=listener)
        self.markers_pub = None
        if p["publish_markers"]:
            from visualization_msgs.msg import MarkerArray
            self.markers_pub = rospy.Publisher("~markers", MarkerArray, queue_size=1,
                                               subscriber_listener=listener)
        self.tf = None
        if p["publish_tf"]:
            import tf2_ros
            self.tf = tf2_ros.TransformBroadcaster()
        self.sizes = pose.CodeSizes(p["code_size"], p["code_sizes"])
        self.tf_scope = rospy.get_name().strip("/") + "/" if p["tf_frame_scope"] == "node" else ""

        # inputs
        if transport(p) == "compressed":
            # Debian has no compressed image_transport plugin: subscribe <image>/compressed directly,
            # after remapping `image` (as image_transport names it).
            self.input_topic, self._msg_type = rospy.resolve_name("image") + "/compressed", CompressedImage
            self._to_array = convert.compressed_to_array
        else:
            self.input_topic, self._msg_type = rospy.resolve_name("image"), Image
            self._to_array = convert.image_to_array
        self.camera = None
        self._camera_problem = "not subscribed (~use_camera_info false)"
        self.info_sub = None
        if p["use_camera_info"]:
            self._camera_problem = "none received yet"
            self.info_topic = camera_info_topic()
            self.info_sub = rospy.Subscriber(self.info_topic, CameraInfo, self._on_camera_info, queue_size=1)
        self._warned = set()

        # Builds the OpenCL program now, not on the first camera frame (which would then wait for it).
        for r in [self.reader] + [r for r, _ in self.extra_readers]:
            r.decode(np.zeros((64, 64), np.uint8))
        for i in range(1 + len(self.extra_readers)):
            threading.Thread(target=self._work, args=(i,), name=f"qrreader-worker-{i}", daemon=True).start()
        self._sub_lock = threading.Lock()
        self.sub = None
        self.last_frame = time.monotonic()       # or the last (re)subscription: ~frame_timeout counts from it
        if not (p["lazy"] and p["lazy_unsubscribe"]) or self.wanted():
            self._subscribe()
        rospy.loginfo("qrreader: reading %s (%s), publishing %s; backend %s%s%s", self.input_topic,
                      self._msg_type._type, self.pub.resolved_name, self.reader.backend_name,
                      f" on {self.reader.device_name}" if self.reader.device_name else "",
                      f"; poses from {self.info_topic}" if self.info_sub and self.sizes.any else "")
        if p["lazy"]:
            threading.Thread(target=self._watch, name="qrreader-subscribers", daemon=True).start()
        self._start_upkeep()
        self.master_watch = MasterWatch(p["master_check_period"], self.params)

    # ---- input ---------------------------------------------------------------------------------------
    def _subscribe(self):
        with self._sub_lock:
            if self.sub is None:
                self.last_frame = time.monotonic()
                self.sub = rospy.Subscriber(self.input_topic, self._msg_type, self._on_frame, queue_size=1,
                                            buff_size=BUFF_SIZE, tcp_nodelay=True)

    def _unsubscribe(self):
        with self._sub_lock:
            if self.sub is not None:
                self.sub.unregister()
                self.sub = None

    def wanted(self) -> bool:
        """Somebody consumes an output: qr_codes, barcode, ~debug_image, ~markers, or /tf when poses can be
        made (camera_info used and a code size set)."""
        n = sum(_connections(pub) for pub in (self.pub, self.barcode_pub, self.debug_pub, self.markers_pub))
        if self.tf is not None and self.info_sub is not None and self.sizes.any:
            n += _connections(self.tf.pub_tf)
        return n > 0

    def _watch(self):
        """Lazy processing: logs when processing stops / resumes; with ~lazy_unsubscribe also drops and
        re-makes the image subscription. Woken by (un)subscribing peers, and polls /tf once a second."""
        was = None
        while not rospy.is_shutdown():
            now = self.wanted()
            if now != was:
                if now:
                    self._subscribe()
                    if was is not None:
                        rospy.loginfo("qrreader: a subscriber came: processing frames again")
                else:
                    rospy.loginfo("qrreader: nobody subscribes to an output: not processing frames%s",
                                  " (unsubscribed from the image)" if self.params["lazy_unsubscribe"] else "")
                    if self.params["lazy_unsubscribe"]:
                        self._unsubscribe()
                was = now
            self._wake.wait(1.0)
            self._wake.clear()

    def _on_camera_info(self, info):
        try:
            self.camera = pose.CameraModel.from_camera_info(info, rectified=self.params["rectified"])
            self._camera_problem = ""
        except ValueError as exc:
            self.camera = None
            self._camera_problem = str(exc)
            rospy.logwarn_throttle(30.0, "qrreader: %s: %s; no poses", self.info_topic, exc)

    def _count(self, key: str, n: int = 1) -> None:
        with self._count_lock:
            self.counts[key] += n

    def _on_frame(self, msg):
        """The image callback: skip when nobody listens or beyond ~max_rate, else park for the worker."""
        now = time.monotonic()
        self.last_frame = now
        self._count("received")
        if self.params["lazy"] and not self.wanted():
            self._count("idle")
        elif not self.rate_limit.accept(now):
            self._count("limited")
        elif self.mailbox.put(msg):
            self._count("dropped")

    def _work(self, worker: int = 0):
        while not rospy.is_shutdown():
            msg = self.mailbox.take(0.5)  # wake now and then to notice shutdown
            if msg is None:
                continue
            try:
                self.process(msg, worker)
            except Exception:  # publishing or the extras failed: the worker must serve the next frame
                self._count("skipped")
                rospy.logerr_throttle(5.0, "qrreader: failed after reading a frame (%d skipped so far)",
                                      self.counts["skipped"], exc_info=True)

    # ---- one frame: convert, detect, publish ----------------------------------------------------------
    def process(self, msg, worker: int = 0):
        """Read one frame and publish its codes; a frame that cannot be read is logged and skipped."""
        image = self._convert(msg)
        got = self._detect(image, worker) if image is not None else None
        if got is not None:
            self._publish(msg, image, *got)

    def slot(self, worker: int):
        """(Reader, its lock) of a worker: worker 0's is self.reader (replaced by dynamic_reconfigure)."""
        return (self.reader, self._reader_lock) if worker == 0 else tuple(self.extra_readers[worker - 1])

    def _convert(self, msg):
        try:
            return self._to_array(msg, self.bridge)
        except convert.BadFrame as exc:
            self._skip("skipped a frame", exc)
        except Exception:  # a bug in a conversion: keep serving the next frames
            self._skip("failed on a frame", None)
        return None

    def _detect(self, image, worker: int = 0):
        """(codes, seconds the decode took), or None when the frame could not be read."""
        try:
            reader, lock = self.slot(worker)
            with lock:
                t0 = time.perf_counter()
                codes = reader.decode(image)
                decode_s = time.perf_counter() - t0
                stats = getattr(reader, "last_stats", None)
        except qrreader.QRReaderError as exc:
            self._skip("skipped a frame", exc)
            return None
        except Exception:  # a bug or a device failure: keep serving the next frames
            self._skip("failed on a frame", None)
            return None
        with self._count_lock:
            self._decode_s += decode_s
        if getattr(stats, "cut_short", False):     # the reader's deadline stopped it (stats.FrameStats)
            self._count("cut_short")
        return codes, decode_s

    def _skip(self, what, exc):
        self._count("skipped")
        if exc is None:
            rospy.logerr_throttle(5.0, "qrreader: %s (%d skipped so far)", what, self.counts["skipped"],
                                  exc_info=True)
        else:
            rospy.logwarn_throttle(5.0, "qrreader: %s (%d so far): %s", what, self.counts["skipped"], exc)

    def _publish(self, msg, image, codes, decode_s=0.0):
        out = convert.codes_to_msg(codes, msg.header)
        try:
            poses = posing.fill_poses(self, codes, out, image, msg.header)
        except Exception:  # never lose the codes over a pose
            rospy.logerr_throttle(5.0, "qrreader: pose estimation failed", exc_info=True)
            poses = [None] * len(codes)
        # serialize once before publishing: rospy writes a message to every subscriber's socket as it
        # serializes it, and a failure half way (a string that is not UTF-8) would break those streams
        out.serialize(io.BytesIO())
        self._count("processed")
        self.pub.publish(out)
        self._publish_extras(codes, out, poses, image, msg.header)
        stamp = msg.header.stamp
        latency = (rospy.Time.now() - stamp).to_sec() if not stamp.is_zero() else None
        self.stats.processed(latency, decode_s, len(codes))

    def _publish_extras(self, codes, out, poses, image, header):
        if self.tf is not None:
            transforms = [posing.transform(m, header) for m in out.codes if m.pose_valid and m.child_frame_id]
            if transforms:
                self.tf.sendTransform(transforms)
            elif any(m.pose_valid for m in out.codes) and not header.frame_id:
                self.warn_once("noframe", "qrreader: the images have no frame_id: poses but no TF frames")
        if self.barcode_pub is not None:
            now = rospy.get_time()
            for code in codes:
                if self.throttle.allow(code.text, now):
                    self.barcode_pub.publish(self._String(data=code.text))
        if _connections(self.debug_pub):
            debug = viz.draw_debug(image, codes, poses, self.camera)
            dmsg = self.bridge.cv2_to_imgmsg(debug, "bgr8")
            dmsg.header = header
            self.debug_pub.publish(dmsg)
            self._count("debug")
        if self.markers_pub is not None and _connections(self.markers_pub):
            self.markers_pub.publish(viz.markers(out, header, self.params["marker_lifetime"]))

    def warn_once(self, key, fmt, *args, throttle=None):
        if throttle is not None:
            rospy.logwarn_throttle(throttle, fmt, *args)
        elif key not in self._warned:
            self._warned.add(key)
            rospy.logwarn(fmt, *args)


def camera_info_topic() -> str:
    """`camera_info` when it is remapped, else the camera_info beside the image topic (image_transport's
    rule: /camera/image_raw -> /camera/camera_info)."""
    own = rosgraph.names.ns_join(rospy.get_namespace(), "camera_info")
    if own in rospy.names.get_resolved_mappings():
        return rospy.resolve_name("camera_info")
    return rosgraph.names.ns_join(rosgraph.names.namespace(rospy.resolve_name("image")), "camera_info")


class _RospyHandler(logging.Handler):
    """The library's Python logging (e.g. its NumPy-fallback warning) into rospy: console and /rosout."""

    _LOG = ((logging.ERROR, rospy.logerr), (logging.WARNING, rospy.logwarn), (logging.INFO, rospy.loginfo))

    def emit(self, record):
        try:
            text = self.format(record)
            next((log for level, log in self._LOG if record.levelno >= level), rospy.logdebug)(text)
        except Exception:
            self.handleError(record)


def forward_library_logging() -> None:
    """rospy.init_node reconfigures logging and disables the loggers made before it, among them the
    library's "qrreader" logger: enable it again and send it through rospy."""
    log = logging.getLogger("qrreader")
    log.disabled = False
    if not any(isinstance(h, _RospyHandler) for h in log.handlers):
        log.addHandler(_RospyHandler())
    log.propagate = False
    if log.level == logging.NOTSET:
        log.setLevel(logging.INFO)


def main(argv=None, name: str = "qrreader", defaults: dict | None = None):
    """defaults: the node's parameter defaults (barcode_reader_node changes a few)."""
    rospy.init_node(name, argv=argv)
    forward_library_logging()
    try:
        QRReaderNode(load_params(dict(DEFAULTS, **(defaults or {}))))
    except (qrreader.QRReaderError, ValueError) as exc:  # bad parameters, no usable backend
        rospy.logfatal("qrreader: %s", exc)
        raise SystemExit(1)
    rospy.spin()
