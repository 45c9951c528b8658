"""The four closed-loop tasks of the paper (Table III), as Task objects over the shared scene."""
from equitac_sdk.sim.closed_loop.tasks.base import Task
from equitac_sdk.sim.closed_loop.tasks.draw import DrawTask
from equitac_sdk.sim.closed_loop.tasks.flower import FlowerTask
from equitac_sdk.sim.closed_loop.tasks.pour import PourTask
from equitac_sdk.sim.closed_loop.tasks.straw import StrawTask

#: task name -> Task class; names are the env ids' lower-case stems.
TASKS = {"draw": DrawTask, "flower": FlowerTask, "straw": StrawTask, "pour": PourTask}

__all__ = ["TASKS", "DrawTask", "FlowerTask", "PourTask", "StrawTask", "Task"]
