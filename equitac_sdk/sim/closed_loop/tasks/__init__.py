"""The four closed-loop tasks of the paper (Table III), and Draw off-centre (issue 23), as Task objects."""
from equitac_sdk.sim.closed_loop.tasks.base import Task
from equitac_sdk.sim.closed_loop.tasks.draw import DrawOffCentreTask, DrawTask
from equitac_sdk.sim.closed_loop.tasks.flower import FlowerTask
from equitac_sdk.sim.closed_loop.tasks.pour import PourTask
from equitac_sdk.sim.closed_loop.tasks.straw import StrawTask

#: task name -> Task class; names are the env ids' lower-case stems.
TASKS: dict[str, type[Task]] = {"draw": DrawTask, "flower": FlowerTask, "straw": StrawTask, "pour": PourTask,
                                "draw_off_centre": DrawOffCentreTask}

__all__ = ["TASKS", "DrawOffCentreTask", "DrawTask", "FlowerTask", "PourTask", "StrawTask", "Task"]
