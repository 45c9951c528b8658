"""`equitac bench NAME`: dispatch to the benchmark modules in equitac_sdk.bench."""
from __future__ import annotations

import argparse

# name -> module defining register(subparsers)
BENCHES = {
    "normals": "equitac_sdk.bench.normals",
    "circles": "equitac_sdk.bench.circles",
    "reconstructor-latency": "equitac_sdk.bench.reconstructor_latency",
    "estimator": "equitac_sdk.bench.estimator_accuracy",
    "estimator-latency": "equitac_sdk.bench.estimator_latency",
    "latency": "equitac_sdk.bench.end_to_end_latency",
    "batch": "equitac_sdk.bench.batch_throughput",
    "angles": "equitac_sdk.bench.angles",
    "soak": "equitac_sdk.bench.soak",
    "unknown-object": "equitac_sdk.bench.unknown_object",
    "closed-loop": "equitac_sdk.bench.closed_loop",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    from equitac_sdk.cli import register_command

    parser = subparsers.add_parser("bench", help="benchmarks (print figures, --json to save them)")
    sub = parser.add_subparsers(dest="bench", metavar="NAME")
    for name, module in BENCHES.items():
        register_command(sub, name, module, f"benchmark {name}", f"bench {name}")
