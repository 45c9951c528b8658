"""Closed-loop tasks in simulation: MuJoCo physics, Taxim touch, gymnasium envs (the `sim` extra).

  make_env(task, condition, render_mode=None, **options)   -> EquitacTaskEnv
  gymnasium.make("equitac/Flower-v0", condition="pert")     (ids registered on import)
  expert.make_expert(task), expert.collect_demonstrations(task, n, seed)

Tasks: draw, flower, straw, pour (tasks/); conditions: no_var, var_init, pert
(conditions.py); the scene builder (scene.py); the tactile yaw cache
(tactile_cache.py). docs/closed_loop_envs.md describes all of it.
MuJoCo renders offscreen with EGL unless MUJOCO_GL says otherwise.
"""
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402

from equitac_sdk.sim.closed_loop.conditions import CONDITION_NAMES, ConditionConfig, condition_config  # noqa: E402
from equitac_sdk.sim.closed_loop.tasks import TASKS  # noqa: E402

#: gymnasium id -> task name
ENV_IDS = {"equitac/Draw-v0": "draw", "equitac/Flower-v0": "flower", "equitac/Straw-v0": "straw",
           "equitac/Pour-v0": "pour", "equitac/DrawOffCentre-v0": "draw_off_centre"}

for _id, _task in ENV_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="equitac_sdk.sim.closed_loop.env:EquitacTaskEnv",
                           kwargs={"task": _task}, disable_env_checker=True)


def make_env(task: str, condition: str = "no_var", render_mode=None, **options):
    """An EquitacTaskEnv (unwrapped) for a task name and condition; options as in env.py."""
    from equitac_sdk.sim.closed_loop.env import EquitacTaskEnv

    return EquitacTaskEnv(task, condition, render_mode, **options)


__all__ = ["CONDITION_NAMES", "ConditionConfig", "ENV_IDS", "TASKS", "condition_config", "make_env"]
