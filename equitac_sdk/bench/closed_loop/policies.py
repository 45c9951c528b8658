"""The closed-loop base policies: FM and FM w/T, trained on demonstrations (torch).

FM ("fm"): the reference flow-matching policy (equitac_sdk.adapters.flow_matching)
conditioned on the state (features.state_vector) and the scene
state; FM w/T ("fm_tactile"): the same plus a PCA encoding of the tactile
frame. Both predict (H, 8) chunks [x, y, z, qx, qy, qz, qw, gripper] of future
TCP targets spaced dt_s, as offsets from the current pose (PolicyTraining.relative_dims 8).
TaskFlowPolicy gives them the LeRobot interface, so the SDK's own wrapper
(EquitacLeRobotPolicy) turns FM into EquiTac without knowing what it is.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import torch

from equitac_sdk.adapters.flow_matching import FlowMatchingConfig
from equitac_sdk.adapters.flow_matching.modeling_flow_matching import ACTION, IMAGE, STATE, TACTILE
from equitac_sdk.adapters.flow_matching.training import TrainReport, train_on_arrays
from equitac_sdk.bench.closed_loop.features import (ACTION_DIM, STATE_DIM, TactilePCAEncoder, align_actions,
                                                    normalize_action_quaternions, scene_relative_to_tcp, state_vector,
                                                    tactile_thumbnail)
from equitac_sdk.errors import InputError

#: batch key of the raw tactile frame (B, H, W, 3) uint8 (LeRobot-style image key)
TACTILE_IMAGE = "observation.images.tactile"
#: the scene as the camera tracker reports it (world, m): a policy takes it relative to the pose it is shown
SCENE_WORLD = "observation.scene_world"


def observation_batch(obs: dict, q_reference_xyzw) -> dict:
    """One env observation -> a B = 1 batch (numpy): state (1, 9), the scene in the world (1, k), tactile (1, H, W, 3).

    The scene stays in the world: the policy takes it relative to the TCP position in the state it is given
    (scene_features), so a wrapper that shows it another pose moves both.
    """
    state = state_vector(obs["tcp_pose"], obs["gripper"], obs["time_s"], q_reference_xyzw)
    return {STATE: state[None], SCENE_WORLD: np.asarray(obs["scene"], np.float64)[None],
            TACTILE_IMAGE: np.asarray(obs["tactile"])[None]}


def scene_features(batch: dict, axes) -> np.ndarray:
    """(B, k) the scene relative to the TCP position of the batch's state (what the policies were trained on).

    From the state the policy is shown, not the measured one: EquiTac's translation mode shows the pose without
    its shift (adapters.proprioception), and the scene must be seen from the same place, as in the
    demonstrations. A batch without the world scene (a caller's own) passes its IMAGE entry through.
    """
    if SCENE_WORLD not in batch:
        return np.asarray(batch[IMAGE])
    state = np.asarray(batch[STATE], np.float64).reshape(len(np.asarray(batch[SCENE_WORLD])), -1)
    scenes = np.asarray(batch[SCENE_WORLD], np.float64)
    return np.stack([scene_relative_to_tcp(s, st[:3], axes) for s, st in zip(scenes, state)])


@dataclass(frozen=True)
class EpisodeArrays:
    """One demonstration as arrays over its T steps (float64 unless noted)."""

    tcp_pose: np.ndarray   # (T, 7)
    gripper: np.ndarray    # (T, 1)
    time_s: np.ndarray     # (T, 1)
    scene: np.ndarray      # (T, k)
    tactile: np.ndarray    # (T, h, w, 3) uint8 thumbnails (tactile_thumbnail), or full frames
    actions: np.ndarray    # (T, 8) executed TCP targets


def episode_arrays(episode: dict) -> EpisodeArrays:
    """A demonstration from expert.collect_demonstrations -> EpisodeArrays (checked)."""
    obs = episode.get("obs", episode)
    try:
        arrays = EpisodeArrays(
            np.asarray(obs["tcp_pose"], np.float64), np.asarray(obs["gripper"], np.float64).reshape(-1, 1),
            np.asarray(obs["time_s"], np.float64).reshape(-1, 1), np.asarray(obs["scene"], np.float64),
            np.asarray(obs["tactile"]), np.asarray(episode["actions"], np.float64))
    except KeyError as exc:
        raise InputError(f"demonstration lacks {exc}; expected obs arrays tcp_pose, gripper, time_s, scene, tactile "
                         "and the executed actions") from exc
    t = len(arrays.actions)
    for name in ("tcp_pose", "gripper", "time_s", "scene", "tactile"):
        if len(getattr(arrays, name)) != t:
            raise InputError(f"demonstration {name} has {len(getattr(arrays, name))} steps, actions {t}; "
                             "expected one observation per executed action")
    return arrays


def training_arrays(episodes: list, chunk_size: int, q_reference_xyzw, axes, encoder: TactilePCAEncoder | None
                    ) -> dict:
    """Every (observation at t, executed actions t .. t + H - 1) pair, padded with the last action."""
    states, scenes, tactile, chunks = [], [], [], []
    for ep in episodes:
        t_steps = len(ep.actions)
        idx = np.minimum(np.arange(t_steps)[:, None] + np.arange(chunk_size)[None], t_steps - 1)
        chunks.append(align_actions(ep.actions[idx], q_reference_xyzw))
        states.append(np.stack([state_vector(ep.tcp_pose[t], ep.gripper[t], ep.time_s[t], q_reference_xyzw)
                                for t in range(t_steps)]))
        scenes.append(np.stack([scene_relative_to_tcp(ep.scene[t], ep.tcp_pose[t, :3], axes) for t in range(t_steps)]))
        if encoder is not None:
            tactile.append(encoder.transform(_thumbnails(ep.tactile)))
    arrays = {STATE: np.concatenate(states), IMAGE: np.concatenate(scenes), ACTION: np.concatenate(chunks)}
    if encoder is not None:
        arrays[TACTILE] = np.concatenate(tactile)
    return arrays


def _thumbnails(tactile: np.ndarray) -> np.ndarray:
    """Demonstration tactile entries as thumbnails (full 240x320 frames are reduced here)."""
    return tactile if tactile.shape[-3] <= 60 else tactile_thumbnail(tactile)


class TaskFlowPolicy:
    """A trained FlowMatchingPolicy with the LeRobot interface on closed-loop batches (observation_batch).

    predict_action_chunk(batch) -> (B, H, 8) float64 numpy, unit quaternions.
    set_seed(seed): the sampling noise generator (episodes are reproducible).
    """

    def __init__(self, model, q_reference_xyzw, scene_axes, encoder: TactilePCAEncoder | None = None,
                 noise_scale: float = 1.0):
        self.model, self.encoder, self.noise_scale = model, encoder, float(noise_scale)
        self.scene_axes = tuple(scene_axes)
        self.q_reference_xyzw = np.asarray(q_reference_xyzw, dtype=np.float64)
        self.config = model.config
        self._generator = torch.Generator().manual_seed(0)
        self._queue: deque = deque()

    def set_seed(self, seed: int) -> None:
        self._generator = torch.Generator().manual_seed(int(seed))

    def _model_batch(self, batch) -> dict:
        out = {STATE: batch[STATE], IMAGE: scene_features(batch, self.scene_axes)}
        if self.encoder is not None:
            out[TACTILE] = self.encoder.transform(tactile_thumbnail(batch[TACTILE_IMAGE]))
        return out

    def predict_action_chunk(self, batch) -> np.ndarray:
        chunk = self.model.predict_action_chunk(self._model_batch(batch), generator=self._generator,
                                                noise_scale=self.noise_scale)
        return normalize_action_quaternions(chunk.double().numpy())

    def select_action(self, batch) -> np.ndarray:
        if not self._queue:
            chunk = self.predict_action_chunk(batch)
            self._queue.extend(chunk[:, : self.config.n_action_steps].transpose(1, 0, 2))
        return self._queue.popleft()

    def reset(self) -> None:
        self._queue.clear()


def train_task_policy(episodes: list, cfg, with_tactile: bool, seed: int, scene_fields, log=None
                      ) -> tuple[TaskFlowPolicy, TrainReport]:
    """FM (with_tactile False) or FM w/T on demonstrations (list of dicts from collect_demonstrations).

    cfg: protocol.PolicyTraining; scene_fields: the env task's
    scene_fields (names say which TCP axis each is a coordinate along). The
    reference orientation is the first demonstration's first TCP quaternion.
    """
    from equitac_sdk.bench.closed_loop.features import scene_axes

    axes = scene_axes(scene_fields)
    eps = [episode_arrays(e) for e in episodes]
    if not eps:
        raise InputError("no demonstrations; expected at least one episode")
    q_ref = eps[0].tcp_pose[0, 3:7]
    encoder = None
    if with_tactile:
        total = sum(len(e.tactile) for e in eps)
        stride = max(1, total // 3000)  # fit on at most ~3000 frames, spread over every demonstration
        encoder = TactilePCAEncoder(cfg.tactile_feature_dim, seed=seed).fit(
            np.concatenate([_thumbnails(e.tactile[::stride]) for e in eps]))
    arrays = training_arrays(eps, cfg.chunk_size, q_ref, axes, encoder)
    fm_cfg = FlowMatchingConfig(
        state_dim=STATE_DIM, action_dim=ACTION_DIM, chunk_size=cfg.chunk_size,
        image_feature_dim=arrays[IMAGE].shape[1], tactile_feature_dim=cfg.tactile_feature_dim if with_tactile else 0,
        hidden_dim=cfg.hidden_dim, n_layers=cfg.n_layers, n_euler_steps=cfg.n_euler_steps,
        n_action_steps=min(3, cfg.chunk_size), relative_dims=cfg.relative_dims, min_std=cfg.min_std,
        state_min_std=(cfg.min_std,) * 3 + (cfg.orientation_min_std,) * 4 + (cfg.min_std,) * (STATE_DIM - 7),
        tactile_min_std=cfg.tactile_min_std, learning_rate=cfg.learning_rate,
        batch_size=cfg.batch_size, training_steps=cfg.training_steps, seed=seed)
    model, report = train_on_arrays(arrays, fm_cfg, log)
    return TaskFlowPolicy(model, q_ref, axes, encoder, cfg.sampling_noise_scale), report


class ExpertChunkPolicy:
    """The scripted expert as a LeRobot-interface base policy (a base policy that does not fail in No Var.).

    It plans from the layout and the time like the operator it stands for, and
    assumes the canonical grasp, so it fails when the object sits rotated in
    the hand: the cleanest base policy to see what the corrector alone adds.
    predict_action_chunk(batch) reads batch["obs"] (the env observation) and
    returns (1, H, 8) float64. env: the env it drives (the expert reads its layout at reset).
    """

    def __init__(self, task: str, env, q_reference_xyzw, scene_axes):
        from equitac_sdk.sim.closed_loop.expert import make_expert

        self.expert, self.env = make_expert(task), env
        self.q_reference_xyzw = np.asarray(q_reference_xyzw, dtype=np.float64)
        self.scene_axes = tuple(scene_axes)
        self._seed, self._planned = 0, False

    def set_seed(self, seed: int) -> None:
        self._seed = int(seed)

    def reset(self) -> None:
        self._planned = False

    def predict_action_chunk(self, batch) -> np.ndarray:
        if not self._planned:  # the first call of an episode comes right after env.reset(seed)
            self.expert.reset(self.env, self._seed)
            self._planned = True
        return self.expert.act(batch["obs"])[None]

    def select_action(self, batch) -> np.ndarray:
        return self.predict_action_chunk(batch)[:, 0]
