"""Task registry: importing this package registers every built-in task."""

from lerobot_juicer.envs.tasks import one_leg, peg_in_hole  # noqa: F401
from lerobot_juicer.envs.tasks.assembly import AssemblyTask
from lerobot_juicer.envs.tasks.base import TASKS, Randomness, get_task_class

__all__ = ["TASKS", "AssemblyTask", "Randomness", "get_task_class"]
