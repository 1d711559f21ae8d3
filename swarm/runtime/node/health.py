"""A node's own health figures: loop period, deadline misses, delivery latency, neighbour ages."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Health:
    loop_period_s: float = 0.0  # smoothed interval between tick starts
    deadline_misses: int = 0
    degree_exceeded: int = 0  # ticks with more neighbours than the range graph's max_degree
    rx_count: int = 0
    rx_latency: deque[float] = field(default_factory=lambda: deque(maxlen=1024))
    nbr_ages: deque[float] = field(default_factory=lambda: deque(maxlen=1024))
    _last_start: float | None = None
    _stats: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    _stats_at: tuple[float, int] = (0.0, 0)

    def tick_started(self, now: float) -> None:
        if self._last_start is not None:
            dtp = now - self._last_start
            self.loop_period_s = dtp if self.loop_period_s == 0 else 0.9 * self.loop_period_s + 0.1 * dtp
        self._last_start = now

    def figures(self, now: float) -> tuple[float, float, float, float]:
        """(latency p50, p99, receive rate, neighbour-age p99), refreshed about once a second."""
        t0, n0 = self._stats_at
        if now - t0 >= 1.0:
            lat = np.asarray(self.rx_latency) if self.rx_latency else np.zeros(1)
            ages = np.asarray(self.nbr_ages) if self.nbr_ages else np.zeros(1)
            rate = (self.rx_count - n0) / (now - t0) if t0 > 0 else 0.0
            p50, p99 = np.percentile(lat, [50, 99])
            self._stats = (float(p50), float(p99), float(rate), float(np.percentile(ages, 99)))
            self._stats_at = (now, self.rx_count)
        return self._stats
