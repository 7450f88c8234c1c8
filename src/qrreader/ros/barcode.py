"""zbar_ros compatibility: the `barcode` std_msgs/String topic and its repeat throttling (no rospy here)."""
from __future__ import annotations


class RepeatThrottle:
    """zbar_ros's `throttle_repeated_barcodes`: a payload published at time t is not published again
    before t + period (seconds); seeing it in between does not extend that. period <= 0: always publish.
    Times are whatever clock the caller passes (the node uses ROS time, as zbar_ros does)."""

    def __init__(self, period: float = 0.0):
        self.period = float(period)
        self._until: dict[str, float] = {}

    def allow(self, payload: str, now: float) -> bool:
        if self.period <= 0:
            return True
        until = self._until.get(payload)
        if until is not None and now <= until:
            return False
        self._until[payload] = now + self.period
        if len(self._until) > 1000:          # forget expired payloads (zbar_ros cleans every 10 s)
            self._until = {k: v for k, v in self._until.items() if v >= now}
        return True

    def set_period(self, period: float) -> None:
        self.period = float(period)
        if self.period <= 0:
            self._until.clear()
