"""EquitacLeRobotPolicy: a LeRobot-style policy with EquiTac's tactile yaw correction bolted on.

Drop-in: the wrapper has the base policy's methods (`select_action`,
`predict_action_chunk`, `reset`) with the same arguments, shapes, dtypes and
devices, and forwards every other attribute (`config`, `to`, `eval`,
parameters, ...) to the base policy. lerobot is never imported: any object
with those methods works (ACT, Diffusion, pi0 / SmolVLA, VQ-BeT, a team's own).

How it corrects. The base policy keeps its own machinery: its action queue
(ACT, pi0, SmolVLA), its observation queue (Diffusion's n_obs_steps), ACT's
temporal ensembling. `select_action` returns the base's action corrected by
the current tactile frame, as a 1-step chunk; `predict_action_chunk` returns
the base's chunk corrected. The correction rotates every TCP pose of a chunk
about its own z by one angle, so correcting each action as it leaves the
queue is the same as correcting the chunk in the queue, with a fresher frame.

Cost per call: the tactile pipeline (reconstruct + estimate, ~15 ms on one
CPU core) runs for each new frame; calls that see the same pixels again
(control loop faster than the sensor) reuse its result (frame_memo), so a
queued ACT action costs the queue pop plus the rotation.

While no correction is applied (alpha 0: the corrector disabled, no contact
or no frame before the first trusted one), the base policy's output object is
returned itself (bit for bit); once a correction is applied, a refused or
missing frame keeps it (held, docs/frames.md), never snapping the wrist back. A frame source whose sensor failed (disconnected) raises SensorError
from the call: the robot loop hears of it instead of getting stale actions.
With lerobot >= 0.4, actions leave the policy normalised and a
postprocessor unnormalises them: pass `postprocessor=` so the correction
sees physical poses, and do not apply it again to the wrapper's output.

What the base policy is shown (docs/closed_loop.md, "What the base policy
sees"): the pose with the correction the wrist has reached removed
(state_layout, proprioception), its tactile image with the contact turned
back by the estimate (tactile_view), and, while a large correction settles,
nothing new: the base policy is not called and its last actions are
re-corrected (settle), so its queue and clock stand still.
"""
from __future__ import annotations

import warnings

import numpy as np

from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
from equitac_sdk.adapters.action_layout.modeling_action_layout import ActionLayout
from equitac_sdk.adapters.frames import FrameFeed
from equitac_sdk.adapters.lerobot.configuration_lerobot import LeRobotAdapterConfig
from equitac_sdk.adapters.reports import ThreadReports
from equitac_sdk.adapters.proprioception import CorrectionHistory, StatePresenter
from equitac_sdk.adapters.tactile_view import canonical_tactile_batch
from equitac_sdk.correction.corrector import TactileCorrector
from equitac_sdk.correction.frame_memo import memoize_stages
from equitac_sdk.correction.settling import Settler
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.errors import ConfigError, InputError
from equitac_sdk.configuration import coerce_config

_POLICY_METHODS = ("select_action", "predict_action_chunk", "reset")


class ProprioceptionWarning(UserWarning):
    """The wrapped policy may see the turned TCP pose: no state_layout was set and none could be inferred."""


def declared_state_width(policy, state_key: str) -> int | None:
    """Width S of the policy's declared state feature (LeRobot: config.input_features[state_key].shape), or None."""
    features = getattr(getattr(policy, "config", None), "input_features", None)
    if not isinstance(features, dict) or state_key not in features:
        return None
    shape = getattr(features[state_key], "shape", None)
    if shape is None:
        return None
    try:
        dims = tuple(int(v) for v in shape)
    except (TypeError, ValueError):
        return None
    return dims[-1] if dims else None


def infer_state_layout(layout: ActionLayoutConfig, state_width: int | None) -> ActionLayoutConfig | None:
    """The state layout when the state mirrors the action (same width as the action layout), else None.

    LeRobot datasets recorded from a TCP-pose (or joint) teleoperation usually
    store the state in the action's own layout; a state of any other width is
    not guessed at.
    """
    if state_width is None:
        return None
    width = layout.action_dim if layout.action_dim is not None else layout.min_action_dim
    if state_width != width:
        return None
    return layout if layout.action_dim is not None else layout.model_copy(update={"action_dim": state_width})


def _as_config(config) -> LeRobotAdapterConfig:
    if isinstance(config, ActionLayoutConfig):  # just the layout: every other setting at its default
        return LeRobotAdapterConfig(layout=config)
    return coerce_config(config, LeRobotAdapterConfig)


def as_corrector_list(corrector) -> list:
    """One TactileCorrector per batch element (a single one for B = 1)."""
    items = list(corrector) if isinstance(corrector, (list, tuple)) else [corrector]
    for c in items:
        if not isinstance(c, TactileCorrector):
            raise ConfigError(f"corrector is a {type(c).__name__}; expected a TactileCorrector "
                              "(e.g. TactileCorrector.from_bundle())")
    return items


class EquitacLeRobotPolicy:
    """Wraps `policy` (LeRobot interface) so that its actions are tactile-corrected.

    policy: object with select_action(batch), predict_action_chunk(batch), reset().
    corrector: TactileCorrector, or one per batch element (each robot's grasp
        has its own correction state).
    config: LeRobotAdapterConfig (or dict), kept as `adapter_config` (so that
        `wrapper.config` stays the base policy's own config); its layout says
        which action dims are the TCP pose (default UR / RTDE [x, y, z, rx, ry, rz]
        then gripper).
    frame_source: sensor adapter(s) or callable(s) giving the newest
        TactileFrame, one per batch element; or None to read the frame from
        the batch (config.tactile_key).
    kinematics: RobotKinematics for joint-space actions.
    postprocessor: callable applied to the base's actions before correcting
        (lerobot >= 0.4 unnormaliser), or None.
    logger: an equitac_sdk.viz.RerunLogger (or anything with its log_result) that gets every
        correction with its frame, normal map and base chunk; it queues, so the call does not wait.
    `last_base_actions`: the base policy's actions of the last call, before
    correction (a two-rate loop re-corrects their not-yet-executed rest at
    sensor rate); `last_reports`: one ActionCorrectionReport per element.
    """

    def __init__(self, policy, corrector, config: LeRobotAdapterConfig | dict | None = None, frame_source=None,
                 kinematics=None, postprocessor=None, logger=None):
        missing = [m for m in _POLICY_METHODS if not callable(getattr(policy, m, None))]
        if missing:
            raise ConfigError(f"{type(policy).__name__} lacks {missing}; expected a LeRobot-style policy with "
                              "select_action(batch), predict_action_chunk(batch) and reset()")
        if postprocessor is not None and not callable(postprocessor):
            raise ConfigError(f"postprocessor is a {type(postprocessor).__name__}; expected a callable or None")
        # Set through __dict__: __setattr__ forwards unknown names to the base policy.
        self.__dict__.update(
            base_policy=policy, correctors=as_corrector_list(corrector), adapter_config=_as_config(config),
            postprocessor=postprocessor, _reports=ThreadReports(),
        )
        if self.adapter_config.reuse_unchanged_frames:  # a frame's pipeline runs once, not once per call
            for c in self.correctors:
                memoize_stages(c)
        self.__dict__["layout"] = ActionLayout(self.adapter_config.layout, kinematics)
        cfg = self.adapter_config
        self.__dict__["state_layout_source"] = "config" if cfg.state_layout is not None else "none"
        self.__dict__["_warn_on_state"] = False
        if cfg.state_layout is None and cfg.proprioception != "as_measured":
            width = declared_state_width(policy, cfg.state_key)
            inferred = infer_state_layout(cfg.layout, width)
            if inferred is not None:
                cfg = cfg.model_copy(update={"state_layout": inferred})
                self.__dict__["adapter_config"] = cfg
                self.__dict__["state_layout_source"] = (f"inferred: {cfg.state_key} declares {width} dims, the "
                                                        "action layout's width")
            elif width is not None:
                self._warn_turned_pose(f"{cfg.state_key} declares {width} dims, not the action layout's "
                                       f"{cfg.layout.action_dim or cfg.layout.min_action_dim}")
            else:
                self.__dict__["_warn_on_state"] = True  # no declared features: warn if a state shows up
        self.__dict__["feed"] = FrameFeed(frame_source, cfg.tactile_key, cfg.tactile_timestamp_key)
        self.__dict__["presenter"] = StatePresenter(cfg.state_layout, cfg.proprioception, cfg.state_key, kinematics)
        self.__dict__["histories"] = [CorrectionHistory() for _ in self.correctors]
        self.__dict__["last_base_actions"] = None
        self.__dict__["settlers"] = [Settler(cfg.settle) for _ in self.correctors]
        self.__dict__["_last_alpha_t"] = [None] * len(self.correctors)  # newest applied estimate per element
        self.__dict__["_last_normal_maps"] = [None] * len(self.correctors)  # its frame's NormalMap (tactile view)
        if logger is not None and not callable(getattr(logger, "log_result", None)):
            raise ConfigError(f"logger is a {type(logger).__name__}; expected an equitac_sdk.viz.RerunLogger "
                              "(something with log_result) or None")
        self.__dict__["logger"] = logger
        taps = []
        if logger is not None:
            from equitac_sdk.viz.rerun_logger import NormalMapTap

            taps = [NormalMapTap.install(c) for c in self.correctors]
        self.__dict__["_taps"] = taps

    @property
    def settling(self) -> bool:
        """True while a correction settles: the base policy is not called, its last actions are re-corrected."""
        return any(s.holding for s in self.settlers)

    @property
    def last_reports(self) -> list:
        """One ActionCorrectionReport per batch element of the calling thread's last call."""
        return self._reports.get()

    # -- the LeRobot interface ---------------------------------------------------------------
    def select_action(self, batch, *args, **kwargs):
        """The base's select_action(batch) (B, D), corrected as B 1-step chunks (while settling: the last one)."""
        held = self._held_actions(per_step=True)
        if held is not None:
            return self._correct(held, batch, per_step=True, enabled=self.adapter_config.correct_select_action)
        actions = self._postprocess(self.base_policy.select_action(self._present(batch), *args, **kwargs))
        return self._correct(actions, batch, per_step=True, enabled=self.adapter_config.correct_select_action)

    def predict_action_chunk(self, batch, *args, **kwargs):
        """The base's predict_action_chunk(batch) (B, m, D), corrected (while settling: the last one)."""
        held = self._held_actions(per_step=False)
        if held is not None:
            return self._correct(held, batch, per_step=False, enabled=self.adapter_config.correct_predict_action_chunk)
        actions = self._postprocess(self.base_policy.predict_action_chunk(self._present(batch), *args, **kwargs))
        return self._correct(actions, batch, per_step=False, enabled=self.adapter_config.correct_predict_action_chunk)

    def reset(self):
        """Reset the base policy (queues) and every corrector (new grasp: no correction)."""
        out = self.base_policy.reset()
        for c in self.correctors:
            c.reset()
        for s in self.settlers:
            s.reset()
        for h in self.histories:
            h.clear()
        self.__dict__["_last_alpha_t"] = [None] * len(self.correctors)
        self.__dict__["_last_normal_maps"] = [None] * len(self.correctors)
        self._reports.set([])
        self.__dict__["last_base_actions"] = None
        self.__dict__["_last_per_step"] = None
        return out

    # -- internals ------------------------------------------------------------------------------
    def _warn_turned_pose(self, why: str) -> None:
        warnings.warn(
            f"EquitacLeRobotPolicy: no state_layout ({why}), so the base policy is shown the measured TCP pose, "
            "turned by EquiTac's correction: a policy trained on canonical demonstrations then adds the turn again "
            "(measured: 0 successes in every closed-loop cell, docs/closed_loop.md). Set "
            "LeRobotAdapterConfig(state_layout=ActionLayoutConfig(...)) to where the pose or joints sit in the "
            "state, or proprioception='as_measured' if the state holds no pose.", ProprioceptionWarning,
            stacklevel=3)

    def _present(self, batch):
        """The batch the base policy sees: proprioception with the correction removed and the tactile image
        turned back by the estimate (config), else the batch itself."""
        if self._warn_on_state and isinstance(batch, dict) and self.adapter_config.state_key in batch:
            self.__dict__["_warn_on_state"] = False
            self._warn_turned_pose(f"the batch has {self.adapter_config.state_key!r} and the policy declares no "
                                   "input features to infer it from")
        shown = self.presenter.present(batch, [c.alpha_rad for c in self.correctors], self.histories,
                                       [getattr(c, "shift_m", None) for c in self.correctors])
        cfg = self.adapter_config
        if cfg.tactile_view != "canonical":
            return shown
        key = cfg.tactile_view_key or cfg.tactile_key
        if not isinstance(shown, dict) or key not in shown:
            raise InputError(f"tactile_view 'canonical' but the batch has no {key!r} entry; expected the base "
                             "policy's tactile image there (or set tactile_view='raw')")
        self._estimate_now(batch)
        if not any(a is not None for a in self._last_alpha_t):
            return shown
        angles = [None if a is None else c.config.yaw_sign * a for a, c in zip(self._last_alpha_t, self.correctors)]
        backgrounds = [getattr(c.reconstructor, "background", None) for c in self.correctors]
        return {**shown, key: canonical_tactile_batch(shown[key], angles, backgrounds=backgrounds,
                                                      normal_maps=self._last_normal_maps,
                                                      kind=cfg.tactile_view_input)}

    def _estimate_now(self, batch) -> None:
        """The estimate of the current frame, before the base policy sees its tactile image.

        correct(..., commit=False) on a one-step probe chunk: the corrector's
        state is unchanged, and with reuse_unchanged_frames the correction that
        follows reuses this frame's reconstruction and estimate (no extra cost).
        A refused frame keeps the previous estimate.
        """
        frames = self.feed.frames(len(self.correctors), batch)
        probe = ActionChunk.from_matrices(np.eye(4)[None])
        for i, (c, frame) in enumerate(zip(self.correctors, frames)):
            if frame is None:
                continue
            result = c.correct(probe, frame, commit=False)
            if result.applied and result.alpha_t_rad is not None:
                self._last_alpha_t[i] = result.alpha_t_rad
                if self.adapter_config.tactile_view_input == "rgb":
                    # the frame's normals (the memo's, computed by the probe) re-shade the turned contact
                    self._last_normal_maps[i] = c.reconstructor.reconstruct(frame.image)

    def _postprocess(self, actions):
        return actions if self.postprocessor is None else self.postprocessor(actions)

    def _held_actions(self, *, per_step: bool):
        """The last base actions while settling (same kind of call as before), else None."""
        last = self.last_base_actions
        if not self.settling or last is None or self.__dict__.get("_last_per_step") != per_step:
            return None  # nothing to hold, or the last output came from the other method
        return last

    def _correct(self, actions, batch, *, per_step: bool, enabled: bool):
        self.__dict__["last_base_actions"] = actions
        self.__dict__["_last_per_step"] = per_step
        if not enabled:
            self._reports.set([])
            return actions
        shape = tuple(actions.shape)
        batched = len(shape) == (2 if per_step else 3)
        b = shape[0] if batched else 1
        frames = self.feed.frames(b, batch)
        out, reports = self.layout.correct(actions, self.correctors if batched else self.correctors[0],
                                           frames if batched else frames[0], per_step=per_step)
        self._reports.set(reports)
        self.note_corrections(reports)
        if self.logger is not None:
            self._log(actions, frames, reports, per_step=per_step, batched=batched)
        return out

    def _log(self, actions, frames, reports, *, per_step: bool, batched: bool) -> None:
        """Hand every element's correction to the logger (pose layouts: with the base chunk)."""
        from equitac_sdk.adapters.action_layout.arrays import to_float64_numpy

        a = to_float64_numpy(actions)
        rows = a if batched else a[None]
        for i, report in enumerate(reports):
            result = report.correction
            if result is None or not hasattr(result, "alpha_rad"):
                continue
            base = None
            if self.adapter_config.layout.action_space != "joint_positions":
                base = self.layout.to_chunk(rows[i][None] if per_step else rows[i])
            frame = frames[i] if batched else frames[0]
            self.logger.log_result(result, frame=frame, normal_map=self._taps[i].take(), base_chunk=base)

    def note_corrections(self, reports) -> None:
        """Keep the settling state and the estimate of the tactile view up to date with corrections made
        outside the wrapper's calls (a two-rate loop re-correcting the rest of the base chunk at sensor rate
        with the same correctors): one ActionCorrectionReport per batch element."""
        for i, (settler, report) in enumerate(zip(self.settlers, reports)):
            settler.observe(report.correction)
            self.histories[i].record(report.correction)
            if report.applied and report.correction is not None:
                self._last_alpha_t[i] = report.correction.alpha_t_rad

    def __getattr__(self, name):
        # Only called for attributes not found on the wrapper: forward to the base policy.
        base = self.__dict__.get("base_policy")
        if base is None:
            raise AttributeError(name)
        attr = getattr(base, name)
        if not callable(attr) or isinstance(attr, type):
            return attr

        def forwarded(*args, **kwargs):
            out = attr(*args, **kwargs)
            return self if out is base else out  # policy.to(...) / .eval() keep returning the wrapper

        return forwarded

    def __setattr__(self, name, value):
        if name in self.__dict__:
            self.__dict__[name] = value
        else:
            setattr(self.base_policy, name, value)

    def __repr__(self):
        return f"EquitacLeRobotPolicy({self.base_policy!r})"
