"""The oracle-exploration benchmark: one real cell, and what its file says about how it was made."""

import json
import shlex

from benchmarks import explore_oracle as eo
from benchmarks.result_files import REPO, _git


def test_a_cell_file_names_its_code_commit_and_a_command_that_reruns_it(tmp_path):
    eo.main(
        [
            "--tasks",
            "balance",
            "--robots",
            "so100",
            "--seeds",
            "1",
            "--first_seed",
            "3",
            "--no-retry",
            "--sampling",
            "canonical",
            "--results_dir",
            str(tmp_path),
        ]
    )
    record = json.loads(
        eo.cell_path(tmp_path, "balance", "so100", retry=False, sampling="canonical").read_text()
    )
    assert record["sampling"] == "canonical"
    # A style's table holds its own cells only.
    assert len(eo.load_records(tmp_path, False, "canonical")) == 1 and eo.load_records(tmp_path, False) == []

    assert [e["seed"] for e in record["episodes"]] == [3]
    assert {k: record[k] for k in eo.versions("balance")} == eo.versions("balance")
    assert eo.versions("balance")["task_version"] != eo.versions("mailbox")["task_version"]
    assert record["git_commit"] == _git(REPO, "rev-parse", "HEAD").stdout.strip()
    assert isinstance(record["git_dirty"], bool)

    argv = shlex.split(record["command"])
    assert argv[:2] == ["python", "benchmarks/explore_oracle.py"]
    again = eo.parse_args(argv[2:])
    assert (again.tasks, again.robots, again.seeds, again.first_seed, again.no_retry, again.sampling) == (
        ["balance"],
        ["so100"],
        1,
        3,
        True,
        "canonical",
    )
