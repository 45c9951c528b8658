"""Deadline statistics: how many jobs missed their deadline, and latency percentiles.

Pure bookkeeping (thread-safe appends, numpy percentiles); no clocks of its own.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DeadlineSummary:
    """Latencies of one loop, in ms. count: jobs; missed: jobs over their deadline."""

    name: str
    count: int
    missed: int
    deadline_ms: float
    p50_ms: float
    p90_ms: float
    p99_ms: float
    max_ms: float
    mean_ms: float

    @property
    def missed_fraction(self) -> float:
        return self.missed / self.count if self.count else 0.0

    def format(self) -> str:
        if not self.count:
            return f"{self.name}: no jobs"
        return (f"{self.name}: {self.count} jobs, {self.missed} missed the {self.deadline_ms:.1f} ms deadline "
                f"({self.missed_fraction:.1%}); latency p50 {self.p50_ms:.2f} ms, p90 {self.p90_ms:.2f} ms, "
                f"p99 {self.p99_ms:.2f} ms, max {self.max_ms:.2f} ms")


class DeadlineStats:
    """Collects (latency_s, deadline_s) pairs of one loop."""

    def __init__(self, name: str):
        self.name = name
        self._lock = threading.Lock()
        self._latency_s: list[float] = []
        self._missed = 0
        self._deadline_s = float("nan")

    def record(self, latency_s: float, deadline_s: float) -> bool:
        """Add one job; returns True if it missed its deadline (latency > deadline)."""
        missed = latency_s > deadline_s
        with self._lock:
            self._latency_s.append(float(latency_s))
            self._missed += int(missed)
            self._deadline_s = float(deadline_s)
        return missed

    def summary(self) -> DeadlineSummary:
        with self._lock:
            lat = np.array(self._latency_s, dtype=np.float64) * 1e3
            missed, deadline = self._missed, self._deadline_s * 1e3
        if lat.size == 0:
            nan = float("nan")
            return DeadlineSummary(self.name, 0, 0, deadline, nan, nan, nan, nan, nan)
        p50, p90, p99 = np.percentile(lat, [50, 90, 99])
        return DeadlineSummary(self.name, int(lat.size), missed, deadline, float(p50), float(p90), float(p99),
                               float(lat.max()), float(lat.mean()))
