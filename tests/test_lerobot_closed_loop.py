"""The closed loop with LeRobot's own stack, end to end at toy size (`make test-lerobot`, .venv-lerobot).

Real parts: the closed-loop env's scripted expert (MuJoCo + Taxim frames of the real GelSight calibration),
LeRobot 0.6.1's own LeRobotDataset (write and read), its trainer (`lerobot-train`, ACT, a few CPU steps),
its dataset visualiser, its policy factory and processors, and the SDK's wrapper around the checkpoint.
Skipped where lerobot is not installed (the main venv: Python 3.11).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("lerobot", reason="lerobot is not installed (optional; make test-lerobot builds .venv-lerobot)")
pytest.importorskip("mujoco", reason="the closed-loop envs need the sim extra")

from equitac_sdk.bundle import DEFAULT_BUNDLE  # noqa: E402
from equitac_sdk.cli import main  # noqa: E402

BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "flower"
    assert main(["record-dataset", "flower", "--episodes", "2", "--root", str(root), "--tactile"]) == 0
    return root


@pytest.fixture(scope="module")
def checkpoint(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("act") / "run"
    cmd = [str(BIN / "lerobot-train"), "--dataset.repo_id=equitac/flower", f"--dataset.root={dataset}",
           "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false", "--wandb.enable=false",
           f"--output_dir={out}", "--steps=4", "--batch_size=4", "--save_freq=4", "--log_freq=2", "--num_workers=0",
           "--policy.chunk_size=10", "--policy.n_action_steps=10", "--policy.dim_model=64",
           "--policy.dim_feedforward=128", "--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1",
           "--policy.pretrained_backbone_weights=null"]  # the tactile image: a ResNet-18 from scratch, no download
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    assert (ckpt / "config.json").is_file() and (ckpt / "model.safetensors").is_file()
    return ckpt


def test_lerobots_own_loader_reads_the_recorded_dataset(dataset):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("equitac/flower", root=dataset)
    meta = json.loads((dataset / "equitac_dataset.json").read_text())
    assert ds.num_episodes == 2 == meta["episodes"] and ds.fps == 30
    item = ds[3]
    assert tuple(item["observation.state"].shape) == (9,) and tuple(item["action"].shape) == (8,)
    assert tuple(item["observation.images.tactile"].shape)[0] == 3  # LeRobot serves images channels first
    q = item["observation.state"][3:7].numpy()
    assert abs(np.linalg.norm(q) - 1.0) < 1e-4 and float(np.dot(q, meta["q_reference_xyzw"])) >= 0.0
    # the canonical quaternion never moves: its recorded std is floored, and LeRobot's metadata (what the
    # trainer's normaliser reads) has the floor
    assert set(meta["std_floored"]["observation.state"]["dims"]) >= {3, 4, 5, 6}
    assert min(np.asarray(ds.meta.stats["observation.state"]["std"]).ravel()) >= 0.01 - 1e-9
    assert min(np.asarray(ds.meta.stats["action"]["std"]).ravel()) >= 0.01 - 1e-9
    t = [float(ds[i]["observation.state"][8]) for i in range(3)]
    assert np.allclose(np.diff(t), 1.0 / 30.0, atol=1e-4)  # one frame per env step, the state's task time


def test_lerobots_visualiser_reads_it(dataset, tmp_path):
    pytest.importorskip("rerun", reason="lerobot-dataset-viz needs lerobot[viz]")
    proc = subprocess.run([str(BIN / "lerobot-dataset-viz"), "--repo-id", "equitac/flower", "--root", str(dataset),
                           "--episode-index", "0", "--save", "1", "--output-dir", str(tmp_path), "--num-workers", "0"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert list(tmp_path.glob("*.rrd"))


def test_a_lerobot_trained_act_runs_bare_and_wrapped_in_the_closed_loop(checkpoint, tmp_path):
    out = tmp_path / "result.json"
    # the default bundle is the key's: the stem's frames are refused (unknown_object): the path runs, the
    # figures are meaningless at this size (docs/closed_loop_lerobot.md has the real ones)
    assert main(["bench", "closed-loop", "--quick", "--tasks", "flower", "--episodes", "1", "--base",
                 f"lerobot:{checkpoint}", "--equitac-bundle", str(DEFAULT_BUNDLE), "--out-dir", str(tmp_path),
                 "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["policy_type"] == "act" and result["training"]["steps"] == 4
    methods = {c["method"] for c in result["cells"]}
    assert methods == {"lerobot_act", "lerobot_act_equitac"}
    wrapped = [e for e in result["episodes_records"] if e["method"] == "lerobot_act_equitac"]
    assert wrapped and sum(wrapped[0]["statuses"].values()) > 0  # the corrector saw every step's frame
