"""Per-call correction reports of the policy wrappers, kept per calling thread.

A wrapper may be called from several threads (one per robot arm, a
monitoring thread, ...). Its `last_reports` must describe the caller's own
last call, never another thread's, so they live in thread-local storage.
"""
from __future__ import annotations

import threading


class ThreadReports:
    """The reports of the last call made by the current thread."""

    def __init__(self) -> None:
        self._local = threading.local()

    def get(self) -> list:
        return list(getattr(self._local, "reports", ()))

    def set(self, reports) -> None:
        self._local.reports = list(reports)
