"""The qrreader node: camera frames in, qrreader/QRCodeArray out, never lagging behind the camera.

The subscriber callback only parks the newest frame in a one-slot mailbox; a worker thread takes it from
there, so a frame that arrives while another one waits replaces it (counted as dropped) and the node
always works on the latest frame.

Around that (README, ROS section): code poses from camera_info and TF frames (pose.py), the debug image
and rviz markers (viz.py), zbar_ros's `barcode` topic with its repeat throttling (barcode.py), lazy
processing, diagnostics (diagnostics.py) and dynamic_reconfigure (cfg/QRReader.cfg).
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
from qrreader.msg import QRCodeArray

from . import convert, diagnostics, pose, viz
from .barcode import RepeatThrottle

# Defaults of the private parameters; config/qrreader.yaml documents the same values (test_config.py).
_reconfigure_servers: dict = {}   # node name -> dynamic_reconfigure Server of this process

DEFAULTS = {
    "compressed": False,
    "backend": "auto",
    "device": "",
    "window": 0,
    "C": 10,
    "stats_period": 10.0,
    "lazy": True,
    "lazy_unsubscribe": False,
    "use_camera_info": True,
    "rectified": False,
    "code_size": 0.0,
    "code_sizes": {},
    "refine_corners": True,
    "publish_tf": True,
    "tf_frame_prefix": "qr_",
    "tf_frame_name": "payload",
    "publish_barcode": False,
    "throttle_repeated_barcodes": 0.0,
    "publish_markers": False,
    "marker_lifetime": 0.0,
}

BUFF_SIZE = 2 ** 24  # rospy's socket buffer: must hold a whole frame (1080p bgr8 is 6.2 MB)
DETECTOR = ("backend", "device", "window", "C")   # rebuilding the Reader is needed when one changes


def load_params(defaults: dict | None = None) -> dict:
    defaults = DEFAULTS if defaults is None else defaults
    return {name: rospy.get_param("~" + name, default) for name, default in defaults.items()}


def make_reader(params: dict) -> qrreader.Reader:
    return qrreader.Reader(backend=params["backend"], window=int(params["window"]) or None,
                           C=params["C"], device=params["device"] or None)


def odd_window(window: int) -> int:
    """0 stays 0 (automatic); otherwise the next odd value, at least 3."""
    window = int(window)
    if window <= 0:
        return 0
    return max(3, window | 1)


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


class QRReaderNode:
    def __init__(self, params: dict, reader: qrreader.Reader | None = None):
        self.params = dict(DEFAULTS, **params)
        p = self.params
        self.reader = reader or make_reader(p)
        self._reader_lock = threading.Lock()      # decode and Reader rebuilds (dynamic_reconfigure)
        self.bridge = CvBridge()
        self._mailbox = None
        self._cond = threading.Condition()
        self.counts = dict(received=0, processed=0, dropped=0, skipped=0, idle=0, debug=0)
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
        if p["tf_frame_name"] not in ("payload", "index"):
            raise ValueError(f"~tf_frame_name must be 'payload' or 'index', got {p['tf_frame_name']!r}")
        self.sizes = pose.CodeSizes(p["code_size"], p["code_sizes"])

        # inputs
        if p["compressed"]:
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
        self.reader.decode(np.zeros((64, 64), np.uint8))
        threading.Thread(target=self._work, name="qrreader-worker", daemon=True).start()
        self._sub_lock = threading.Lock()
        self.sub = None
        if not (p["lazy"] and p["lazy_unsubscribe"]) or self.wanted():
            self._subscribe()
        rospy.loginfo("qrreader: reading %s (%s), publishing %s; backend %s%s%s", self.input_topic,
                      self._msg_type._type, self.pub.resolved_name, self.reader.backend_name,
                      f" on {self.reader.device_name}" if self.reader.device_name else "",
                      f"; poses from {self.info_topic}" if self.info_sub and self.sizes.any else "")
        if p["lazy"]:
            threading.Thread(target=self._watch, name="qrreader-subscribers", daemon=True).start()
        self._stats_period = p["stats_period"]
        if self._stats_period > 0:
            self._last_counts = dict(self.counts)
            rospy.Timer(rospy.Duration(self._stats_period), self._log_stats)
        self._start_diagnostics()
        self._start_reconfigure()

    # ---- input ---------------------------------------------------------------------------------------
    def _subscribe(self):
        with self._sub_lock:
            if self.sub is None:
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

    def _on_frame(self, msg):
        with self._cond:
            self.counts["received"] += 1
            if self.params["lazy"] and not self.wanted():
                self.counts["idle"] += 1
                return
            if self._mailbox is not None:
                self.counts["dropped"] += 1
            self._mailbox = msg
            self._cond.notify()

    def _work(self):
        while not rospy.is_shutdown():
            with self._cond:
                if self._mailbox is None:
                    self._cond.wait(0.5)  # wake now and then to notice shutdown
                msg, self._mailbox = self._mailbox, None
            if msg is not None:
                try:
                    self.process(msg)
                except Exception:  # publishing or the extras failed: the worker must serve the next frame
                    self.counts["skipped"] += 1
                    rospy.logerr_throttle(5.0, "qrreader: failed after reading a frame (%d skipped so far)",
                                          self.counts["skipped"], exc_info=True)

    # ---- one frame -----------------------------------------------------------------------------------
    def process(self, msg):
        """Read one frame and publish its codes; a frame that cannot be read is logged and skipped."""
        try:
            image = self._to_array(msg, self.bridge)
            with self._reader_lock:
                t0 = time.perf_counter()
                codes = self.reader.decode(image)
                decode_s = time.perf_counter() - t0
            self._decode_s += decode_s
        except (convert.BadFrame, qrreader.QRReaderError) as exc:
            self.counts["skipped"] += 1
            rospy.logwarn_throttle(5.0, "qrreader: skipped a frame (%d so far): %s", self.counts["skipped"], exc)
            return
        except Exception:  # a bug or a device failure: keep serving the next frames
            self.counts["skipped"] += 1
            rospy.logerr_throttle(5.0, "qrreader: failed on a frame (%d skipped so far)", self.counts["skipped"],
                                  exc_info=True)
            return
        out = convert.codes_to_msg(codes, msg.header)
        try:
            poses = self._poses(codes, out, image, msg.header)
        except Exception:  # never lose the codes over a pose
            rospy.logerr_throttle(5.0, "qrreader: pose estimation failed", exc_info=True)
            poses = [None] * len(codes)
        # serialize once before publishing: rospy writes a message to every subscriber's socket as it
        # serializes it, and a failure half way (a string that is not UTF-8) would break those streams
        out.serialize(io.BytesIO())
        self.counts["processed"] += 1
        self.pub.publish(out)
        self._publish_extras(codes, out, poses, image, msg.header)
        stamp = msg.header.stamp
        latency = (rospy.Time.now() - stamp).to_sec() if not stamp.is_zero() else None
        self.stats.processed(latency, decode_s, len(codes))

    def _poses(self, codes, out, image, header):
        """Fills the pose fields of out.codes; returns per code (Pose, side) or None."""
        poses = [None] * len(codes)
        camera = self.camera
        if camera is None or not codes or not self.sizes.any:
            return poses
        h, w = image.shape[:2]
        if not camera.fits(w, h):
            self._warn_once("size", "qrreader: camera_info is for %dx%d images, the frames are %dx%d: no poses",
                            camera.width, camera.height, w, h, throttle=30.0)
            return poses
        if camera.frame_id and header.frame_id and camera.frame_id != header.frame_id:
            self._warn_once("frame", "qrreader: camera_info frame %r differs from the image's %r (using it anyway)",
                            camera.frame_id, header.frame_id)
        grey = image if self.params["refine_corners"] else None
        names = pose.frame_names([c.text for c in codes], self.params["tf_frame_prefix"],
                                 self.params["tf_frame_name"])
        for i, (code, m) in enumerate(zip(codes, out.codes)):
            side = self.sizes(code.text)
            if side <= 0:
                continue
            modules = 17 + 4 * code.version if code.version else 0
            p = pose.solve(code.corners, side, camera, grey=grey, modules=modules, inverted=code.inverted,
                           max_reprojection_px=max(3.0, 0.5 * code.module_size))
            if p is None:
                continue
            poses[i] = (p, side)
            m.pose_valid = True
            m.side_length = side
            pp = m.pose.pose
            pp.position.x, pp.position.y, pp.position.z = (float(v) for v in p.tvec)
            pp.orientation.x, pp.orientation.y, pp.orientation.z, pp.orientation.w = (float(v) for v in
                                                                                      p.quaternion)
            m.pose.covariance = [float(v) for v in p.covariance.ravel()]
            if self.tf is not None and header.frame_id:
                m.child_frame_id = names[i]
        return poses

    def _publish_extras(self, codes, out, poses, image, header):
        if self.tf is not None:
            transforms = [self._transform(m, header) for m in out.codes if m.pose_valid and m.child_frame_id]
            if transforms:
                self.tf.sendTransform(transforms)
            elif any(m.pose_valid for m in out.codes) and not header.frame_id:
                self._warn_once("noframe", "qrreader: the images have no frame_id: poses but no TF frames")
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
            self.counts["debug"] += 1
        if self.markers_pub is not None and _connections(self.markers_pub):
            self.markers_pub.publish(viz.markers(out, header, self.params["marker_lifetime"]))

    @staticmethod
    def _transform(m, header):
        from geometry_msgs.msg import TransformStamped

        t = TransformStamped()
        t.header.stamp = header.stamp
        t.header.frame_id = header.frame_id
        t.child_frame_id = m.child_frame_id
        p = m.pose.pose
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = \
            p.position.x, p.position.y, p.position.z
        t.transform.rotation = p.orientation
        return t

    def _warn_once(self, key, fmt, *args, throttle=None):
        if throttle is not None:
            rospy.logwarn_throttle(throttle, fmt, *args)
        elif key not in self._warned:
            self._warned.add(key)
            rospy.logwarn(fmt, *args)

    # ---- statistics, diagnostics, reconfiguration ------------------------------------------------------
    def _log_stats(self, _event):
        now = dict(self.counts)
        delta = {k: now[k] - self._last_counts.get(k, 0) for k in now}
        if delta["received"] or delta["skipped"]:
            ms = 1000.0 * self._decode_s / max(delta["processed"], 1)
            rospy.loginfo("qrreader: last %.0f s: %d frames received, %d processed (%.1f ms each), "
                          "%d dropped (newer frame arrived), %d skipped (unreadable), %d ignored (no subscribers)",
                          self._stats_period, delta["received"], delta["processed"], ms, delta["dropped"],
                          delta["skipped"], delta["idle"])
        self._last_counts = now
        self._decode_s = 0.0

    def _start_diagnostics(self):
        import diagnostic_updater

        self.updater = diagnostic_updater.Updater()
        self.updater.setHardwareID(self.reader.device_name or "cpu")
        self.updater.add("reader", self._diagnose)
        rospy.Timer(rospy.Duration(0.25), self._update_diagnostics)

    def _update_diagnostics(self, _event):
        # the updater reads a parameter from the master: while the master is away that raises, and an
        # exception would end the Timer thread (no /diagnostics for good)
        try:
            self.updater.update()
        except Exception as exc:  # noqa: BLE001
            rospy.logwarn_throttle(30.0, "qrreader: diagnostics not updated: %s", exc)

    def camera_info_state(self) -> str:
        if self.camera is not None:
            sizes = "no code size set: no poses" if not self.sizes.any else "poses on"
            return f"{self.camera.width}x{self.camera.height} from {self.info_topic} ({sizes})"
        return self._camera_problem

    def _diagnose(self, stat):
        with self._cond:
            counts = dict(self.counts)
        now, start, lat_max = self.stats.snapshot(time.monotonic(), counts)
        reader = self.reader
        status = diagnostics.evaluate(
            now, start, lat_max, backend=reader.backend_name,
            requested=getattr(reader, "requested_backend", self.params["backend"]), device=reader.device_name,
            input_topic=self.input_topic, wanted=self.wanted(), camera_info=self.camera_info_state())
        stat.summary(status.level, status.message)
        for k, v in status.values.items():
            stat.add(k, v)
        self.updater.setHardwareID(reader.device_name or "cpu")
        return stat

    def _start_reconfigure(self):
        from dynamic_reconfigure.server import Server

        from qrreader.cfg import QRReaderConfig

        # one server per namespace and process: a second node object in the same process (tests) takes
        # the namespace over instead of failing on "service already registered"
        old = _reconfigure_servers.pop(rospy.get_name(), None)
        if old is not None:
            old.set_service.shutdown("replaced")
            old.descr_topic.unregister()
            old.update_topic.unregister()
        self.reconfigure = Server(QRReaderConfig, self._on_reconfigure)
        _reconfigure_servers[rospy.get_name()] = self.reconfigure

    def _on_reconfigure(self, config, level):
        """dynamic_reconfigure: a new Reader (built and warmed up under the reader lock, so no frame sees a
        half-made one) when a detector parameter changed; on failure the old one stays and so do the old
        values, which the server then reports back."""
        config.window = odd_window(config.window)
        detector = {k: config[k] for k in DETECTOR}
        if any(detector[k] != self.params[k] for k in DETECTOR):
            try:
                with self._reader_lock:
                    new = make_reader(dict(self.params, **detector))
                    new.decode(np.zeros((64, 64), np.uint8))
                    self.reader = new
                self.params.update(detector)
                rospy.loginfo("qrreader: reconfigured: backend %s%s, window %s, C %s", new.backend_name,
                              f" on {new.device_name}" if new.device_name else "", config.window or "auto",
                              config.C)
            except (qrreader.QRReaderError, ValueError) as exc:
                rospy.logerr("qrreader: cannot reconfigure the reader (%s); keeping %s", exc,
                             ", ".join(f"{k}={self.params[k]!r}" for k in DETECTOR))
                for k in DETECTOR:
                    config[k] = self.params[k]
        if config.throttle_repeated_barcodes != self.params["throttle_repeated_barcodes"]:
            self.params["throttle_repeated_barcodes"] = config.throttle_repeated_barcodes
            self.throttle.set_period(config.throttle_repeated_barcodes)
        if config.code_size != self.params["code_size"]:
            self.params["code_size"] = config.code_size
            self.sizes = pose.CodeSizes(config.code_size, self.params["code_sizes"])
        return config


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
