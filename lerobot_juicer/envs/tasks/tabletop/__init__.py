"""The tabletop domains: importing this package registers their tasks (see `base.domains()`)."""

from lerobot_juicer.envs.tasks.tabletop import balance, catapult, drawer, mailbox, transport  # noqa: F401
from lerobot_juicer.envs.tasks.tabletop.base import TabletopTask, domain_tasks, domains, layout_scale

__all__ = ["TabletopTask", "domain_tasks", "domains", "layout_scale"]
