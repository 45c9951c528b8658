"""What the corrector sees, logged to rerun and read back with rerun's own API.

Real parts: the shipped bundle and its stored frames (Taxim renders of the key from the real GelSight
calibration) served by the replay sensor as a camera would, the CLI's `equitac live`, the two-rate
runner, the reference flow-matching policy wrapped by EquitacLeRobotPolicy, rerun-sdk's own .rrd reader.
"""
from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.viz import draw
from equitac_sdk.viz.entities import ENTITIES, TIMELINE

rr = pytest.importorskip("rerun", reason="rerun recordings need the viz extra (rerun-sdk)")

from rerun.chunk import RrdReader  # noqa: E402

from equitac_sdk.viz.rerun_logger import NormalMapTap, RerunLogger  # noqa: E402

FRAMES = np.load(DEFAULT_BUNDLE / "demo_frames.npz")


def rows_per_entity(path, timeline: str = TIMELINE) -> dict[str, int]:
    """entity path -> rows it has on `timeline`, read with rerun's RrdReader."""
    out: dict[str, int] = {}
    for chunk in RrdReader(path).stream().collect().stream():
        if timeline in chunk.timeline_names:
            key = chunk.entity_path.lstrip("/")
            out[key] = out.get(key, 0) + chunk.num_rows
    return out


def _replay(tmp_path, n):
    from equitac_sdk.adapters import make_sensor

    npz = tmp_path / "frames.npz"
    np.savez(npz, frames=FRAMES["frames"][:n])
    return make_sensor("replay", path=str(npz), array_key="frames", array_color_order="rgb", rate_hz=100.0,
                       loop=True)


# -- the drawing helpers: pure functions ----------------------------------------------------------
@given(st.floats(-math.pi, math.pi))
def test_the_axis_segment_points_along_its_angle_with_y_up(angle):
    mask = np.zeros((40, 60), bool)
    mask[10:20, 20:30] = True
    seg = draw.axis_segment_px(mask, angle, 10.0)
    d = seg[1] - seg[0]
    assert np.allclose(d, [20 * math.cos(angle), -20 * math.sin(angle)], atol=1e-4)  # rows grow downwards
    assert np.allclose(seg.mean(axis=0), [24.5, 14.5], atol=1e-4)                   # through the centroid


def test_tcp_axes_are_the_columns_of_each_pose():
    from equitac_sdk.geometry.se3 import homogeneous, rot_z

    T = homogeneous(np.stack([rot_z(0.3), rot_z(-1.0)]), np.array([[0.1, 0, 0], [0, 0.2, 0]]))
    origins, vectors, colours = draw.tcp_axes(T, 0.5)
    assert origins.shape == vectors.shape == colours.shape == (6, 3)
    assert np.allclose(vectors[0], 0.5 * T[0, :3, 0]) and np.allclose(vectors[5], 0.5 * T[1, :3, 2])
    assert np.allclose(origins[3], [0, 0.2, 0])


def test_a_flat_gel_is_pale_blue():
    flat = np.zeros((2, 2, 3), np.float32)
    flat[..., 2] = 1.0
    assert draw.normals_rgb_u8(flat)[0, 0].tolist() == [128, 128, 255]


# -- recordings read back ---------------------------------------------------------------------------
def test_a_live_replay_session_is_recorded_with_every_entity_on_the_corrector_clock(tmp_path):
    from equitac_sdk.cli import main

    n = 6
    rec = tmp_path / "live.rrd"
    npz = tmp_path / "frames.npz"
    # the CLI's replay spec reads .npz arrays under "imgs" in BGR (taxim's data packs): write them so
    np.savez(npz, imgs=np.ascontiguousarray(FRAMES["frames"][:n][..., ::-1]))
    assert main(["live", "--sensor", f"replay:{npz}", "--headless", "--rerun", "--save", str(rec),
                 "--max-frames", str(n), "--print-every", "0"]) == 0
    rows = rows_per_entity(rec)
    for path in ("tactile/frame", "tactile/normals", "tactile/normals/contact", "corrector/alpha_deg",
                 "corrector/status", "timings/total_ms", "world/chunk/base", "world/chunk/corrected",
                 "world/chunk/corrected/tcp_axes"):
        assert rows.get(path) == n, (path, rows)
    # the estimate exists for every frame that was applied; the stored frames are all in contact
    assert rows["corrector/alpha_t_deg"] == rows["tactile/normals/axis_estimated"] == n
    assert set(rows) <= {p for p in ENTITIES}, set(rows) - set(ENTITIES)


def test_the_two_rate_runner_logs_every_sensor_rate_correction(tmp_path):
    from equitac_sdk.adapters.runner import RunnerConfig, TwoRateRunner

    corrector = load_bundle()
    chunk = ActionChunk.from_matrices(np.repeat(np.eye(4)[None], 8, 0))
    rec = tmp_path / "runner.rrd"
    with _replay(tmp_path, 4) as sensor:
        logger = RerunLogger(rec)
        runner = TwoRateRunner(lambda: chunk, sensor, corrector, logger=logger,
                               config=RunnerConfig(chunk_rate_hz=5.0, sensor_rate_hz=100.0, duration_s=0.6,
                                                   sensor_timeout_s=5.0))
        report = runner.run()
        logger.close()
    n = report.corrections.count
    assert n > 0 and logger.dropped == 0 and logger.logged == n
    rows = rows_per_entity(rec)
    assert rows["corrector/alpha_deg"] == rows["tactile/normals"] == rows["world/chunk/base"] == n


def test_a_wrapped_lerobot_policy_logs_each_correction_with_its_base_chunk(tmp_path):
    torch = pytest.importorskip("torch", reason="the reference flow-matching policy is a torch policy")
    from equitac_sdk.adapters.action_layout import ActionLayoutConfig
    from equitac_sdk.adapters.flow_matching import FlowMatchingConfig, FlowMatchingPolicy, make_draw_demonstrations
    from equitac_sdk.adapters.flow_matching.training import observation_batch
    from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy
    from equitac_sdk.tactile import TactileFrame

    demos, cfg = make_draw_demonstrations(2, seed=0), FlowMatchingConfig(n_action_steps=3)
    torch.manual_seed(0)
    base = FlowMatchingPolicy(cfg)
    base.set_normalization(demos.training_arrays(cfg.chunk_size))
    rec = tmp_path / "policy.rrd"
    logger = RerunLogger(rec)
    frames = FRAMES["frames"]
    k = [0]

    def source():
        k[0] += 1
        return TactileFrame(frames[k[0] % len(frames)])

    config = {"layout": ActionLayoutConfig.ur_rtde(), "proprioception": "as_measured"}  # logging, not the view
    wrapped = EquitacLeRobotPolicy(base.eval(), load_bundle(), config, frame_source=source, logger=logger)
    batch = observation_batch(demos, np.array([0]), np.stack([demos.state(0, 5)]), cfg)
    for _ in range(3):
        wrapped.predict_action_chunk(batch)
    logger.close()
    rows = rows_per_entity(rec)
    assert rows["corrector/alpha_deg"] == rows["world/chunk/base"] == rows["world/chunk/corrected"] == 3
    assert rows["tactile/normals"] == 3  # the tapped reconstructor handed each call's normal map over


def test_logging_never_waits_for_a_slow_viewer(tmp_path):
    """A worker stuck for 0.5 s per item: every log_result returns long before, and what does not fit is dropped."""
    corrector = load_bundle()
    chunk = ActionChunk.from_matrices(np.eye(4)[None])
    result = corrector.correct(chunk, FRAMES["frames"][0])
    logger = RerunLogger(tmp_path / "slow.rrd", max_queue=2)
    logger._log_result = lambda *a: time.sleep(0.5)  # the viewer's side is slow
    calls, accepted = [], []
    for _ in range(10):
        t0 = time.perf_counter()
        accepted.append(logger.log_result(result, frame=FRAMES["frames"][0]))
        calls.append(time.perf_counter() - t0)
    assert max(calls) < 0.25, calls  # a call that waited for the worker would take >= 0.5 s
    assert sum(accepted) <= 3 and logger.dropped == 10 - sum(accepted)
    logger.close()


def test_the_tap_forwards_the_reconstructor_and_hands_over_the_last_map_once():
    corrector = load_bundle()
    inner = corrector.reconstructor
    tap = NormalMapTap.install(corrector)
    assert NormalMapTap.install(corrector) is tap and corrector.reconstructor is tap
    assert tap.output_hw_px == inner.output_hw_px and tap.contact_config is inner.contact_config
    corrector.correct(ActionChunk.from_matrices(np.eye(4)[None]), FRAMES["frames"][1])
    nm = tap.take()
    assert nm is not None and nm.normals.shape[:2] == tuple(FRAMES["frames"].shape[1:3]) and tap.take() is None
    NormalMapTap.uninstall(corrector)
    assert corrector.reconstructor is inner


def test_without_the_viz_extra_live_rerun_says_so_in_one_line(tmp_path):
    npz = tmp_path / "frames.npz"
    np.savez(npz, imgs=np.ascontiguousarray(FRAMES["frames"][:2][..., ::-1]))
    code = """
import importlib.abc, sys
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "rerun":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, Hide())
from equitac_sdk.cli import main
sys.exit(main(sys.argv[1:]))
"""
    out = subprocess.run([sys.executable, "-c", code, "live", "--sensor", f"replay:{npz}", "--headless", "--rerun",
                          "--save", str(tmp_path / "x.rrd"), "--max-frames", "2"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "'viz' extra" in lines[0] and "rerun-sdk" in lines[0], out.stderr


def test_a_closed_loop_episode_records_the_scene_on_sim_time_and_the_corrections_on_the_corrector_clock(tmp_path):
    pytest.importorskip("mujoco", reason="the closed-loop scene needs the sim extra")
    pytest.importorskip("torch", reason="the closed-loop base policy is a torch policy")
    from equitac_sdk.cli import main

    assert main(["bench", "closed-loop", "--quick", "--rerun", "3000", "--no-plots", "--out-dir", str(tmp_path)]) == 0
    rec = tmp_path / "closed_loop_flower_seed3000.rrd"
    on_clock, on_sim = rows_per_entity(rec, TIMELINE), rows_per_entity(rec, "sim_time")
    scene = {k for k in on_sim if k.startswith("world/scene/")}
    assert any(k.startswith("world/scene/held") for k in scene) and len(scene) > 10, sorted(on_sim)
    assert not any(k.startswith("world/scene/") for k in on_clock)       # the scene is on sim time only
    assert not any(k.startswith(("corrector/", "tactile/")) for k in on_sim)
    n = on_clock["corrector/alpha_deg"]
    assert n > 10 and on_clock["tactile/frame"] == on_clock["world/chunk/corrected"] == n
    assert on_clock["corrector/alpha_t_true_deg"] > 0  # the hinge's in-hand yaw, the true target


def test_the_docs_entity_table_is_the_declared_one():
    from pathlib import Path

    from equitac_sdk.viz.entities import entities_markdown

    page = (Path(__file__).resolve().parents[1] / "docs" / "visualise.md").read_text()
    assert entities_markdown() in page, "docs/visualise.md: paste equitac_sdk.viz.entities.entities_markdown()"
