"""warehouse-marl-report --format marl-eval: InstaDeep marl-eval's JSON from run directories.

id-marl-eval 0.0.4 (the release on PyPI) pins pandas==1.4.4, which has no wheel for Python 3.11 and
would replace our pandas 2: it cannot install beside our dependencies, so its loaders' rules are
checked here as they are written in marl-eval's data_process_pipeline and DiagnoseData (lower-case
keys, no comma in an algorithm name, step_<i> entries with step_count / elapsed_time / the metric,
absolute_metrics, one number of steps for every run of a task)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from warehouse_marl.reporting.cli import main
from warehouse_marl.reporting.marl_eval import check_marl_eval, marl_eval_data
from warehouse_marl.reporting.runs import load_runs

ROOT = Path(__file__).resolve().parent.parent


def test_the_committed_results_export_as_valid_marl_eval_json(tmp_path):
    assert main(["results", "--format", "marl-eval", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "marl_eval.json").read_text())
    assert check_marl_eval(data) == []
    runs, skipped = load_runs([ROOT / "results"])
    assert not skipped
    exported = [record for tasks in data.values() for algorithms in tasks.values() for seeds in algorithms.values()
                for record in seeds.values()]
    assert len(exported) == len(runs)  # every committed run, none left out
    assert set(data) == {"rware", "mpe", "continuous"}
    # one task's runs share their number of steps (check_marl_eval); tasks whose runs differ in episode
    # length, budget or number of evaluations are split and named by what differs
    tiny = data["rware"]
    assert "tiny-2ag_100steps_4992000frames" in tiny and "tiny-2ag_500steps_20480000frames" in tiny
    for record in exported:  # the evaluations in order: step_0, step_1, ... at increasing frame counts
        counts = [record[f"step_{i}"]["step_count"] for i in range(len(record) - 1)]
        assert counts and all(later > earlier for earlier, later in zip(counts, counts[1:]))
    finals = sorted(round(r.final_return, 6) for r in runs)
    assert finals == sorted(round(record["absolute_metrics"]["return"][0], 6) for record in exported)


def test_a_task_run_at_one_budget_keeps_the_plain_task_name_and_its_order(tmp_path):
    runs, _ = load_runs([ROOT / "results" / "continuous"])
    data = marl_eval_data(runs)
    assert list(data) == ["continuous"] and list(data["continuous"]) == ["default"]
    ippo = data["continuous"]["default"]["ippo+mask"]["seed_0"]
    run = next(r for r in runs if r.algo == "ippo" and r.seed == 0)
    steps = [ippo[f"step_{i}"] for i in range(len(ippo) - 1)]
    assert [s["step_count"] for s in steps] == [frames for frames, _ in run.curve]
    assert [s["return"] for s in steps] == [[value] for _, value in run.curve]
    assert all(later["elapsed_time"] >= earlier["elapsed_time"] for earlier, later in zip(steps, steps[1:]))
    assert ippo["absolute_metrics"] == {"return": [run.final_return]}


def test_malformed_exports_are_named():
    good = {"step_0": {"step_count": 10, "elapsed_time": 1.0, "return": [1.0]}, "absolute_metrics": {"return": [1.0]}}
    short = {"absolute_metrics": {"return": [1.0]}}
    problems = check_marl_eval({"RWARE": {"tiny-2ag": {"a,b": {"seed_0": good, "seed_1": short}}}})
    assert "'RWARE' is not lower-case" in problems
    assert "algorithm 'a,b' has a comma" in problems
    assert any("different numbers of steps [0, 1]" in p for p in problems)


def test_an_existing_export_is_kept_without_force(tmp_path, capsys):
    (tmp_path / "marl_eval.json").write_text("{}")
    with pytest.raises(SystemExit):
        main(["results/continuous", "--format", "marl-eval", "--out", str(tmp_path)])
    assert "already exists; pass --force" in capsys.readouterr().err
    assert (tmp_path / "marl_eval.json").read_text() == "{}"
