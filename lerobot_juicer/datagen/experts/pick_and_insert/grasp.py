"""Phase 1, grasp: which grasps to try, and the pick — open, move above the part, straight down,
close, lift."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert.workspace import Plan, Workspace
from lerobot_juicer.datagen.experts.primitives.collision import CollisionQuery, HeldPart
from lerobot_juicer.datagen.experts.primitives.grasp import (
    FeasibleGrasp,
    GraspConfig,
    canonical_order,
    clear_of_support,
    grasp_candidates,
    spun_into_arm_plane,
)
from lerobot_juicer.datagen.experts.primitives.motions import (
    cartesian_segment,
    gripper_segment,
    hold,
    with_gripper,
)
from lerobot_juicer.datagen.experts.primitives.planner import first_invalid
from lerobot_juicer.datagen.recording.episode import PlanningFailed
from lerobot_juicer.envs.tasks.assembly import Symmetry


def grasp_groups(ws: Workspace) -> Iterator[tuple[list, int]]:
    """Grasp candidates in the order they are tried, each group with how many feasible ones to try.

    canonical: first the person's grasp (one depth and setback, the middle of their ranges, sorted by
    `canonical_order`); when the scene rules it out (the Panda often cannot insert the peg held that
    way), any sampled grasp, so a hard initial state still finds a plan. random: only the latter. Last,
    drawn only when those found no plan, sampled grasps set back to keep the fingertips off what the
    part rests on (`clear_of_support`: a long-fingered hand over a thin lying part).
    """
    cfg = ws.config
    part = ws.assembly.child
    robot = ws.env.robot
    world_from_part = ws.part_pose(part)
    round_part = ws.assembly.symmetry in (Symmetry.AXIAL, Symmetry.CYLINDER, Symmetry.ANY)

    def sample(grasp_cfg: GraspConfig) -> list:
        candidates = grasp_candidates(ws.caster, part, robot, ws.rng, grasp_cfg, surface=ws.handle)
        if round_part and len(robot.joints) < 6:
            return spun_into_arm_plane(candidates, world_from_part)
        return candidates

    groups = []
    if cfg.grasp_choice == "canonical":
        tcp = ws.env.data.site("robot/tcp")
        habit = replace(
            cfg.grasp,
            depth=(float(np.mean(cfg.grasp.depth)),) * 2,
            tcp_setback=(float(np.mean(cfg.grasp.tcp_setback)),) * 2,
        )
        candidates = canonical_order(
            sample(habit), world_from_part, tcp.xmat.reshape(3, 3), robot.gripper.finger_length
        )
        groups.append((candidates, 2))
    groups.append((sample(cfg.grasp), cfg.max_grasps))
    yield from groups
    support_z = float(np.min(ws.vertices @ world_from_part[2, :3]) + world_from_part[2, 3])
    yield clear_of_support(sample(cfg.grasp), world_from_part, robot, cfg.grasp, support_z), cfg.max_grasps


def plan_pick(ws: Workspace, fg: FeasibleGrasp, q0: np.ndarray) -> Plan:
    """Open, free-space move to the pre-grasp, straight approach, settle, close, settle, lift.

    Raises:
        PlanningFailed: a move is unreachable or the lift collides.
    """
    cfg = ws.config
    world_from_part = ws.part_pose(fg.grasp.part)
    open_at_start = gripper_segment(q0[:-1], q0[-1], ws.g_open, cfg.gripper_steps)
    transit = ws.free_move(q0[:-1], fg.q_pregrasp, ws.g_open, CollisionQuery())
    target = fg.grasp.tcp_target(world_from_part)
    approach = cartesian_segment(ws.ik, fg.q_pregrasp, target, cfg.approach)
    q_grasp = approach[-1]
    close = gripper_segment(q_grasp, ws.g_open, ws.g_closed, cfg.gripper_steps)
    lifted = target.copy()
    lifted[:3, 3] += [0.0, 0.0, cfg.lift_height]
    lift = cartesian_segment(ws.ik, q_grasp, lifted, cfg.approach, start=target)
    held = HeldPart(fg.grasp.part, fg.grasp.tcp_from_part)
    if first_invalid(lift[cfg.settle_steps :], ws.carry_valid(held, ws.held_gripper_q()), 1.0):
        raise PlanningFailed("lift collides")
    pick = [
        open_at_start,
        transit,
        with_gripper(approach, ws.g_open),
        hold(np.append(q_grasp, ws.g_open), cfg.settle_steps),
        close,
        hold(np.append(q_grasp, ws.g_closed), cfg.settle_steps),
        with_gripper(lift, ws.g_closed),
    ]
    return Plan(pick=pick, held=held)
