"""Progress bars for long jobs (training, calibration, rendering, benchmarks).

tqdm on stderr when stderr is a terminal and tqdm is installed (the train,
sim and dev extras bring it); otherwise a silent stand-in with the same
methods, so logs and pipes get no bar noise and the runtime needs no tqdm.
"""
from __future__ import annotations

import sys
from typing import Any


class _Silent:
    """No-op stand-in for a tqdm bar (update, set_postfix_str, close; usable as a context manager)."""

    disable = True

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> "_Silent":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress_bar(total: int | None, desc: str, unit: str = "it", enabled: bool = True) -> Any:
    """A bar of `total` steps labelled `desc`: tqdm when stderr is a TTY, else silent.

    enabled=False always gives the silent bar. Call .update(n), .set_postfix_str(text), .close().
    """
    if not enabled or not sys.stderr.isatty():
        return _Silent()
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return _Silent()
    return tqdm(total=total, desc=desc, unit=unit, leave=False, file=sys.stderr)
