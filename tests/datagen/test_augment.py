import mujoco
import numpy as np
import pytest
from lerobot.datasets.aggregate import aggregate_datasets
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_juicer.datagen.annotation.flags import (
    BOTTLENECK,
    load_dataset,
    read_bottlenecks,
    write_bottlenecks,
)
from lerobot_juicer.datagen.augmentation.augment import (
    AugmentConfig,
    Perturbation,
    PerturbationConfig,
    parts_match,
    replay_frames,
    run,
)
from lerobot_juicer.datagen.dataset.config import DatasetConfig, DatasetRef
from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset
from lerobot_juicer.envs.env import JuicerEnv
from lerobot_juicer.envs.naming import PART_PREFIX


def _augment(source, out, n=3, seed=0, override=None, **pert):
    cfg = AugmentConfig(
        input=DatasetRef(root=source),
        dataset=DatasetConfig(repo_id="local/juicer_augmented", root=out, num_episodes=n),
        seed=seed,
        max_attempts=1,
        keep_failures=False,
        perturbation=PerturbationConfig(**pert),
    )
    return run(cfg, perturbation_override=override)


def test_auto_annotation_marks_the_grasp_and_the_insertion(annotated_peg_demos):
    marks = read_bottlenecks(load_dataset("local/peg_demos", annotated_peg_demos))
    assert set(marks) == {0, 1}
    for frames in marks.values():
        assert len(frames) == 2  # before the gripper closes, and as the peg starts into the hole
        grasp, insertion = frames
        assert 40 <= grasp <= 70 and insertion > grasp + 50


def test_augmented_episode_starts_perturbed_and_flags_the_handover_to_the_demonstration(
    annotated_peg_demos, tmp_path
):
    report = _augment(annotated_peg_demos, tmp_path / "aug", n=2, radius=(0.03, 0.03))
    assert report.successes >= 1
    aug = LeRobotDataset("local/juicer_augmented", root=tmp_path / "aug")
    src = load_dataset("local/peg_demos", annotated_peg_demos)
    env = env_from_dataset(annotated_peg_demos, obs_type="state")
    ep0 = aug.meta.episodes
    first = aug[int(ep0["dataset_from_index"][0])]
    source_ep, bottleneck = int(first["source_episode"].item()), int(first["source_frame"].item())
    assert first["source"] == "augmented"
    src_row = int(src.meta.episodes["dataset_from_index"][source_ep]) + bottleneck
    env.set_state(src[src_row]["sim_state"].numpy())
    tcp_bottleneck = env.data.site("robot/tcp").xpos.copy()
    env.set_state(first["sim_state"].numpy())
    tcp_start = env.data.site("robot/tcp").xpos.copy()
    # Starts away from the bottleneck by about the sampled distance (IK and tracking within a few mm).
    assert np.linalg.norm(tcp_start - tcp_bottleneck) == pytest.approx(0.03, abs=0.006)
    # A frame carries the bottleneck flag where the correction hands over to the demonstration.
    last = int(ep0["dataset_to_index"][0]) - 1
    flags = [int(aug[i][BOTTLENECK].item()) for i in range(int(ep0["dataset_from_index"][0]), last + 1)]
    assert sum(flags) == 1


def _paper_drop_n_last_frames() -> int:
    """What lerobot-train gives its sampler for the shipped paper config (`cfg.policy.drop_n_last_frames`)."""
    import draccus
    from lerobot.configs.train import TrainPipelineConfig

    import lerobot_juicer.policies.juicer_dp.configuration_juicer_dp  # noqa: F401  (registers juicer_dp)
    from lerobot_juicer.configs import config_path

    with draccus.config_type("json"):
        cfg = draccus.parse(
            TrainPipelineConfig, str(config_path("juicer_dp_paper")), args=["--dataset.repo_id=local/any"]
        )
    return cfg.policy.drop_n_last_frames


def test_every_corrective_frame_starts_training_samples_with_the_paper_config(annotated_peg_demos, tmp_path):
    from lerobot.datasets import EpisodeAwareSampler

    drop = _paper_drop_n_last_frames()
    assert drop == 24  # horizon 32 - 8 action steps - 1 observation step + 1
    # Four candidates: each (episode, bottleneck) pair of the two demonstrations once, grasp and insertion.
    report = _augment(annotated_peg_demos, tmp_path / "aug", n=4)
    assert report.successes >= 1, report.failure_reasons
    aug = LeRobotDataset("local/juicer_augmented", root=tmp_path / "aug")
    src = load_dataset("local/peg_demos", annotated_peg_demos)
    episodes = aug.meta.episodes
    sampler = EpisodeAwareSampler(
        episodes["dataset_from_index"], episodes["dataset_to_index"], drop_n_last_frames=drop
    )
    sampled = np.asarray(sampler.indices)
    table = aug.hf_dataset.select_columns(["index", "source_episode", "source_frame", "action", BOTTLENECK])
    table = table.with_format("numpy")[:]
    src_actions = np.asarray(src.hf_dataset.select_columns(["action"]).with_format("numpy")[:]["action"])
    for ep in range(aug.num_episodes):
        rows = np.arange(int(episodes["dataset_from_index"][ep]), int(episodes["dataset_to_index"][ep]))
        handover = int(np.flatnonzero(table[BOTTLENECK][rows].reshape(-1))[0])
        corrective = table["index"][rows[:handover]]
        samples = np.isin(sampled, table["index"][rows]).sum()
        assert len(corrective) > 0 and samples >= len(corrective), (ep, samples, len(corrective))
        assert np.isin(corrective, sampled).all()  # each corrective frame is some sample's observation
        # After the handover the demonstration is replayed to its end.
        source_ep, b = int(table["source_episode"][rows[0]]), int(table["source_frame"][rows[handover]])
        first, last = (
            int(src.meta.episodes[k][source_ep]) for k in ("dataset_from_index", "dataset_to_index")
        )
        replayed = table["action"][rows[handover : handover + last - first - b]]
        np.testing.assert_allclose(replayed, src_actions[first + b : last], atol=1e-5)


def test_a_demonstration_that_ends_soon_after_the_bottleneck_has_its_last_action_held():
    assert replay_frames(length=40, bottleneck=10, min_replay=5) == list(range(10, 40))
    assert replay_frames(length=40, bottleneck=37, min_replay=5) == [37, 38, 39, 39, 39]


def test_a_perturbation_that_knocks_a_part_is_rejected(annotated_peg_demos, tmp_path):
    dataset = load_dataset("local/peg_demos", annotated_peg_demos)
    grasp = read_bottlenecks(dataset)[1][0]  # episode 1's pre-grasp state: open jaws around the standing peg
    write_bottlenecks(dataset, {1: [grasp]})
    # Sweeping 4 cm diagonally at that height drags the peg over; the correction cannot stand it back up.
    sweep = Perturbation(offset=np.array([0.03, 0.03, -0.01]), rotation=np.eye(3))
    report = _augment(annotated_peg_demos, tmp_path / "knock", n=1, override=sweep)
    assert report.successes == 0
    assert report.failure_reasons == {"peg not where the demonstration had it (position)": 1}
    # The same bottleneck with a clean 2 cm lift is accepted: the rejection is the knock's doing.
    lift = Perturbation(offset=np.array([0.0, 0.0, 0.02]), rotation=np.eye(3))
    assert _augment(annotated_peg_demos, tmp_path / "lift", n=1, override=lift).successes == 1


def _turn_part(env, part: str, axis, degrees: float) -> None:
    """Turn `part` in place about one of its own axes."""
    joint = env.model.joint(PART_PREFIX + part)
    quat = env.data.qpos[joint.qposadr[0] + 3 : joint.qposadr[0] + 7]
    turn = np.concatenate(
        [[np.cos(np.deg2rad(degrees) / 2)], np.sin(np.deg2rad(degrees) / 2) * np.asarray(axis)]
    )
    turned = np.zeros(4)
    mujoco.mju_mulQuat(turned, quat.copy(), turn)
    quat[:] = turned
    mujoco.mj_forward(env.model, env.data)


def test_the_check_point_ignores_turns_a_part_looks_the_same_under():
    """What the success rule ignores the check ignores too: the lamp's bulb is round about its axis (a tilt
    counts), the shade is judged by position only, the base (a parent, no symmetry) by its full turn."""
    env = JuicerEnv(task="lamp", robot="so100", obs_type="state")
    env.reset(seed=0)
    demo = env.get_state()
    cfg = PerturbationConfig()
    for part, axis, degrees, kept in [
        ("bulb", (0, 0, 1), 90, True),
        ("shade", (0, 0, 1), 45, True),
        ("bulb", (1, 0, 0), 2 * cfg.rot_tol_deg, False),
        ("shade", (0, 1, 0), 2 * cfg.rot_tol_deg, True),
        ("base", (0, 0, 1), 2 * cfg.rot_tol_deg, False),
    ]:
        env.set_state(demo)
        _turn_part(env, part, axis, degrees)
        ok, reason = parts_match(env, demo, cfg)
        assert ok is kept, (part, axis, degrees)
        assert reason == ("" if kept else f"{part} not where the demonstration had it (rotation)")


def test_seed_reproduces_the_output(annotated_peg_demos, tmp_path):
    a = _augment(annotated_peg_demos, tmp_path / "a", n=2, seed=3)
    b = _augment(annotated_peg_demos, tmp_path / "b", n=2, seed=3)
    assert a.successes == b.successes
    da = LeRobotDataset("local/juicer_augmented", root=tmp_path / "a")
    db = LeRobotDataset("local/juicer_augmented", root=tmp_path / "b")
    assert da.num_frames == db.num_frames
    sa = np.stack([da[i]["sim_state"].numpy() for i in range(0, da.num_frames, 7)])
    sb = np.stack([db[i]["sim_state"].numpy() for i in range(0, db.num_frames, 7)])
    np.testing.assert_array_equal(sa, sb)


def test_output_merges_with_its_source(annotated_peg_demos, tmp_path):
    _augment(annotated_peg_demos, tmp_path / "aug", n=2)
    aggregate_datasets(
        ["local/peg_demos", "local/juicer_augmented"],
        "local/all",
        roots=[annotated_peg_demos, tmp_path / "aug"],
        aggr_root=tmp_path / "all",
    )
    merged = LeRobotDataset("local/all", root=tmp_path / "all")
    aug = LeRobotDataset("local/juicer_augmented", root=tmp_path / "aug")
    assert merged.num_episodes == 2 + aug.num_episodes
    assert set(merged[merged.num_frames - 1]) >= {"sim_state", "source", BOTTLENECK}


def test_errors_for_real_robot_data_and_missing_annotations(peg_demos, tmp_path):
    with pytest.raises(ValueError, match="juicer-annotate"):
        _augment(peg_demos, tmp_path / "aug")
    from lerobot.datasets.dataset_tools import remove_feature

    stripped = remove_feature(
        load_dataset("local/peg_demos", peg_demos),
        "sim_state",
        output_dir=tmp_path / "real",
        repo_id="local/real",
    )
    with pytest.raises(ValueError, match="simulation-recorded"):
        _augment(stripped.root, tmp_path / "aug2")


def test_end_effector_datasets_are_augmented_in_their_own_action_space(tmp_path):
    from lerobot_juicer.datagen.annotation.flags import propose_bottlenecks
    from lerobot_juicer.datagen.dataset.config import GenerationConfig
    from lerobot_juicer.datagen.dataset.generate import generate
    from lerobot_juicer.datagen.experts.peg_waypoints import PegWaypointFactory
    from lerobot_juicer.datagen.recording.producers import ExpertProducer
    from lerobot_juicer.envs.configs import JuicerAssemblyEnvConfig

    env_cfg = JuicerAssemblyEnvConfig(task="peg_in_hole", action_space="ee", obs_type="state")
    root = tmp_path / "ee_demos"
    gen = GenerationConfig(
        dataset=DatasetConfig(repo_id="local/ee_demos", root=root, num_episodes=1), max_attempts=1
    )
    generate(
        gen,
        env_cfg.generation_kwargs(),
        env_cfg.dataset_features(),
        30,
        "so100_follower",
        ExpertProducer(PegWaypointFactory(), record_action_space="ee"),
        generator="test",
    )
    dataset = load_dataset("local/ee_demos", root)
    assert dataset.features["action"]["shape"] == (10,)
    write_bottlenecks(dataset, propose_bottlenecks(dataset, env_from_dataset(root)))
    report = _augment(root, tmp_path / "aug", n=2)
    assert report.successes >= 1, report.failure_reasons
    aug = LeRobotDataset("local/juicer_augmented", root=tmp_path / "aug")
    action = aug[0]["action"].numpy()
    assert action.shape == (10,) and 0.0 <= action[-1] <= 100.0  # xyz, 6-D rotation, gripper
    np.testing.assert_allclose(np.linalg.norm(action[3:6]), 1.0, atol=1e-4)  # a rotation column
