"""Between the image callback and the worker (no rospy here): the one-slot mailbox and the rate limit.

Mailbox is image_pipeline camera_calibration's BufferQueue idea: the callback puts, the worker takes, a
frame put while one still waits replaces it (drop-oldest), so the worker always reads the newest frame and
the node never lags behind the camera (test_node.py test_frames_arriving_while_busy...).
"""
from __future__ import annotations

import threading


class Mailbox:
    """One slot, drop-oldest. put() never blocks; take() waits up to `timeout` s for an item."""

    def __init__(self):
        self._cond = threading.Condition()
        self._item = None
        self.dropped = 0            # items replaced before the worker took them

    def put(self, item) -> bool:
        """Parks item; True when it replaced one nobody took (that one is dropped and counted)."""
        with self._cond:
            replaced = self._item is not None
            if replaced:
                self.dropped += 1
            self._item = item
            self._cond.notify()
            return replaced

    def take(self, timeout: float | None = None):
        """The parked item (the slot is empty afterwards), or None when none came within timeout s."""
        with self._cond:
            if self._item is None:
                self._cond.wait(timeout)
            item, self._item = self._item, None
            return item


class RateLimit:
    """~max_rate: at most `rate` accepted calls per second over any stretch of time (plus one), without
    losing frames to jitter: a frame is due one period after the previous due time, not after the previous
    frame, with a tenth of a period of slack (a 30 Hz camera at max_rate 10 gives every third frame even
    when frames arrive a little early). rate <= 0: everything is accepted."""

    SLACK = 0.1

    def __init__(self, rate: float = 0.0):
        self._due = None
        self.set_rate(rate)

    def set_rate(self, rate: float) -> None:
        self.rate = float(rate)
        self.period = 1.0 / self.rate if self.rate > 0 else 0.0
        self._due = None

    def accept(self, now: float) -> bool:
        if self.period <= 0:
            return True
        if self._due is not None and now < self._due - self.SLACK * self.period:
            return False
        # after a pause (no frames, or a slow camera) start again from now, without a burst of credit
        base = now if self._due is None or now > self._due + self.period else self._due
        self._due = base + self.period
        return True
