"""Task registry: importing this package registers every built-in task (assembly and tabletop)."""

from lerobot_juicer.envs.tasks import lamp, one_leg, peg_in_hole, round_table, square_table, tabletop  # noqa: F401
from lerobot_juicer.envs.tasks.assembly import AssemblyTask
from lerobot_juicer.envs.tasks.base import TASKS, Randomness, Task, get_task_class, tasks_of

__all__ = ["TASKS", "AssemblyTask", "Randomness", "Task", "get_task_class", "tasks_of"]
