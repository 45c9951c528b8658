"""Shared output of benchmarks: latency statistics, a printed table, optional JSON."""
from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np


def latency_stats_ms(samples_s) -> dict:
    """p50 / p90 / p99 / mean / max in ms of a sequence of durations in s."""
    ms = np.asarray(samples_s, dtype=np.float64) * 1e3
    return {
        "n": int(ms.size),
        "p50_ms": float(np.percentile(ms, 50)),
        "p90_ms": float(np.percentile(ms, 90)),
        "p99_ms": float(np.percentile(ms, 99)),
        "mean_ms": float(ms.mean()),
        "max_ms": float(ms.max()),
    }


def time_call(fn, repeats: int, warmup: int = 5) -> dict:
    """Run fn() warmup + repeats times; latency_stats_ms of the timed repeats."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return latency_stats_ms(samples)


def cpu_model() -> str:
    """The CPU's model name (Linux /proc/cpuinfo), else platform.processor(): timings differ ~2x between machines."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cpu_flags() -> list[str]:
    """The CPU features int8 and fp32 speed depend on, as Linux names them (avx2, avx512f, avx512_vnni, avx_vnni,
    amx_int8); [] where /proc/cpuinfo is not readable. Without VNNI, int8 products run through saturating 16-bit adds."""
    wanted = ("avx2", "avx512f", "avx512_vnni", "avx_vnni", "amx_int8")
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("flags"):
                have = set(line.split(":", 1)[1].split())
                return [f for f in wanted if f in have]
    except OSError:
        pass
    return []


def machine_kind() -> str:
    """The CPU model and its vector features in one line, e.g. 'AMD EPYC (avx2)': what docs name beside a timing."""
    flags = cpu_flags()
    return f"{cpu_model()} ({', '.join(flags)})" if flags else cpu_model()


def load_average() -> list[float]:
    """1 / 5 / 15 min load average ([] where the OS has none): a loaded machine makes timings meaningless."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except (AttributeError, OSError):
        return []


def environment() -> dict:
    """Where the figures were measured (str -> str: the bench schemas store it as such)."""
    import onnxruntime

    return {
        "date": time.strftime("%Y-%m-%d"),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model(),
        "cpu_flags": " ".join(cpu_flags()),
        "cpu_count": str(os.cpu_count() or 0),
        "load_average": " ".join(f"{v:.2f}" for v in load_average()),  # all values str (schemas keep dict[str, str])
        "numpy": np.__version__,
        "onnxruntime": onnxruntime.__version__,
    }


def print_table(title: str, header: list, rows: list) -> None:
    """Fixed-width table on stdout."""
    cells = [[str(c) for c in header]] + [[f"{c:.2f}" if isinstance(c, float) else str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    print(f"\n{title}")
    for j, r in enumerate(cells):
        print("  " + "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))))
        if j == 0:
            print("  " + "  ".join("-" * w for w in widths))


def write_json(path, payload: dict) -> None:
    """Write payload plus the environment to path (parents created)."""
    if path is None:
        return
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps({"environment": environment(), **payload}, indent=2))
    print(f"wrote {p}")
