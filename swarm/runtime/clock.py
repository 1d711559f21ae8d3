"""Mission time from the supervisor's clock messages, on this host's monotonic clock.

offset = max over recent samples of (t_mission_sent - t_local_received): latency only ever makes
a sample late, so the largest offset is the best estimate. Wall clocks are never used, so hosts
with skewed clocks still agree on mission time.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable


class MissionClock:
    def __init__(self, monotonic: Callable[[], float] = time.monotonic, window: int = 64) -> None:
        self._mono = monotonic
        self._samples: deque[float] = deque(maxlen=window)
        self._offset: float | None = None

    def observe(self, t_mission: float, received_at: float | None = None) -> None:
        recv = self._mono() if received_at is None else received_at
        self._samples.append(t_mission - recv)
        self._offset = max(self._samples)

    def set_origin(self, t_mission: float = 0.0) -> None:
        """Declare the current instant to be mission time t_mission (the supervisor's own clock)."""
        self._samples.clear()
        self.observe(t_mission)

    @property
    def ready(self) -> bool:
        return self._offset is not None

    def now(self) -> float:
        if self._offset is None:
            raise RuntimeError("mission clock not synchronised yet")
        return self._mono() + self._offset

    def at(self, local: float) -> float:
        """Mission time at a monotonic instant of this host."""
        if self._offset is None:
            raise RuntimeError("mission clock not synchronised yet")
        return local + self._offset

    def local_time_of(self, t_mission: float) -> float:
        """The monotonic instant at which mission time reaches t_mission."""
        if self._offset is None:
            raise RuntimeError("mission clock not synchronised yet")
        return t_mission - self._offset
