"""Re-registration after a master restart.

rospy registers a node's topics and services once, at start; a restarted roscore knows nothing of them, so
a camera or subscriber started after the restart never finds the node (test_bad_input_master.py). The
watch asks the master for its pid every ~master_check_period s; when the pid changed, or the master does
not know this node, it registers every publisher, subscriber and service of this process again, the way
rospy's RegManager.start() does at start (a subscriber's answer gives it the publishers to connect to), and
sets the node's private parameters again. Connections made before the restart are kept.
"""
from __future__ import annotations

import threading

import rosgraph
import rospy
from rospy.impl import registration


class MasterWatch:
    def __init__(self, period: float, params: dict):
        self.period, self.params = float(period), params
        self.master = rosgraph.Master(rospy.get_name())
        self.pid = None
        self.reregistrations = 0
        if self.period > 0:
            threading.Thread(target=self._run, name="qrreader-master-watch", daemon=True).start()

    def _run(self):
        while not rospy.is_shutdown():
            try:
                self.check()
            except Exception as exc:  # noqa: BLE001  (the watch must outlive any master trouble)
                rospy.logwarn_throttle(60.0, "qrreader: master check failed: %s", exc)
            rospy.rostime.wallsleep(self.period)

    def check(self) -> bool:
        """True when it registered the node again."""
        try:
            pid = self.master.getPid()
        except Exception:  # noqa: BLE001  (the master is away: ask again later)
            return False
        if self.pid is not None and pid == self.pid and self._known():
            return False
        first = self.pid is None
        self.pid = pid
        if first and self._known():
            return False
        register_again()
        self._set_params()
        self.reregistrations += 1
        rospy.logwarn("qrreader: the master was restarted (pid %s): registered %s again", pid, rospy.get_name())
        return True

    def _known(self) -> bool:
        try:
            self.master.lookupNode(rospy.get_name())
            return True
        except rosgraph.MasterError:
            return False

    def _set_params(self):
        for name, value in self.params.items():
            rospy.set_param("~" + name, value)


def register_again() -> None:
    regman = next((lst for lst in registration.get_registration_listeners().listeners
                   if isinstance(lst, registration.RegManager)), None)
    if regman is None or not regman.uri:
        raise RuntimeError("rospy's registration manager is not running")
    master = rosgraph.Master(rospy.get_name())
    tm, sm = registration.get_topic_manager(), registration.get_service_manager()
    with tm.lock, sm.lock:
        pubs, subs, srvs = tm.get_publications(), tm.get_subscriptions(), sm.get_services()
    for name, data_type in pubs:
        master.registerPublisher(name, data_type, regman.uri)
    for name, data_type in subs:
        regman.publisher_update(name, master.registerSubscriber(name, data_type, regman.uri))
    for name, uri in srvs:
        master.registerService(name, uri, regman.uri)
