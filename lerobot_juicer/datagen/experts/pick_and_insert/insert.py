"""Phase 4, insert: straight in along the insertion axis and a settle with the part still held, then the
release (phase 5) — a plan that inserts always lets go and backs away."""

from __future__ import annotations

import numpy as np

from lerobot_juicer.datagen.experts.pick_and_insert.release import release_and_retreat
from lerobot_juicer.datagen.experts.pick_and_insert.workspace import Workspace
from lerobot_juicer.datagen.experts.primitives.motions import cartesian_segment, hold, with_gripper


def insertion(
    ws: Workspace, q_pre: np.ndarray, tcp_pre: np.ndarray, tcp_place: np.ndarray
) -> list[np.ndarray]:
    """From the pre-place pose (`q_pre`, `tcp_pre`): in to `tcp_place`, settle, release and back out.

    Raises:
        PlanningFailed: the insertion or every way out is unreachable.
    """
    cfg = ws.config
    insert = cartesian_segment(ws.ik, q_pre, tcp_place, cfg.insertion, start=tcp_pre)
    q_place = insert[-1]
    return [
        with_gripper(insert, ws.g_closed),
        hold(np.append(q_place, ws.g_closed), cfg.settle_steps),
        *release_and_retreat(ws, q_place, tcp_place, tcp_pre),
    ]
