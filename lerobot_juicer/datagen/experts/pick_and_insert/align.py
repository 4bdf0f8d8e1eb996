"""Phase 3, align: over the parent, the insertion is re-aimed from the grasp measured now (a part
shifts in the jaws while it is carried and turned upright), at the pre-place pose and at each of the
config's re-aim heights on the way down."""

from __future__ import annotations

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert.insert import insertion
from lerobot_juicer.datagen.experts.pick_and_insert.workspace import PlaceStage, Workspace, backoff_direction
from lerobot_juicer.datagen.experts.primitives.motions import cartesian_segment, with_gripper
from lerobot_juicer.datagen.experts.primitives.placement import leading_end, reaimed_placement
from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.transforms import invert, make_pose


def preplace_height(stage: PlaceStage) -> float:
    """How far above the place pose the transport leaves the hand (the first re-aim height)."""
    pl = stage.placement
    return float(np.linalg.norm(pl.tcp_preplace[:3, 3] - pl.tcp_place[:3, 3]))


def aims(ws: Workspace, stage: PlaceStage) -> list[tuple[np.ndarray, np.ndarray]]:
    """(place, pre-place) hand poses to aim at, best first, from the grasp measured now.

    The planned ones while the grasp has not drifted; else first the full correction (the part upright
    again) and then, since a 5-DoF wrist often cannot turn the few degrees that takes low over the
    parent, the shift alone that puts the part's leading end over its goal, the tilt left for the
    parent's walls to take out.
    """
    pl = stage.placement
    measured = ws.measured_grasp(stage.held.name)
    if not ws.drifted(measured, stage.held.tcp_from_part):
        return [(pl.tcp_place, pl.tcp_preplace)]
    upright = reaimed_placement(
        ws.assembly,
        ws.part_pose(ws.assembly.parent),
        invert(measured),
        pl,
        ws.env.robot,
        ws.config.placement,
        ws.vertices,
    )
    return [aim for aim in (upright, shifted_placement(ws, stage, measured)) if aim is not None]


def descend(ws: Workspace, stage: PlaceStage, heights: tuple[float, ...]) -> list[np.ndarray] | None:
    """From the hand's pose near `heights[0]` above the place: a straight move to the re-aimed pose at
    that height, then down to the next height (where the next re-aim starts), or, at the last height,
    in, release and back out. None when no aim is reachable."""
    cfg = ws.config.insertion
    for place, pre in aims(ws, stage):
        axis = backoff_direction(place, pre)
        at = [make_pose(place[:3, 3] + h * axis, place[:3, :3]) for h in heights]
        try:
            correct = cartesian_segment(ws.ik, ws.q_now()[:-1], at[0], cfg)
            if len(heights) == 1:
                rest = insertion(ws, correct[-1], at[0], place)
            else:
                lower = cartesian_segment(ws.ik, correct[-1], at[1], cfg, start=at[0])
                rest = [with_gripper(lower, ws.g_closed)]
        except PlanningFailed:
            continue
        return [with_gripper(correct, ws.g_closed), *rest]
    return None


def shifted_placement(
    ws: Workspace, stage: PlaceStage, measured: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The planned (place, pre-place) hand poses moved so the part's leading end meets its goal."""
    pl = stage.placement
    axis = backoff_direction(pl.tcp_place, pl.tcp_preplace)
    planned_part = pl.tcp_place @ stage.held.tcp_from_part
    tip = invert(planned_part) @ np.append(leading_end(ws.vertices, planned_part, axis), 1.0)  # part frame
    shift = (planned_part @ tip - pl.tcp_place @ measured @ tip)[:3]
    place, pre = pl.tcp_place.copy(), pl.tcp_preplace.copy()
    place[:3, 3] += shift
    pre[:3, 3] += shift
    return place, pre
