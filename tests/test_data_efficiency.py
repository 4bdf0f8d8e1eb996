"""The data-efficiency driver's pure parts: cell settings, result files, skipping and refusing, the
Wilson interval and the table. The result files here are inputs the tests write, not measurements."""

import json
import subprocess

import pytest

from benchmarks import data_efficiency as de
from benchmarks import result_files as rf
from lerobot_juicer.pipeline.loop import PipelineConfig

TASK, ROBOT = "peg_in_hole", "so100"


def _record(condition: str, seed: int, successes: int, episodes: int = 50, **settings) -> dict:
    cell = de.make_cell(condition, TASK, ROBOT, seed, episodes)
    kept = 0 if cell.settings["harvest_episodes"] == 0 else 6
    return {
        "label": de.CONDITIONS[condition].label,
        "settings": {**cell.settings, **settings},
        "result": {
            "successes": successes,
            "episodes": episodes,
            "demos": cell.settings["demos"],
            "augmentations": cell.settings["augment"],
            "rollouts_kept": kept,
        },
        "provenance": {"git_commit": "0123456789abcdef", "command": de.cell_command(cell, {})},
    }


def _write(results_dir, name: str, record: dict) -> None:
    rf.write_atomic(results_dir / f"{name}.json", record)


def test_wilson_interval_matches_newcombe_1998():
    # Newcombe, Statistics in Medicine 17 (1998), Table I, method 3 (score interval without correction).
    expected = {(81, 263): (0.2553, 0.3662), (15, 148): (0.0624, 0.1605), (0, 20): (0.0, 0.1611)}
    expected[(1, 29)] = (0.0061, 0.1718)
    for (k, n), (lo, hi) in expected.items():
        got = rf.wilson_interval(k, n)
        assert got == pytest.approx((lo, hi), abs=5e-5), (k, n)
    assert rf.wilson_interval(20, 20) == pytest.approx((1 - 0.1611, 1.0), abs=5e-5)
    with pytest.raises(ValueError, match="3/2"):
        rf.wilson_interval(3, 2)


def test_cell_settings_switch_methods_by_size_and_shrink_keeps_them_off():
    bc = de.make_cell("bc10", TASK, ROBOT, 1, 50, shrink={"demos": 2, "augment": 2, "train_steps": 20})
    assert bc.name == "peg_in_hole_bc10_s1"
    assert (bc.settings["demos"], bc.settings["augment"], bc.settings["harvest_episodes"]) == (2, 0, 0)
    assert bc.settings["train_steps"] == 20 and bc.settings["eval_episodes"] == 50
    taci = de.make_cell("taci", TASK, ROBOT, 1, 50, shrink={"augment": 2})
    assert taci.settings["augment"] == 2 and taci.settings["harvest_episodes"] > 0
    assert bc.digest() != de.make_cell("bc10", TASK, ROBOT, 2, 50, shrink={"demos": 2}).digest()
    with pytest.raises(ValueError, match="unknown condition 'bc11'"):
        de.make_cell("bc11", TASK, ROBOT, 0, 50)


def test_visuomotor_cells_see_both_cameras_and_no_part_poses():
    state = de.make_cell("taci", TASK, ROBOT, 0, 50).settings
    pixels = de.make_cell("taci_pixels", TASK, ROBOT, 0, 50).settings
    assert state["obs_type"] == "state" and "--policy.cameras=[]" in state["policy_args"]
    assert pixels["obs_type"] == "pixels_agent_pos" and pixels["image_size"] == 64
    assert not [a for a in pixels["policy_args"] if a.startswith("--policy.cameras=")]
    assert rf.first_difference(state, pixels).startswith("condition:")


def test_screwed_cells_are_named_commanded_and_tabled_apart_and_older_files_read_as_unscrewed(tmp_path):
    screwed = de.make_cell("bc10", "one_leg", ROBOT, 0, 50, screw=True)
    plain = de.make_cell("bc10", "one_leg", ROBOT, 0, 50)
    assert (screwed.name, plain.name) == ("one_leg_screwed_bc10_s0", "one_leg_bc10_s0")
    assert screwed.pipeline.env.screw and not plain.pipeline.env.screw
    assert "--screw" in de.cell_command(screwed, {}) and "--screw" not in de.cell_command(plain, {})
    assert rf.first_difference(plain.settings, screwed.settings) == "screw: False vs True"
    older = {k: v for k, v in _record("bc10", 0, 20)["settings"].items() if k != "screw"}
    assert de.is_done(_written(tmp_path, "peg_in_hole_bc10_s0", older), _record("bc10", 0, 20)["settings"])
    records = {
        "a.json": _record("bc10", 0, 20, task="one_leg", screw=True),
        "b.json": _record("bc10", 0, 30, task="one_leg"),
    }
    assert [key[0] for key in de.group_rows(records)] == ["one_leg", "one_leg screwed"]


def test_the_collect_cell_retries_rollouts_and_older_files_read_as_one_rollout_per_slot(tmp_path):
    collect = de.make_cell("taci_collect", TASK, ROBOT, 0, 50)
    taci = de.make_cell("taci", TASK, ROBOT, 0, 50)
    assert collect.pipeline.sizes().harvest_attempts == 5 and taci.pipeline.sizes().harvest_attempts is None
    assert collect.settings["harvest_episodes"] == taci.settings["harvest_episodes"] == 10
    assert rf.first_difference(taci.settings, collect.settings) == "condition: 'taci' vs 'taci_collect'"
    # A file from before the field holds a plain TA&CI cell: one rollout per slot.
    older = {k: v for k, v in taci.settings.items() if k != "harvest_attempts"}
    assert de.is_done(_written(tmp_path, "peg_in_hole_taci_s0", older), taci.settings)
    with pytest.raises(ValueError, match="--harvest_attempts must be positive"):
        PipelineConfig(harvest_attempts=0)


def _written(results_dir, name: str, settings: dict):
    record = _record(settings["condition"], settings["seed"], 20)
    _write(results_dir, name, {**record, "settings": settings})
    return results_dir / f"{name}.json"


def test_task_version_follows_code_not_comments():
    source = 'R = 0.008\n\n\nclass Leg:\n    """A leg."""\n\n    def f(self):\n        return R\n'
    reworded = source.replace('"""A leg."""', '"""A round leg."""').replace("R = 0.008", "R = 0.008  # m")
    assert rf.code_digest(reworded) == rf.code_digest(source)
    assert rf.code_digest(source.replace("0.008", "0.009")) != rf.code_digest(source)
    assert de.task_version("peg_in_hole") != de.task_version("one_leg")


def test_package_digest_covers_every_module_by_name_and_follows_code_not_comments(tmp_path, monkeypatch):
    pkg = tmp_path / "expertpkg"
    (pkg / "inner").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "inner" / "__init__.py").write_text("")
    (pkg / "inner" / "grasp.py").write_text("DEPTH = 0.01\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = rf.package_digest("expertpkg")
    (pkg / "inner" / "grasp.py").write_text("DEPTH = 0.01  # m, behind the pads\n")
    assert rf.package_digest("expertpkg") == before
    (pkg / "inner" / "grasp.py").write_text("DEPTH = 0.02\n")
    assert rf.package_digest("expertpkg") != before, "a submodule's code is part of the digest"


def test_finished_cell_is_skipped_without_running(tmp_path, capsys):
    results, runs = tmp_path / "results", tmp_path / "runs"
    _write(results, "peg_in_hole_bc10_s0", _record("bc10", 0, 20))
    before = (results / "peg_in_hole_bc10_s0.json").read_text()
    de.main(
        ["--conditions", "bc10", "--seeds", "0", "--results_dir", str(results), "--output_dir", str(runs)]
    )
    assert "peg_in_hole_bc10_s0: done earlier, skipped" in capsys.readouterr().out
    assert not runs.exists(), "a skipped cell starts no pipeline"
    assert (results / "peg_in_hole_bc10_s0.json").read_text() == before


def test_result_from_other_settings_is_refused_naming_the_field(tmp_path, capsys):
    results, runs = tmp_path / "results", tmp_path / "runs"
    _write(results, "peg_in_hole_ta_s1", _record("ta", 1, 20, episodes=20))
    argv = ["--conditions", "bc10", "ta", "--seeds", "1", "--results_dir", str(results)]
    with pytest.raises(SystemExit) as exit_info:
        de.main([*argv, "--output_dir", str(runs)])
    message = str(exit_info.value.code)
    assert message == (
        "error: peg_in_hole_ta_s1.json was run with other settings (eval_episodes: 20 vs 50, file vs "
        "this run); move it away or use another --results_dir"
    )
    assert not runs.exists(), "no cell runs, not even the missing bc10 one planned before it"


def test_unreadable_result_file_is_reported(tmp_path):
    (tmp_path / "peg_in_hole_bc10_s0.json").write_text('{"settings": {"seed": 0}}')
    with pytest.raises(ValueError, match=r"missing settings\.condition, .*result\.successes"):
        de.read_result(tmp_path / "peg_in_hole_bc10_s0.json")


def test_report_pools_seeds_and_writes_table_and_plot(tmp_path):
    _write(tmp_path, "peg_in_hole_bc10_s0", _record("bc10", 0, 20))
    _write(tmp_path, "peg_in_hole_bc10_s1", _record("bc10", 1, 25))
    _write(tmp_path, "peg_in_hole_taci_pixels_s0", _record("taci_pixels", 0, 30))
    md, png = de.write_report(tmp_path)
    table = md.read_text()
    lo, hi = rf.wilson_interval(45, 100)
    assert (round(100 * lo), round(100 * hi)) == (36, 55)
    assert (
        "| DP-BC, 10 demos | joints + part poses | 10 + 0 + 0 | 0, 1 | 45 % | 40 % | 50 % | 45/100 "
        "| 36 % – 55 % |" in table
    )
    assert (
        "| +TA&CI (cameras) | joints + 2 cameras 64² | 10 + 24 + 6 | 0 | 60 % | 60 % | 60 % | 30/50 |"
        in table
    )
    assert table.index("DP-BC, 10 demos |") < table.index("+TA&CI (cameras)"), "rows in CONDITIONS order"
    assert "### peg_in_hole on so100" in table and "commits 0123456." in table
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000


def test_a_cell_without_a_success_or_without_a_failure_is_plotted(tmp_path):
    # Wilson's bounds at 0/n and n/n are exactly 0 and 1: the plot's error bars never dip below zero.
    assert rf.wilson_interval(0, 50)[0] == 0.0 and rf.wilson_interval(50, 50)[1] == 1.0
    _write(tmp_path, "peg_in_hole_bc10_s0", _record("bc10", 0, 0))
    _write(tmp_path, "peg_in_hole_taci_s0", _record("taci", 0, 50))
    md, png = de.write_report(tmp_path)
    assert "| 0/50 | 0 % – 7 % |" in md.read_text() and "| 50/50 | 93 % – 100 % |" in md.read_text()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_refuses_to_pool_cells_with_other_settings(tmp_path):
    _write(tmp_path, "peg_in_hole_bc10_s0", _record("bc10", 0, 20))
    _write(tmp_path, "peg_in_hole_bc10_s1", _record("bc10", 1, 25, train_steps=900))
    with pytest.raises(rf.MixedResultsError, match="differ in train_steps: 1500 vs 900"):
        de.write_report(tmp_path)


def test_commit_commits_only_the_cell_file(tmp_path, monkeypatch):
    for key, value in {"GIT_AUTHOR_NAME": "t", "GIT_COMMITTER_NAME": "t"}.items():
        monkeypatch.setenv(key, value)
    monkeypatch.setenv("GIT_AUTHOR_EMAIL", "t@example.com")
    monkeypatch.setenv("GIT_COMMITTER_EMAIL", "t@example.com")
    git = ["git", "-C", str(tmp_path)]
    subprocess.run([*git, "init", "-q"], check=True)
    (tmp_path / "other.txt").write_text("staged, not for this commit")
    subprocess.run([*git, "add", "other.txt"], check=True)
    path = tmp_path / "peg_in_hole_bc10_s0.json"
    path.write_text(json.dumps({"x": 1}))
    rf.commit_file(path, "data_efficiency: peg_in_hole_bc10_s0: 1/2 successes")
    log = subprocess.run([*git, "log", "--name-only", "--format=%s"], capture_output=True, text=True).stdout
    assert log.split() == ["data_efficiency:", "peg_in_hole_bc10_s0:", "1/2", "successes", path.name]
    rf.commit_file(path, "again")  # committed already: nothing to do
    count = subprocess.run([*git, "rev-list", "--count", "HEAD"], capture_output=True, text=True).stdout
    assert count.strip() == "1"
    (tmp_path / ".gitignore").write_text("outputs/\n")
    ignored = tmp_path / "outputs" / "peg_in_hole_bc10_s1.json"
    ignored.parent.mkdir()
    ignored.write_text("{}")
    with pytest.raises(rf.GitError, match="git add peg_in_hole_bc10_s1.json failed: .*ignored"):
        rf.commit_file(ignored, "not committed")
