"""`equitac bench NAME`: dispatch to the benchmark modules in equitac_sdk.bench."""
from __future__ import annotations

import importlib

# name -> module defining register(subparsers)
BENCHES = {
    "normals": "equitac_sdk.bench.normals",
    "circles": "equitac_sdk.bench.circles",
    "reconstructor-latency": "equitac_sdk.bench.reconstructor_latency",
    "estimator": "equitac_sdk.bench.estimator_accuracy",
    "estimator-latency": "equitac_sdk.bench.estimator_latency",
    "latency": "equitac_sdk.bench.end_to_end_latency",
    "angles": "equitac_sdk.bench.angles",
    "closed-loop": "equitac_sdk.bench.closed_loop",
}


def register(subparsers):
    parser = subparsers.add_parser("bench", help="benchmarks (print figures, --json to save them)")
    sub = parser.add_subparsers(dest="bench", metavar="NAME")
    for name, module in BENCHES.items():
        try:
            importlib.import_module(module).register(sub)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
