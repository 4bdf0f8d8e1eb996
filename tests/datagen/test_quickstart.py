from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_juicer.scripts.juicer_quickstart import QuickstartConfig, run


def test_quickstart_writes_a_dataset_stock_lerobot_loads(tmp_path):
    cfg = QuickstartConfig(num_episodes=1, image_size=48, output_dir=tmp_path / "qs", seed=0)
    summary = run(cfg)
    assert summary["success_rate"] == 1.0  # the scripted peg insertion succeeds on this seed
    ds = LeRobotDataset(cfg.repo_id, root=tmp_path / "qs" / "dataset")
    assert ds.num_episodes == 1 and ds.num_frames == summary["frames"] > 100
    frame = ds[0]
    assert frame["observation.images.front"].shape == (3, 48, 48)
    assert frame["observation.state"].shape == (6,) and frame["action"].shape == (6,)
    assert frame["task"] == "pick up the square peg and insert it into the hole"
    assert ds.meta.robot_type == "so100_follower"
    assert (tmp_path / "qs" / "contact_sheet.png").stat().st_size > 0
