"""The distillation driver: cell settings, result files (skipped, refused naming the field), the table and
plot from them, and one tiny cell run for real through juicer-pipeline. The records the fast tests write
are inputs, not measurements."""

import json

import pytest

from benchmarks import distillation as dist
from benchmarks.result_files import MixedResultsError, first_difference, wilson_interval, write_atomic
from lerobot_juicer.pipeline.scalingup import language_following_score

TASKS = ["drawer_crayon_box_top", "drawer_horse_toy_bottom"]


def _per_task(tasks, k, n, values):
    return dist.counts({t: {k: a, n: b} for t, (a, b) in zip(tasks, values, strict=True)}, k, n)


def _record(domain: str, seed: int, collection, distilled, other=None, **settings) -> dict:
    """A result file as run_cell writes it, from (kept, attempts) and (successes, episodes) per task."""
    cell = dist.make_cell(domain, "so100", seed, 50, 3000, 50)
    tasks = cell.settings["tasks"]
    language = {"skipped": "the distilled policy is not language-conditioned"}
    if other is not None:
        told = _per_task(tasks, "successes", "episodes", other)
        right = _per_task(tasks, "successes", "episodes", distilled)["per_task"]
        score = language_following_score(right, told["per_task"])
        language = {**told, "score": score, "described_as": dict(zip(tasks, tasks[::-1], strict=True))}
    return {
        "settings": {**cell.settings, **settings},
        "result": {
            "collection": _per_task(tasks, "kept", "attempts", collection),
            "distilled": _per_task(tasks, "successes", "episodes", distilled),
            "language": language,
        },
        "provenance": {"git_commit": "0123456789abcdef", "command": dist.cell_command(cell)},
    }


def test_cell_settings_expand_the_domain_and_keep_the_text_encoder_only_where_it_conditions(tmp_path):
    single = dist.make_cell("balance", "so100", 0, 50, 3000, 50).settings
    assert single["tasks"] == ["balance"] and single["text_encoder"] is None  # one task trains without it
    assert single["planner"] == "oracle" and set(single["task_versions"]) == {"balance"}
    drawer = dist.make_cell("drawer", "so100", 0, 50, 3000, 50).settings
    assert len(drawer["tasks"]) == 12 and drawer["text_encoder"] == "openai/clip-vit-base-patch32"
    assert drawer["episode_seconds"] == 60.0, "the quick preset's drawer length, as the recipe runs it"
    assert (
        dist.make_cell("drawer", "so100", 0, 50, 3000, 50, episode_seconds=30.0).settings["episode_seconds"]
        == 30
    )
    # The sampling style is a setting, named in the file and the rerun command where not the default.
    assert single["sampling"] == "diverse" and dist.make_cell("balance", "so100", 0, 50, 3000, 50).name == (
        "balance_so100_e50_t3000_s0"
    )
    canonical = dist.make_cell("balance", "so100", 1, 50, 3000, 50, sampling="canonical")
    assert (
        canonical.settings["sampling"] == "canonical"
        and canonical.name == "balance_so100_e50_t3000_canonical_s1"
    )
    assert "--sampling canonical" in dist.cell_command(canonical)
    assert canonical.pipeline.sampling == "canonical"


def test_a_local_text_encoder_is_recorded_by_its_content_never_its_path(tmp_path):
    for name, weights in (("a", b"one"), ("b", b"two")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.json").write_text("{}")
        (tmp_path / name / "model.safetensors").write_bytes(weights)
    cells = [
        dist.make_cell(",".join(TASKS), "so100", 0, 5, 100, 5, text_encoder=str(tmp_path / n)) for n in "ab"
    ]
    identities = [c.settings["text_encoder"] for c in cells]
    assert identities[0] != identities[1], "two local encoders with other weights are two settings"
    assert all(str(tmp_path) not in json.dumps(c.settings) + dist.cell_command(c) for c in cells)
    assert dist.cell_command(cells[0]).endswith("--text_encoder '<that folder>'")
    assert first_difference(cells[0].settings, cells[1].settings).startswith("text_encoder:")


def test_finished_cell_is_skipped_and_other_settings_are_refused_naming_the_field(
    tmp_path, capsys, monkeypatch
):
    def must_not_run(*args):
        raise AssertionError("no cell may run here")

    monkeypatch.setattr(dist, "run_cell", must_not_run)  # a regression fails at once, not after a real run
    results, runs = tmp_path / "results", tmp_path / "runs"
    write_atomic(results / "balance_so100_e50_t3000_s0.json", _record("balance", 0, [(50, 51)], [(8, 50)]))
    dist.main(["--domains", "balance", "--results_dir", str(results), "--output_dir", str(runs)])
    assert "balance_so100_e50_t3000_s0: done earlier, skipped" in capsys.readouterr().out
    assert not runs.exists(), "a skipped cell starts no pipeline"
    with pytest.raises(SystemExit) as exit_info:
        dist.main(["--domains", "balance", "--eval_episodes", "20", "--results_dir", str(results)])
    assert str(exit_info.value.code) == (
        "error: balance_so100_e50_t3000_s0.json was run with other settings (eval_episodes: 50 vs 20, file vs "
        "this run); move it away or use another --results_dir"
    )
    assert not runs.exists()


def test_a_text_encoder_that_cannot_load_stops_before_any_cell_runs(tmp_path, monkeypatch):
    def must_not_run(*args):
        raise AssertionError("no cell may run here")

    monkeypatch.setattr(dist, "run_cell", must_not_run)
    missing = tmp_path / "no_clip_here"
    argv = ["--domains", "balance", ",".join(TASKS), "--text_encoder", str(missing)]
    with pytest.raises(SystemExit) as exit_info:
        dist.main([*argv, "--results_dir", str(tmp_path / "results")])
    message = str(exit_info.value.code)
    assert message.startswith("error: ") and "no_clip_here" in message and "\n" not in message


def test_report_pools_seeds_per_domain_and_per_task_with_wilson_intervals(tmp_path):
    pair = ",".join(TASKS)
    write_atomic(tmp_path / "a.json", _record("balance", 0, [(50, 51)], [(8, 50)]))
    write_atomic(tmp_path / "b.json", _record("balance", 1, [(49, 52)], [(12, 50)]))
    write_atomic(
        tmp_path / "c.json", _record(pair, 0, [(20, 22), (18, 25)], [(10, 50), (5, 50)], [(2, 50), (5, 50)])
    )
    md, png = dist.write_report(tmp_path)
    table = md.read_text()
    lo, hi = wilson_interval(20, 100)
    assert (
        f"| 20 % (20/100; {100 * lo:.0f} % – {100 * hi:.0f} %) |" in table
    )  # balance's pooled distilled rate
    assert "| so100 | balance | 1 | 0, 1 | 50 / 3000 | diverse | 96 % (99/103; " in table
    assert "| 45.0 / 79.0 |" in table, "ScalingUp's Table 2 beside ours"
    row = next(line for line in table.splitlines() if line.startswith(f"| so100 | {pair} |"))
    assert (
        "| 15 % (15/100; " in row and "| +8 points |" in row
    )  # (16 + 0) / 2: 10 vs 2 and 5 vs 5 of 50, in points
    assert f"| {TASKS[0]} | 91 % (20/22; " in table and "| 4 % (2/50; " in table
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000


def test_a_score_without_a_success_says_it_means_nothing(tmp_path):
    pair = ",".join(TASKS)
    write_atomic(
        tmp_path / "c.json", _record(pair, 0, [(20, 22), (18, 25)], [(0, 50), (0, 50)], [(0, 50), (0, 50)])
    )
    table = dist.write_report(tmp_path)[0].read_text()
    assert "| +0 points (no success: says nothing) |" in table


def test_report_refuses_to_pool_cells_with_other_settings(tmp_path):
    write_atomic(tmp_path / "a.json", _record("balance", 0, [(50, 51)], [(8, 50)]))
    write_atomic(tmp_path / "b.json", _record("balance", 1, [(50, 51)], [(8, 50)], eval_episodes=20))
    with pytest.raises(MixedResultsError, match="differ in eval_episodes: 50 vs 20"):
        dist.write_report(tmp_path)


@pytest.mark.slow
@pytest.mark.timeout(1800)  # one explored episode, two LeRobot subprocesses: ~4 min alone, more under load
def test_a_tiny_cell_runs_the_recipe_and_its_file_holds_the_pipelines_counts(tmp_path, capsys):
    results, runs = tmp_path / "results", tmp_path / "runs"
    argv = ["--domains", "transport", "--explore_episodes", "1", "--train_steps", "20"]
    argv += [
        "--eval_episodes",
        "2",
        "--episode_seconds",
        "5",
        "--results_dir",
        str(results),
        "--threads",
        "2",
    ]
    dist.main([*argv, "--output_dir", str(runs)])
    record = dist.read_result(results / "transport_so100_e1_t20_s0.json")
    [folder] = runs.iterdir()
    state = json.loads((folder / "pipeline_state.json").read_text())
    assert record["result"]["collection"]["per_task"] == state["explore"]["per_task"]
    assert record["result"]["collection"]["kept"] == 1
    info = json.loads((folder / "eval" / "eval_info.json").read_text())
    successes = sum(map(bool, info["per_task"][0]["metrics"]["successes"]))
    assert record["result"]["distilled"] == {
        "successes": successes,
        "episodes": 2,
        "per_task": {"transport": {"successes": successes, "episodes": 2}},
    }
    assert record["provenance"]["command"].startswith("python benchmarks/distillation.py --domains transport")
    assert record["provenance"]["threads"] == 2
    assert str(tmp_path) not in json.dumps(record)
    dist.main([*argv, "--output_dir", str(runs)])
    assert "transport_so100_e1_t20_s0: done earlier, skipped" in capsys.readouterr().out
