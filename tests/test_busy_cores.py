"""`bench latency --busy-cores`: the spinning neighbours start, load the machine and are gone afterwards."""
import json
import os
import time

import numpy as np
import pytest

from equitac_sdk.bench.latency.busy_cores import busy_cores
from equitac_sdk.cli import main
from equitac_sdk.errors import ConfigError
from equitac_sdk.geometry.contact_axes import in_plane_axis


def _cpu_seconds(stat_path: str) -> float:
    """utime + stime of a /proc .../stat file, s."""
    with open(stat_path) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="needs /proc to read child CPU time")
def test_busy_cores_spin_and_stop():
    with busy_cores(2) as procs:
        time.sleep(1.0)
        assert all(p.poll() is None for p in procs)
        used = [_cpu_seconds(f"/proc/{p.pid}/stat") for p in procs]
    assert all(u > 0.2 for u in used), f"children used {used} s of CPU in 1 s; expected them to spin"
    assert all(p.poll() is not None for p in procs)


def test_busy_cores_rejects_negative():
    with pytest.raises(ConfigError, match="expected 0 or more"):
        with busy_cores(-1):
            pass
    assert main(["bench", "latency", "--repeats", "3", "--busy-cores", "-1"]) != 0  # one line, no traceback


def test_bench_latency_records_busy_cores(tmp_path):
    out = tmp_path / "lat.json"
    assert main(["bench", "latency", "--repeats", "3", "--large-hw", "0", "0", "--busy-cores", "1",
                 "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["busy_cores"] == 1
    assert data["results"]["fast fp32 240x320"]["n"] == 3
    assert data["results"]["fast int8 240x320"]["n"] == 3  # the shipped bundle's int8 estimator, same run
    assert data["estimator_precision"] == "int8" and data["quantization"]["passed"]
    assert set(data["int8_over_fp32"]["240x320"]) == {"end_to_end", "estimate"}
    view = data["base_policy_view"]  # what the wrappers add for the base policy's view (issue 19)
    assert view["settling + sent-target history"]["runs"] == "per correct() call"
    assert all(r["n"] >= 3 and r["p50_ms"] > 0 for r in view.values())


def test_in_plane_axis_matches_float64_dot_products():
    """einsum (one core) gives the double-angle sums np.dot gave, to float64 rounding."""
    rng = np.random.default_rng(3)
    nx, ny = rng.normal(size=20000), rng.normal(size=20000)
    w = np.hypot(nx, ny)
    c, s = np.dot(nx * nx - ny * ny, 1 / w), np.dot(2 * nx * ny, 1 / w)
    axis, coherence = in_plane_axis(nx, ny)
    assert axis == pytest.approx(0.5 * np.arctan2(s, c), abs=1e-12)
    assert coherence == pytest.approx(np.hypot(c, s) / w.sum(), rel=1e-12)


def _thread_cpu_seconds() -> dict[int, float]:
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            out[int(tid)] = _cpu_seconds(f"/proc/self/task/{tid}/stat")
        except FileNotFoundError:  # a thread that ended meanwhile
            continue
    return out


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs /proc to read per-thread CPU time")
def test_correct_and_refinement_keep_to_the_calling_thread():
    """No stage hands work to library worker threads (OpenBLAS spun one as long as the caller ran).

    Timing-free: the CPU seconds the process's other threads use while the caller runs the hot path.
    OpenCV is set to one thread here (its pool measured harmless, docs/performance.md); what is left
    to use other threads is BLAS or onnxruntime.
    """
    import threading

    import cv2

    from equitac_sdk.bench.latency.end_to_end import _chunk
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
    from equitac_sdk.estimation.refinement import RefinedYawEstimator
    from equitac_sdk.tactile import TactileFrame

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        frames = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]
        corrector, chunk = load_bundle(DEFAULT_BUNDLE), _chunk(16)
        maps = [corrector.reconstructor.reconstruct(f) for f in frames]
        refined = RefinedYawEstimator.on_references(corrector.estimator, np.stack([m.normals for m in maps[:3]]))
        for i in range(3):
            corrector.correct(chunk, TactileFrame(frames[i], time.monotonic()))
            refined.estimate(maps[i])
        me = threading.get_native_id()
        before = _thread_cpu_seconds()
        t0 = time.process_time()
        while time.process_time() - t0 < 1.0:
            for i in range(len(frames)):
                corrector.correct(chunk, TactileFrame(frames[i], time.monotonic()))
                refined.estimate(maps[i])
        after = _thread_cpu_seconds()
    finally:
        cv2.setNumThreads(threads)
    mine = after[me] - before[me]
    others = sum(v - before.get(t, 0.0) for t, v in after.items() if t != me)
    assert mine > 0.5
    assert others < 0.05 * mine, f"other threads used {others:.2f} s of CPU while the caller used {mine:.2f} s"
