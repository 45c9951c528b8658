"""Benchmarks: each prints its figures and can write them as JSON (--json PATH).

Speed and accuracy targets live here, not in unit tests. One subpackage per
benchmark (angles, closed_loop, latency, normals, safety), each with its
protocol, runner, schema, tables and plots side by side; the pieces they share
sit here once: report (machine info, tables, JSON), metrics (angle errors),
stats (Wilson intervals). Each command module defines `register(subparsers)`;
`equitac bench NAME` runs it (see equitac_sdk.cli.bench).
"""
