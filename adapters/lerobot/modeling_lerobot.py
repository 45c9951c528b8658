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
"""
from __future__ import annotations

from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
from equitac_sdk.adapters.action_layout.modeling_action_layout import ActionLayout
from equitac_sdk.adapters.frames import FrameFeed
from equitac_sdk.adapters.lerobot.configuration_lerobot import LeRobotAdapterConfig
from equitac_sdk.adapters.reports import ThreadReports
from equitac_sdk.adapters.proprioception import StatePresenter
from equitac_sdk.correction.corrector import TactileCorrector
from equitac_sdk.correction.frame_memo import memoize_stages
from equitac_sdk.errors import ConfigError
from equitac_sdk.configuration import coerce_config

_POLICY_METHODS = ("select_action", "predict_action_chunk", "reset")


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
    `last_base_actions`: the base policy's actions of the last call, before
    correction (a two-rate loop re-corrects their not-yet-executed rest at
    sensor rate); `last_reports`: one ActionCorrectionReport per element.
    """

    def __init__(self, policy, corrector, config: LeRobotAdapterConfig | dict | None = None, frame_source=None,
                 kinematics=None, postprocessor=None):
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
        self.__dict__["feed"] = FrameFeed(frame_source, cfg.tactile_key, cfg.tactile_timestamp_key)
        self.__dict__["presenter"] = StatePresenter(cfg.state_layout, cfg.proprioception, cfg.state_key)
        self.__dict__["last_base_actions"] = None

    @property
    def last_reports(self) -> list:
        """One ActionCorrectionReport per batch element of the calling thread's last call."""
        return self._reports.get()

    # -- the LeRobot interface ---------------------------------------------------------------
    def select_action(self, batch, *args, **kwargs):
        """The base's select_action(batch) (B, D), corrected as B 1-step chunks."""
        actions = self.base_policy.select_action(self._present(batch), *args, **kwargs)
        return self._correct(actions, batch, per_step=True, enabled=self.adapter_config.correct_select_action)

    def predict_action_chunk(self, batch, *args, **kwargs):
        """The base's predict_action_chunk(batch) (B, m, D), corrected."""
        actions = self.base_policy.predict_action_chunk(self._present(batch), *args, **kwargs)
        return self._correct(actions, batch, per_step=False, enabled=self.adapter_config.correct_predict_action_chunk)

    def reset(self):
        """Reset the base policy (queues) and every corrector (new grasp: no correction)."""
        out = self.base_policy.reset()
        for c in self.correctors:
            c.reset()
        self._reports.set([])
        self.__dict__["last_base_actions"] = None
        return out

    # -- internals ------------------------------------------------------------------------------
    def _present(self, batch):
        """The batch the base policy sees: proprioception with the correction removed (config), else itself."""
        return self.presenter.present(batch, [c.alpha_rad for c in self.correctors])

    def _correct(self, actions, batch, *, per_step: bool, enabled: bool):
        if self.postprocessor is not None:
            actions = self.postprocessor(actions)
        self.__dict__["last_base_actions"] = actions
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
        return out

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
