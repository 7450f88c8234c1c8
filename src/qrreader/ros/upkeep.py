"""The node's upkeep beside the frames: the periodic stats log line, /diagnostics (rules in diagnostics.py)
and dynamic_reconfigure (cfg/QRReader.cfg, from params.py). A mixin of QRReaderNode (node.py)."""
from __future__ import annotations

import threading
import time
from typing import Optional

import numpy as np
import rospy

import qrreader
from qrreader import pose

from . import diagnostics
from .barcode import RepeatThrottle
from .mailbox import RateLimit
from .params import DETECTOR, RECONFIGURE, make_reader, odd_window

_reconfigure_servers: dict = {}   # node name -> dynamic_reconfigure Server of this process
TYPE_CHECK_S = 2.0                # how often the master is asked for the image topic's type


class Upkeep:
    """The upkeep of a QRReaderNode. What it reads and sets of the node is the interface below, and only that
    (test_node_health.py: it uses no other, and a node sets each)."""
    params: dict                       # the node's parameters; reconfigure updates them
    counts: dict                       # frame counters (node.COUNTS), read and reset under _count_lock
    _count_lock: threading.Lock
    _decode_s: float                   # seconds spent decoding since the last stats line, under _count_lock
    reader: qrreader.Reader            # worker 0's; replaced under _reader_lock on a reconfigure
    _reader_lock: threading.Lock
    extra_readers: list                # [Reader, Lock] of workers 2..n
    stats: diagnostics.Stats           # latency and rate windows
    camera: Optional[pose.CameraModel]  # from the camera_info topic, once one came (None: not yet)
    _camera_problem: str               # why there is no camera model
    info_topic: str
    sizes: pose.CodeSizes
    input_topic: str                   # the image topic, resolved
    _msg_type: type                    # its message class (Image or CompressedImage)
    sub: Optional[rospy.Subscriber]    # None while nobody subscribes to the outputs (~lazy)
    last_frame: float                  # time.monotonic() of the last frame received
    throttle: RepeatThrottle
    rate_limit: RateLimit

    def wanted(self) -> bool:          # the node's: whether anybody subscribes to an output
        raise NotImplementedError

    def _start_upkeep(self):
        self._stats_period = self.params["stats_period"]
        if self._stats_period > 0:
            self._last_counts = dict(self.counts)
            rospy.Timer(rospy.Duration(self._stats_period), self._log_stats)
        self._topic_type, self._type_checked = "", -TYPE_CHECK_S
        self._start_diagnostics()
        self._start_reconfigure()

    # ---- statistics -----------------------------------------------------------------------------------
    def _log_stats(self, _event):
        with self._count_lock:             # the workers add to both while this reads and resets them
            now = dict(self.counts)
            decode_s, self._decode_s = self._decode_s, 0.0
        delta = {k: now[k] - self._last_counts.get(k, 0) for k in now}
        if delta["received"] or delta["skipped"]:
            ms = 1000.0 * decode_s / max(delta["processed"], 1)
            rospy.loginfo("qrreader: last %.0f s: %d frames received, %d processed (%.1f ms each), "
                          "%d dropped (newer frame arrived), %d skipped (unreadable), %d ignored (no subscribers), "
                          "%d over max_rate", self._stats_period, delta["received"], delta["processed"], ms,
                          delta["dropped"], delta["skipped"], delta["idle"], delta["limited"])
        self._last_counts = now

    # ---- diagnostics ----------------------------------------------------------------------------------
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

    def input_topic_type(self) -> str:
        """The image topic's type as the master knows it from its publishers ("" when nobody publishes or
        the master is away); asked every TYPE_CHECK_S s. A publisher of another type only logs the mismatch
        on its own side, so this is how the node can tell (diagnostics ERROR)."""
        now = time.monotonic()
        if now - self._type_checked >= TYPE_CHECK_S:
            self._type_checked = now
            try:
                topics = dict(rospy.get_published_topics())
                self._topic_type = topics.get(self.input_topic, "")
            except Exception:  # noqa: BLE001  (master away: keep the last answer)
                pass
        return self._topic_type

    def _diagnose(self, stat):
        with self._count_lock:
            counts = dict(self.counts)
        mono = time.monotonic()
        now, start, lat_max = self.stats.snapshot(mono, counts)
        reader = self.reader
        status = diagnostics.evaluate(
            now, start, lat_max, backend=reader.backend_name,
            requested=getattr(reader, "requested_backend", self.params["backend"]), device=reader.device_name,
            device_requested=self.params.get("device", ""),
            input_topic=self.input_topic, wanted=self.wanted(), camera_info=self.camera_info_state(),
            expected_type=self._msg_type._type, topic_type=self.input_topic_type(),
            since_frame=mono - self.last_frame if self.sub is not None else None,
            frame_timeout=self.params["frame_timeout"], max_rate=self.params["max_rate"])
        stat.summary(status.level, status.message)
        for k, v in status.values.items():
            stat.add(k, v)
        self.updater.setHardwareID(reader.device_name or "cpu")
        return stat

    # ---- dynamic_reconfigure --------------------------------------------------------------------------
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
        # the server starts from the parameter server's values: give it the node's own (a node object made
        # with parameters in code, test_node_health.py test_max_rate...)
        for p in RECONFIGURE:
            rospy.set_param("~" + p.name, self.params[p.name])
        self.reconfigure = Server(QRReaderConfig, self._on_reconfigure)
        _reconfigure_servers[rospy.get_name()] = self.reconfigure

    def _on_reconfigure(self, config, level):
        """dynamic_reconfigure: a new Reader (built and warmed up under the reader lock, so no frame sees a
        half-made one) when a detector parameter changed; on failure the old one stays and so do the old
        values, which the server then reports back. The other parameters apply to the next frame."""
        config.window = odd_window(config.window)
        detector = {k: config[k] for k in DETECTOR}
        if any(detector[k] != self.params[k] for k in DETECTOR):
            try:
                with self._reader_lock:
                    new = make_reader(dict(self.params, **detector))
                    new.decode(np.zeros((64, 64), np.uint8))
                    self.reader = new
                for slot in self.extra_readers:        # the other workers' (~workers), each under its lock
                    r = make_reader(dict(self.params, **detector))
                    r.decode(np.zeros((64, 64), np.uint8))
                    with slot[1]:
                        slot[0] = r
                self.params.update(detector)
                rospy.loginfo("qrreader: reconfigured: effort %s, deadline %s, backend %s%s, window %s, C %s",
                              new.options.effort, f"{new.options.deadline_ms:g} ms" if new.options.deadline_ms else "none",
                              new.backend_name, f" on {new.device_name}" if new.device_name else "",
                              config.window or "auto", config.C)
            except (qrreader.QRReaderError, ValueError) as exc:
                rospy.logerr("qrreader: cannot reconfigure the reader (%s); keeping %s", exc,
                             ", ".join(f"{k}={self.params[k]!r}" for k in DETECTOR))
                for k in DETECTOR:
                    config[k] = self.params[k]
        changed = {k: config[k] for k in config if k in self.params and k not in DETECTOR
                   and config[k] != self.params[k]}
        self.params.update(changed)
        if "throttle_repeated_barcodes" in changed:
            self.throttle.set_period(config.throttle_repeated_barcodes)
        if "code_size" in changed:
            self.sizes = pose.CodeSizes(config.code_size, self.params["code_sizes"])
        if "max_rate" in changed:
            self.rate_limit.set_rate(config.max_rate)
        return config
