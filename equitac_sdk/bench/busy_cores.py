"""Busy cores beside a benchmark: what a robot computer that also runs the policy looks like.

Why: the SDK promises one core, and a stage that quietly uses every core
(a BLAS call above the library's threading threshold, with worker threads
that spin) looks fine on an idle machine and doubles correct() as soon as the
other core is busy. `equitac bench latency --busy-cores N` measures that case.
"""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import time


def _spin(stop_at_s: float) -> None:  # pragma: no cover - runs in a child process
    x = 0
    while time.monotonic() < stop_at_s:
        x += 1


@contextlib.contextmanager
def busy_cores(n: int, max_s: float = 3600.0):
    """Keep n other processes spinning (pure Python, no memory) for the duration of the block.

    Each child also stops by itself after max_s, so an interrupted benchmark leaves nothing behind.
    n = 0 is a no-op.
    """
    if n < 0:
        raise ValueError(f"busy cores n is {n}; expected 0 or more")
    ctx = mp.get_context("spawn")  # no fork of a process that holds onnxruntime sessions
    procs = [ctx.Process(target=_spin, args=(time.monotonic() + max_s,), daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        yield procs
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.join(timeout=5)
