"""See what the corrector sees: rerun recordings of live sessions, wrapped policies and closed-loop episodes.

Optional (`pip install 'equitac-sdk[viz]'`, rerun-sdk): the runtime path never imports this package.
`RerunLogger` takes CorrectionResults (with the frame, the normal map and the base chunk when the
caller has them) on a queue and logs them from its own thread, so correct() never waits on rerun.
Entity paths are declared once in `entities`; docs/visualise.md shows the tree. The drawing helpers
(`draw`) are pure numpy and need no rerun.
"""
from equitac_sdk.viz.entities import ENTITIES, TIMELINE

__all__ = ["ENTITIES", "TIMELINE", "RerunLogger", "NormalMapTap"]


def __getattr__(name):  # RerunLogger imports rerun: only when asked for
    if name in ("RerunLogger", "NormalMapTap"):
        from equitac_sdk.viz import rerun_logger

        return getattr(rerun_logger, name)
    raise AttributeError(name)
