"""The closed loop with LeRobot's own stack: demonstrations as a LeRobotDataset, a LeRobot checkpoint as the base.

    record_dataset("flower", episodes=50, root="datasets/flower")      # LeRobot's own LeRobotDataset API
    lerobot-train --dataset.repo_id=equitac/flower --dataset.root=datasets/flower --policy.type=act ...
    base = LeRobotBase("outputs/.../checkpoints/last/pretrained_model", "flower")

The dataset holds the closed-loop env's canonical demonstrations (the scripted expert, No Var., with the
benchmark's arm pushes it corrects, as the reference FM is trained), one frame
per env step (fps = the env rate, 30 Hz):
  observation.state              (9,)  TCP pose [x, y, z (m), qx, qy, qz, qw] (quaternion in the canonical
                                       hemisphere), gripper, task time (s): the adapters' state layout
  observation.environment_state  (k,)  the task's scene fields relative to the TCP (m), as the reference FM sees them
  observation.images.tactile     (H, W, 3) the tactile frame (only with tactile=True)
  action                         (8,)  the env's TCP target [x, y, z, qx, qy, qz, qw, gripper], absolute
LeRobotBase loads a checkpoint with LeRobot's own factory and processors and gives it the interface the
closed-loop runner and EquitacLeRobotPolicy use (predict_action_chunk / select_action / reset), building
the same features from the env's observations. Needs the lerobot extra (Python >= 3.12, .venv-lerobot).
"""
from __future__ import annotations

import json
from collections import deque
from pathlib import Path

import numpy as np

STATE_KEY = "observation.state"
ENV_KEY = "observation.environment_state"
TACTILE_KEY = "observation.images.tactile"
ACTION_KEY = "action"
META_FILE = "equitac_dataset.json"


def task_conventions(task: str) -> tuple[np.ndarray, tuple[int, ...], str]:
    """(q_reference_xyzw (4,), scene axes, task description) of a closed-loop task: what state and scene mean."""
    from equitac_sdk.bench.closed_loop.features import scene_axes
    from equitac_sdk.sim.closed_loop.tasks import TASKS
    from equitac_sdk.sim.closed_loop.tasks.base import R_WORLD_TCP_CANONICAL
    from equitac_sdk.geometry.se3 import matrix_to_quat_xyzw

    spec = TASKS[task]
    doc = " ".join((spec.__doc__ or task).split()).split(". ")[0]
    return np.asarray(matrix_to_quat_xyzw(R_WORLD_TCP_CANONICAL), np.float64), tuple(scene_axes(spec.scene_fields)), doc


def dataset_features(env_dim: int, tactile_hw: tuple[int, int] | None) -> dict:
    """LeRobotDataset features of the closed-loop demonstrations (names per dimension)."""
    features = {
        STATE_KEY: {"dtype": "float32", "shape": (9,),
                    "names": ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper", "time_s"]},
        ENV_KEY: {"dtype": "float32", "shape": (env_dim,), "names": [f"scene_{i}" for i in range(env_dim)]},
        ACTION_KEY: {"dtype": "float32", "shape": (8,), "names": ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"]},
    }
    if tactile_hw is not None:
        features[TACTILE_KEY] = {"dtype": "image", "shape": (int(tactile_hw[0]), int(tactile_hw[1]), 3),
                                 "names": ["height", "width", "channels"]}
    return features


def episode_frames(episode: dict, q_ref, axes, tactile: bool):
    """One expert demonstration -> the dataset frames (dicts of float32 arrays / uint8 image), in step order."""
    from equitac_sdk.bench.closed_loop.features import align_actions, scene_relative_to_tcp, state_vector

    obs = episode["obs"]
    actions = align_actions(np.asarray(episode["actions"], np.float64), q_ref)
    for t in range(len(actions)):
        pose = np.asarray(obs["tcp_pose"][t], np.float64)
        frame = {STATE_KEY: state_vector(pose, obs["gripper"][t], obs["time_s"][t], q_ref).astype(np.float32),
                 ENV_KEY: scene_relative_to_tcp(obs["scene"][t], pose[:3], axes).astype(np.float32),
                 ACTION_KEY: actions[t].astype(np.float32)}
        if tactile:
            frame[TACTILE_KEY] = np.asarray(obs["tactile"][t], np.uint8)
        yield frame


#: Floor of the recorded std of every state / scene / action dim (their units: m, quaternion, gripper fraction).
#: In canonical demonstrations the TCP quaternion never moves (std ~1e-4, the action's 0): LeRobot's mean/std
#: normalisation then makes a 3 mrad wrist lag a 20-sigma input, and the chunks go wild. The reference FM
#: floors its std at the same 0.01 (FlowMatchingConfig.min_std; docs/closed_loop.md, "How the base policy was
#: made to work", cause 1). The floor is written into the dataset's meta/stats.json, which lerobot-train's
#: normaliser reads: training and inference see the same normalisation.
MIN_STD = 0.01


def floor_stats(root, min_std: float = MIN_STD) -> dict:
    """Raise the std of every state, scene and action dim in root/meta/stats.json to >= min_std; returns what changed."""
    from equitac_sdk.errors import ConfigError

    if not min_std > 0:
        raise ConfigError(f"min_std is {min_std!r}; expected > 0 (the floor of every recorded std)")
    path = Path(root) / "meta" / "stats.json"
    stats = json.loads(path.read_text())
    changed = {}
    for key in (STATE_KEY, ENV_KEY, ACTION_KEY):
        std = np.asarray(stats[key]["std"], dtype=np.float64)
        low = std < min_std
        if low.any():
            changed[key] = {"dims": np.flatnonzero(low).tolist(), "std_recorded": std[low].tolist()}
            stats[key]["std"] = np.maximum(std, min_std).tolist()
    path.write_text(json.dumps(stats, indent=4))
    return changed


def record_dataset(task: str, episodes: int, root, *, seed: int = 0, tactile: bool = False,
                   repo_id: str | None = None, disturbance_m: float | None = None, min_std: float | None = MIN_STD,
                   progress=print) -> Path:
    """Write `episodes` canonical expert demonstrations of `task` as a LeRobotDataset at `root` (no hub).

    disturbance_m: amplitude of the arm pushes the expert corrects while demonstrating (DART: the labels are
    its corrections, so a learned policy sees how to recover); None = the benchmark protocol's for the task
    (closed_loop.protocol.FULL_PROTOCOL.disturbance_m), as the reference FM rows are trained.
    min_std: floor of the recorded std (MIN_STD; None: LeRobot's stats as computed).
    Returns root. Also writes root/equitac_dataset.json (task, seeds, q reference, scene axes, fps, pushes,
    the std floor and the dims it raised).
    """
    from equitac_sdk.bench.closed_loop.protocol import FULL_PROTOCOL
    from equitac_sdk.sim.closed_loop.expert import Disturbance

    push_m = FULL_PROTOCOL.disturbance_m.get(task, 0.0) if disturbance_m is None else float(disturbance_m)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from equitac_sdk.progress import progress_bar
    from equitac_sdk.sim.closed_loop.scene import ENV_DT_S
    from equitac_sdk.sim.closed_loop.expert import collect_demonstrations

    q_ref, axes, description = task_conventions(task)
    fps = int(round(1.0 / ENV_DT_S))
    demos = collect_demonstrations(task, int(episodes), seed=int(seed), condition="no_var", keep_tactile=tactile,
                                   disturbance=Disturbance(amplitude_m=push_m))
    first = demos[0]["obs"]
    shape = np.asarray(first["tactile"]).shape if tactile else None
    hw = (int(shape[1]), int(shape[2])) if shape is not None else None
    root = Path(root)
    ds = LeRobotDataset.create(repo_id=repo_id or f"equitac/{task}", fps=fps,
                               features=dataset_features(np.asarray(first["scene"]).shape[1], hw), root=root,
                               robot_type="ur5_gelsight_sim", use_videos=False)
    bar = progress_bar(len(demos), f"record {task}", unit="episode")
    for ep in demos:
        for frame in episode_frames(ep, q_ref, axes, tactile):
            ds.add_frame({**frame, "task": description})
        ds.save_episode()
        bar.update(1)
    bar.close()
    ds.finalize()
    floored = floor_stats(root, min_std) if min_std else {}
    (root / META_FILE).write_text(json.dumps({
        "task": task, "episodes": len(demos), "seeds": [int(ep["seed"]) for ep in demos], "fps": fps,
        "condition": "no_var", "tactile": bool(tactile), "disturbance_m": push_m,
        "std_floor": min_std, "std_floored": floored, "q_reference_xyzw": q_ref.tolist(),
        "scene_axes": list(axes), "keys": {"state": STATE_KEY, "environment_state": ENV_KEY,
                                           "tactile": TACTILE_KEY if tactile else None, "action": ACTION_KEY},
    }, indent=2))
    if progress:
        progress(f"[record-dataset] {task}: {len(demos)} episodes, {ds.num_frames} frames at {fps} Hz -> {root}")
    return root


class LeRobotBase:
    """A LeRobot checkpoint (lerobot-train's pretrained_model folder) as a closed-loop base policy.

    Builds the dataset's features from the runner's batch (closed_loop.policies.observation_batch),
    runs LeRobot's own preprocessor, the policy and the postprocessor (unnormalised, absolute TCP
    targets), and returns (1, H, 8) numpy chunks with quaternions in the canonical hemisphere.
    """

    def __init__(self, checkpoint_dir, task: str, device: str = "cpu"):
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        path = Path(checkpoint_dir)
        cfg = PreTrainedConfig.from_pretrained(str(path))
        cfg.device = device
        self.policy = get_policy_class(cfg.type).from_pretrained(str(path), config=cfg).eval()
        self.preprocessor, self.postprocessor = make_pre_post_processors(
            cfg, pretrained_path=str(path), preprocessor_overrides={"device_processor": {"device": device}})
        self.config = cfg
        self.kind = str(cfg.type)
        self.uses_tactile = TACTILE_KEY in (cfg.input_features or {})
        self.q_reference_xyzw, self.scene_axes, _ = task_conventions(task)
        self._torch = torch
        self._queue: deque = deque()

    def _features(self, batch) -> dict:
        from equitac_sdk.adapters.flow_matching.modeling_flow_matching import STATE

        from equitac_sdk.bench.closed_loop.policies import TACTILE_IMAGE, scene_features

        torch = self._torch
        out = {STATE_KEY: torch.as_tensor(np.asarray(batch[STATE], np.float32)),
               ENV_KEY: torch.as_tensor(np.asarray(scene_features(batch, self.scene_axes), np.float32))}
        if self.uses_tactile:
            img = np.asarray(batch[TACTILE_IMAGE], np.float32) / 255.0  # (1, H, W, 3) -> (1, 3, H, W) in [0, 1]
            out[TACTILE_KEY] = torch.as_tensor(img).permute(0, 3, 1, 2).contiguous()
        return out

    def predict_action_chunk(self, batch) -> np.ndarray:
        from equitac_sdk.bench.closed_loop.features import normalize_action_quaternions

        with self._torch.no_grad():
            x = self.preprocessor(self._features(batch))
            chunk = self.policy.predict_action_chunk(x)
            chunk = self.postprocessor(chunk)
        return normalize_action_quaternions(np.asarray(chunk.detach().cpu().double().numpy()))

    def select_action(self, batch) -> np.ndarray:
        if not self._queue:
            chunk = self.predict_action_chunk(batch)
            steps = int(getattr(self.config, "n_action_steps", chunk.shape[1]))
            self._queue.extend(chunk[:, :steps].transpose(1, 0, 2))
        return self._queue.popleft()

    def set_seed(self, seed: int) -> None:
        """Seed torch's generator (Diffusion samples noise; ACT at inference does not): episodes reproduce."""
        self._torch.manual_seed(int(seed))

    def reset(self) -> None:
        self._queue.clear()
        self.policy.reset()
