"""Phase 5, release: open the jaws where the part sits, then back the open hand out of the way, so
the episode ends with the part untouched and at rest (what the env counts as assembled)."""

from __future__ import annotations

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert.workspace import Workspace, backoff_direction
from lerobot_juicer.datagen.experts.primitives.motions import cartesian_segment, gripper_segment, with_gripper
from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.transforms import make_pose


def release_and_retreat(
    ws: Workspace, q_place: np.ndarray, tcp_place: np.ndarray, tcp_pre: np.ndarray
) -> list[np.ndarray]:
    """The jaws opening at `q_place`, then the retreat with them open.

    Raises:
        PlanningFailed: no way out is reachable.
    """
    release = gripper_segment(q_place, ws.g_closed, ws.g_open, ws.config.gripper_steps)
    return [release, with_gripper(retreat(ws, q_place, tcp_place, tcp_pre), ws.g_open)]


def retreat(ws: Workspace, q_place: np.ndarray, tcp_place: np.ndarray, tcp_pre: np.ndarray) -> np.ndarray:
    """Back out of the released part: along the approach, else straight back up the insertion axis;
    the full retreat distance, else half of it.

    A 5-DoF hand pitched down over the parent often cannot back off the full distance along its
    approach (that drives the wrist into the base), and one pointing straight down runs out of reach
    a few centimetres up (the SO-101 over the peg's hole); the part is already released, so any way
    out that clears the fingers will do, and a plan should not be lost for it.

    Raises:
        PlanningFailed: no way out is reachable.
    """
    cfg = ws.config
    last: PlanningFailed | None = None
    for distance in (cfg.retreat_distance, cfg.retreat_distance / 2):
        for away in (-tcp_place[:3, 2], backoff_direction(tcp_place, tcp_pre)):
            back = make_pose(tcp_place[:3, 3] + away * distance, tcp_place[:3, :3])
            try:
                return cartesian_segment(ws.ik, q_place, back, cfg.approach, start=tcp_place)
            except PlanningFailed as err:
                last = err
    raise last
