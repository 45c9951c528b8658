"""EquitacCallablePolicy: EquiTac correction around any callable that returns a chunk.

`fn(*args, **kwargs)` may return numpy arrays, torch tensors (duck-typed) or
ActionChunk objects, alone or inside a dict / tuple (see output_key). The
wrapper is called exactly like `fn` and returns what `fn` returned, with only
the pose (or joint) dims corrected. While no correction is applied (alpha
0: disabled, no contact or no frame before the first trusted one) it is the
very object `fn` returned; once one is, a refused frame keeps it (held, see
docs/frames.md), so the wrist never snaps back.
"""
from __future__ import annotations

from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
from equitac_sdk.adapters.action_layout.modeling_action_layout import ActionCorrectionReport, ActionLayout
from equitac_sdk.adapters.frames import FrameFeed
from equitac_sdk.adapters.generic.configuration_generic import GenericAdapterConfig
from equitac_sdk.adapters.lerobot.modeling_lerobot import as_corrector_list
from equitac_sdk.adapters.reports import ThreadReports
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.errors import ChunkError, ConfigError
from equitac_sdk.configuration import coerce_config


def _as_config(config) -> GenericAdapterConfig:
    if isinstance(config, ActionLayoutConfig):  # just the layout: every other setting at its default
        return GenericAdapterConfig(layout=config)
    return coerce_config(config, GenericAdapterConfig)


class EquitacCallablePolicy:
    """Calls `fn` and corrects the chunk it returns.

    fn: the base policy, any callable. corrector: TactileCorrector (or one per
    batch element). config: GenericAdapterConfig (or dict). frame_source:
    sensor adapter(s) / callable(s) with the newest TactileFrame, one per
    batch element. kinematics: RobotKinematics for joint-space actions.
    `last_reports`: one ActionCorrectionReport per batch element of the
    calling thread's last call (thread-local: threads never see each other's).
    """

    def __init__(self, fn, corrector, config: GenericAdapterConfig | dict | None = None, frame_source=None,
                 kinematics=None):
        if not callable(fn):
            raise ConfigError(f"base policy is a {type(fn).__name__}; expected a callable returning a chunk")
        self.fn = fn
        self.correctors = as_corrector_list(corrector)
        self.config = _as_config(config)
        self.layout = ActionLayout(self.config.layout, kinematics)
        self.feed = FrameFeed(frame_source)
        self._reports = ThreadReports()

    @property
    def last_reports(self) -> list[ActionCorrectionReport]:
        return self._reports.get()

    def reset(self) -> None:
        """New grasp: every corrector starts with no correction."""
        for c in self.correctors:
            c.reset()
        self._reports.set([])

    def __call__(self, *args, **kwargs):
        out = self.fn(*args, **kwargs)
        key = self.config.output_key
        if key is None:
            return self._correct(out)
        try:
            actions = out[key]
        except (KeyError, IndexError, TypeError) as exc:
            raise ChunkError(f"the base policy returned a {type(out).__name__} without output_key {key!r}; "
                             "expected a dict / tuple holding the actions there") from exc
        corrected = self._correct(actions)
        if corrected is actions:
            return out
        if isinstance(out, dict):
            return {**out, key: corrected}
        items = list(out)
        items[key] = corrected
        if isinstance(out, tuple):
            return type(out)(*items) if hasattr(out, "_fields") else tuple(items)  # namedtuples too
        return items

    def _correct(self, actions):
        if isinstance(actions, ActionChunk):
            return self._correct_chunk(actions)
        if isinstance(actions, (list, tuple)) and actions and all(isinstance(c, ActionChunk) for c in actions):
            return type(actions)(self._correct_chunks(list(actions)))
        per_step = self.config.output_kind == "step"
        ndim = len(getattr(actions, "shape", ()))
        batched = ndim == (2 if per_step else 3)
        b = actions.shape[0] if batched else 1
        frames = self.feed.frames(b)
        result, reports = self.layout.correct(actions, self.correctors if batched else self.correctors[0],
                                              frames if batched else frames[0], per_step=per_step)
        self._reports.set(reports)
        return result

    def _correct_chunk(self, chunk: ActionChunk) -> ActionChunk:
        return self._correct_chunks([chunk])[0]

    def _correct_chunks(self, chunks: list) -> list:
        frames = self.feed.frames(len(chunks))
        if len(self.correctors) != len(chunks):
            raise ConfigError(f"{len(chunks)} chunks need {len(chunks)} correctors; got {len(self.correctors)}")
        out, reports = [], []
        for chunk, corrector, frame in zip(chunks, self.correctors, frames):
            result = corrector.correct(chunk, frame)  # frame None: NO_FRAME, the correction is held
            out.append(result.chunk)
            reports.append(ActionCorrectionReport(result.applied, result.status.value, result, (), result.message))
        self._reports.set(reports)
        return out
