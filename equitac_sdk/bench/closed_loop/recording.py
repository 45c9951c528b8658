"""`equitac bench closed-loop --rerun SEED`: one EquiTac episode per task recorded to rerun (the [viz] extra).

The recording holds the MuJoCo scene's geoms as boxes at sim_time (held object, TCP and gripper, fixtures),
and every correction EquiTac made (its wrapper's calls and the per-step re-corrections of the base chunk's
rest) with the tactile frame, the normal map, the estimated and the true axis (the hinge's in-hand yaw) and
the base vs corrected chunk, on the corrector's clock (sim time here). Entity paths: equitac_sdk.viz.entities.
"""
from __future__ import annotations

from pathlib import Path


def write_recordings(protocol, bench, out_dir, seed: int, progress=print, condition: str = "pert") -> list[str]:
    """One .rrd per task of the benchmark's trained parts: EquiTac on `seed` under `condition`."""
    from equitac_sdk.bench.closed_loop.protocol import CONDITION_LABELS
    from equitac_sdk.bench.closed_loop.runner import EQUITAC_OPTIONS, make_runner
    from equitac_sdk.sim.closed_loop import make_env
    from equitac_sdk.viz.rerun_logger import RerunLogger

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for task, (fm, bundle) in bench.parts.items():
        path = out / f"closed_loop_{task}_seed{int(seed)}.rrd"
        env = make_env(task, condition)
        logger = RerunLogger(path, application_id=f"equitac_closed_loop_{task}", max_queue=4096)
        try:
            outcome = make_runner(env, fm, protocol.replan_every_steps, bundle, adapter_options=EQUITAC_OPTIONS,
                                  logger=logger).run_episode(int(seed))
        finally:
            logger.close()
            env.close()
        progress(f"{task}: rerun recording of EquiTac, seed {seed} under {CONDITION_LABELS[condition]} "
                 f"({'success' if outcome.success else outcome.failure_reason}; {logger.logged} items, "
                 f"{logger.dropped} dropped) -> {path}")
        paths.append(str(path))
    return paths
