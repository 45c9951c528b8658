"""`equitac bench NAME`: dispatch to the benchmark modules in equitac_sdk.bench."""
from __future__ import annotations

import argparse

# name -> module defining register(subparsers)
BENCHES = {
    "normals": "equitac_sdk.bench.normals.command",
    "circles": "equitac_sdk.bench.normals.circles",
    "reconstructor-latency": "equitac_sdk.bench.latency.reconstructor",
    "estimator": "equitac_sdk.bench.angles.estimator_accuracy",
    "estimator-latency": "equitac_sdk.bench.latency.estimator",
    "latency": "equitac_sdk.bench.latency.end_to_end",
    "batch": "equitac_sdk.bench.latency.batch",
    "stage-split": "equitac_sdk.bench.latency.stage_split",
    "angles": "equitac_sdk.bench.angles.command",
    "soak": "equitac_sdk.bench.safety.soak",
    "unknown-object": "equitac_sdk.bench.safety.unknown_object",
    "closed-loop": "equitac_sdk.bench.closed_loop.command",
    "slip": "equitac_sdk.bench.slip.command",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    from equitac_sdk.cli import register_command

    parser = subparsers.add_parser("bench", help="benchmarks (print figures, --json to save them)")
    sub = parser.add_subparsers(dest="bench", metavar="NAME")
    for name, module in BENCHES.items():
        register_command(sub, name, module, f"benchmark {name}", f"bench {name}")
