"""Bottleneck annotations: per-frame flags stored in the dataset itself as the `bottleneck` feature.

The flags are written through LeRobot's own dataset editing (`dataset.editing.edit_in_place`), so an
annotated dataset is still a standard LeRobotDataset that loads, merges and pushes like any other.
Automatic proposals come from the recorded simulation: the frames just before the gripper closes on a
part and the frame an insertion begins (the held part over its socket), with per-task settings.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_juicer.datagen.dataset.columns import read_columns

logger = logging.getLogger(__name__)

BOTTLENECK = "bottleneck"
BOTTLENECK_INFO = {"dtype": "int64", "shape": (1,), "names": None}


def load_dataset(repo_id: str, root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(repo_id, root=root)


def _frame_table(dataset):
    """(episode_index, frame_index) of every frame, in dataset order, without decoding videos."""
    table = read_columns(dataset, ["episode_index", "frame_index"])
    return table["episode_index"], table["frame_index"]


def read_bottlenecks(dataset) -> dict[int, list[int]]:
    """Episode index → sorted bottleneck frame indices (empty dict if the dataset has no flags yet)."""
    if BOTTLENECK not in dataset.features:
        return {}
    episodes, frames = _frame_table(dataset)
    flags = read_columns(dataset, [BOTTLENECK])[BOTTLENECK]
    flags = flags.reshape(len(episodes), -1)[:, 0]
    out: dict[int, list[int]] = {}
    for ep, fr, flag in zip(episodes, frames, flags, strict=True):
        if flag:
            out.setdefault(int(ep), []).append(int(fr))
    return {ep: sorted(v) for ep, v in out.items()}


def write_bottlenecks(dataset, marks: dict[int, list[int]]):
    """Replace the dataset's bottleneck flags with `marks` (episode → frame indices); returns it reloaded."""

    episodes, frames = _frame_table(dataset)
    lengths = {int(e): int(n) for e, n in zip(*np.unique(episodes, return_counts=True), strict=True)}
    for ep, marked in marks.items():
        if ep not in lengths:
            raise ValueError(f"episode {ep} is not in the dataset (it has episodes 0..{len(lengths) - 1})")
        bad = [f for f in marked if not 0 <= f < lengths[ep]]
        if bad:
            raise ValueError(f"episode {ep} has frames 0..{lengths[ep] - 1}; cannot mark {bad}")
    wanted = {(int(ep), int(f)) for ep, fs in marks.items() for f in fs}
    flags = np.array([[(int(e), int(f)) in wanted] for e, f in zip(episodes, frames, strict=True)], np.int64)
    from lerobot_juicer.datagen.dataset.editing import edit_in_place

    remove = [BOTTLENECK] if BOTTLENECK in dataset.features else None
    return edit_in_place(
        dataset, add={BOTTLENECK: (flags, dict(BOTTLENECK_INFO))}, remove=remove, suffix="annotating"
    )


@dataclass(frozen=True)
class AutoAnnotationConfig:
    """How bottlenecks are found in a recorded episode (per task; defaults suit the assembly tasks)."""

    # Drop of the gripper command (0–100 units per frame) that marks closing, and how many frames before
    # the close starts the bottleneck is placed: the precise pre-grasp pose, jaws still open.
    close_drop: float = 0.5
    frames_before_close: int = 2
    # Which grasps are bottlenecks: None, every one; otherwise the first grasp of each part named (the
    # precise pick before a part's journey), none for (). JUICER's furniture counts per demonstration
    # (its Table IV): one_leg 1 and square_table 4, their insertions; round_table 3, its two insertions
    # and the leg's grasp; lamp 5, of which the 4 here are its two insertions and the bulb's and shade's
    # grasps (its base is not picked here). A screw's re-grasps of a seated part are never a part's first.
    grasp_parts: tuple[str, ...] | None = None
    # Frames after a close starts within which the grasped part is the one the jaws then touch; a thin
    # part (the lamp's bulb) is touched late in the close, the jaws travelling from wide open.
    grasp_contact_frames: int = 60
    # The held part's horizontal distance to its assembled position (m) under which an insertion begins.
    insertion_radius: float = 0.006
    # Height above the assembled position (m) under which the insertion counts as begun.
    insertion_height: float = 0.03


AUTO_ANNOTATION: dict[str, AutoAnnotationConfig] = {
    "peg_in_hole": AutoAnnotationConfig(),
    "one_leg": AutoAnnotationConfig(insertion_radius=0.005, insertion_height=0.04, grasp_parts=()),
    "square_table": AutoAnnotationConfig(insertion_radius=0.005, insertion_height=0.04, grasp_parts=()),
    "round_table": AutoAnnotationConfig(insertion_radius=0.005, insertion_height=0.04, grasp_parts=("leg",)),
    "lamp": AutoAnnotationConfig(
        insertion_radius=0.005, insertion_height=0.04, grasp_parts=("bulb", "shade")
    ),
}


def propose_episode_bottlenecks(
    env, states: np.ndarray, gripper: np.ndarray, cfg: AutoAnnotationConfig
) -> list[int]:
    """Bottleneck frames of one episode from its stored simulation states and gripper commands."""
    from lerobot_juicer.envs.tasks.assembly import relative_pose

    marks: list[int] = []
    closing = np.concatenate([[False], np.diff(gripper) < -cfg.close_drop])
    starts = np.flatnonzero(closing[1:] & ~closing[:-1]) + 1
    picked: set[str] = set()
    for start in starts:
        start = int(start)
        if cfg.grasp_parts is not None:
            part = _grasped_part(env, states[start : start + cfg.grasp_contact_frames], cfg.grasp_parts)
            if part is None or part in picked:
                continue
            picked.add(part)
        marks.append(max(0, start - cfg.frames_before_close))
    for assembly in env.task_impl.assemblies:
        target = np.asarray(assembly.rel_pos)
        for i, state in enumerate(states):
            env.set_state(state)
            rel, _ = relative_pose(env.model, env.data, assembly.child, assembly.parent)
            d_xy = np.linalg.norm(rel[:2] - target[:2])
            if d_xy < cfg.insertion_radius and 0.0 <= rel[2] - target[2] < cfg.insertion_height:
                marks.append(i)
                break
    return sorted(set(marks))


def _grasped_part(env, states: np.ndarray, parts: tuple[str, ...]) -> str | None:
    """The first of `parts` the gripper touches over `states` (the frames of a close), or None."""
    from lerobot_juicer.envs.tasks.assembly import touches

    for state in states:
        env.set_state(state)
        for part in parts:
            if touches(env.model, env.data, part, env.gripper_geoms):
                return part
    return None


def propose_bottlenecks(dataset, env, cfg: AutoAnnotationConfig | None = None) -> dict[int, list[int]]:
    """Automatic proposals for every episode of a simulation-recorded dataset."""
    require_sim_state(dataset)
    cfg = cfg or AUTO_ANNOTATION.get(env.task, AutoAnnotationConfig())
    table = read_columns(dataset, ["episode_index", "sim_state", "action"])
    episodes, states, actions = table["episode_index"], table["sim_state"], table["action"]
    out = {}
    for ep in np.unique(episodes):
        rows = episodes == ep
        out[int(ep)] = propose_episode_bottlenecks(env, states[rows], actions[rows, -1], cfg)
    return out


def require_sim_state(dataset) -> None:
    if "sim_state" not in dataset.features:
        raise ValueError(
            f"dataset {dataset.repo_id} at {dataset.root} has no `sim_state` column: bottleneck proposals and "
            "augmentation need simulation-recorded data (juicer-demos, juicer-harvest; a juicer_sim "
            "lerobot-record dataset with `juicer-annotate --states=<its --robot.state_log>`), not real-robot "
            "recordings"
        )
