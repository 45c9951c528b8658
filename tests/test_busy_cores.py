"""`bench latency --busy-cores`: the spinning neighbours start, load the machine and are gone afterwards."""
import json
import os
import time

import numpy as np
import pytest

from equitac_sdk.bench.busy_cores import busy_cores
from equitac_sdk.cli import main
from equitac_sdk.geometry.contact_axes import in_plane_axis


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="needs /proc to read child CPU time")
def test_busy_cores_spin_and_stop():
    with busy_cores(2) as procs:
        time.sleep(1.0)
        assert all(p.poll() is None for p in procs)
        used = [_cpu_seconds(p.pid) for p in procs]
    assert all(u > 0.2 for u in used), f"children used {used} s of CPU in 1 s; expected them to spin"
    assert all(p.poll() is not None for p in procs)


def test_busy_cores_rejects_negative():
    with pytest.raises(ValueError, match="expected 0 or more"):
        with busy_cores(-1):
            pass


def test_bench_latency_records_busy_cores(tmp_path):
    out = tmp_path / "lat.json"
    assert main(["bench", "latency", "--repeats", "3", "--large-hw", "0", "0", "--busy-cores", "1",
                 "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["busy_cores"] == 1
    assert data["results"]["fast 240x320"]["n"] == 3


def test_in_plane_axis_matches_float64_dot_products():
    """einsum (one core) gives the double-angle sums np.dot gave, to float64 rounding."""
    rng = np.random.default_rng(3)
    nx, ny = rng.normal(size=20000), rng.normal(size=20000)
    w = np.hypot(nx, ny)
    c, s = np.dot(nx * nx - ny * ny, 1 / w), np.dot(2 * nx * ny, 1 / w)
    axis, coherence = in_plane_axis(nx, ny)
    assert axis == pytest.approx(0.5 * np.arctan2(s, c), abs=1e-12)
    assert coherence == pytest.approx(np.hypot(c, s) / w.sum(), rel=1e-12)
