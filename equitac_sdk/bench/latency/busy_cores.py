"""Busy cores beside a benchmark: what a robot computer that also runs the policy looks like.

Why: the SDK promises one core, and a stage that quietly uses every core
(a BLAS call above the library's threading threshold, with worker threads
that spin) looks fine on an idle machine and doubles correct() as soon as the
other core is busy. `equitac bench latency --busy-cores N` measures that case.
"""
from __future__ import annotations

import contextlib
import subprocess
import sys

from equitac_sdk.errors import ConfigError

# A bare interpreter that counts until its deadline: no imports, no memory, no re-import of the
# caller's __main__ (multiprocessing's spawn would run an unguarded script again in every child).
_SPIN = "import time\nend = time.monotonic() + {max_s}\nx = 0\nwhile time.monotonic() < end:\n    x += 1\n"


@contextlib.contextmanager
def busy_cores(n: int, max_s: float = 3600.0):
    """Keep n other processes spinning for the duration of the block; yields their Popen objects.

    Each child also stops by itself after max_s, so an interrupted benchmark leaves nothing behind.
    n = 0 is a no-op.
    """
    if n < 0:
        raise ConfigError(f"busy cores n is {n}; expected 0 or more (--busy-cores N)")
    procs = [subprocess.Popen([sys.executable, "-c", _SPIN.format(max_s=float(max_s))],
                              stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL) for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
