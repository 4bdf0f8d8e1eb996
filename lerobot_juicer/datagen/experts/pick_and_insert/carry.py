"""Phase 2, carry: where the held part can go in its parent, and the free-space transport to above it —
planned with the grasp, and again from the grasp measured after the lift when the part has shifted."""

from __future__ import annotations

import contextlib

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert.insert import insertion
from lerobot_juicer.datagen.experts.pick_and_insert.workspace import PlaceStage, Plan, Workspace
from lerobot_juicer.datagen.experts.primitives.collision import CollisionQuery, HeldPart
from lerobot_juicer.datagen.experts.primitives.placement import Placement, feasible_placements
from lerobot_juicer.datagen.recording.episode import PlanningFailed


def placements(ws: Workspace, held: HeldPart, gripper_q: float, q_seed: np.ndarray) -> list[Placement]:
    """Reachable, collision-free placements of the held part in its parent, IK seeded at `q_seed`.

    Raises:
        PlanningFailed: there is none.
    """
    found = feasible_placements(
        ws.assembly,
        ws.part_pose(ws.assembly.parent),
        held,
        gripper_q,
        ws.ik,
        ws.checker,
        [q_seed],
        ws.config.placement,
        ws.vertices,
    )
    if not found:
        raise PlanningFailed("no reachable, collision-free placement")
    return found


def plan_carry(
    ws: Workspace,
    held: HeldPart,
    q_from: np.ndarray,
    gripper_q: float,
    candidates: list[Placement] | None = None,
) -> PlaceStage:
    """Transport from `q_from` to a pre-place pose and the insertion below it, for the first of the
    best placements that both reach.

    Raises:
        PlanningFailed: no placement gets a transport and an insertion.
    """
    if candidates is None:
        candidates = placements(ws, held, gripper_q, q_from)
    last: PlanningFailed | None = None
    for pl in candidates[:3]:
        try:
            transit = ws.free_move(q_from, pl.q_preplace, gripper_q, CollisionQuery(held))
            segments = insertion(ws, pl.q_preplace, pl.tcp_preplace, pl.tcp_place)
        except PlanningFailed as err:
            last = err
            continue
        transit[:, -1] = ws.g_closed  # the command stays closed; `gripper_q` only shaped the checks
        return PlaceStage(transit, segments, pl, held)
    raise last or PlanningFailed("placement failed")


def replan_carry(ws: Workspace, plan: Plan) -> list[np.ndarray]:
    """The transport, re-planned from the grasp measured after the lift when it drifted from the planned
    one; the first plan stands when re-planning fails."""
    ws.checker.sync(ws.env.data)
    measured = ws.measured_grasp(plan.held.name)
    if ws.drifted(measured, plan.held.tcp_from_part):
        q = ws.q_now()
        with contextlib.suppress(PlanningFailed):
            plan.place = plan_carry(ws, HeldPart(plan.held.name, measured), q[:-1], q[-1])
    return [plan.place.transit]
