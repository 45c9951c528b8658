"""Benchmarks: each prints its figures and can write them as JSON (--json PATH).

Speed and accuracy targets live here, not in unit tests. Each module defines
`register(subparsers)`; `equitac bench NAME` runs it (see equitac_sdk.cli.bench).
"""
