"""warehouse-marl-tune: searches refused at start (unknown key, empty range, storage, another search
under the same name), a dead worker's trial failed and queued again, the winner's experiment composing
and training, the Student-t interval of the re-runs; the learning tier runs a real two-worker search
through the CLI with joblib, kills a worker with SIGKILL mid-trial and reruns the command."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf

optuna = pytest.importorskip("optuna")

from training_app import run_in_process  # noqa: E402

from warehouse_marl.reporting.tuning import Candidate, mean_interval  # noqa: E402
from warehouse_marl.tune import (  # noqa: E402
    HOST,
    TuneError,
    TuneSettings,
    check_search,
    export_experiment,
    open_storage,
    open_study,
    parse_search,
    parse_tune,
    recover_dead_trials,
    storage_url,
)

ROOT = Path(__file__).resolve().parent.parent
QUICK = ROOT / "conf" / "search" / "quick.yaml"


def quick_search(**params):
    """conf/search/quick.yaml with ``params`` added to (or, for a value of None, removed from) its space."""
    node = OmegaConf.load(QUICK)
    for key, spec in params.items():
        if spec is None:
            del node.params[key]
        else:
            node.params[key] = spec
    return node


def test_a_key_that_does_not_exist_is_refused_naming_the_closest():
    search = parse_search(quick_search(**{"algo.lrr": {"type": "float", "low": 1e-4, "high": 1e-2}}))
    with pytest.raises(TuneError, match=r"no key 'algo.lrr'.*Did you mean 'algo.lr'\?"):
        check_search(search)


def test_a_conditional_key_is_checked_where_its_condition_holds():
    # qmix has target_update_interval, ippo has not: the key exists only where algo=qmix
    good = quick_search(**{"algo": {"type": "categorical", "choices": ["ippo", "qmix"]},
                           "algo.target_update_interval": {"type": "int", "low": 20, "high": 200,
                                                           "when": {"algo": "qmix"}}})
    good.params["algo.lr"]["low"] = 1e-4
    del good.params["algo.epochs"]  # an ippo key: searched unconditionally it would not exist for qmix
    assert "algo" in check_search(parse_search(good))
    bad = quick_search(**{"algo": {"type": "categorical", "choices": ["ippo", "qmix"]},
                          "algo.target_update_interval": {"type": "int", "low": 20, "high": 200,
                                                          "when": {"algo": "ippo"}}})
    with pytest.raises(TuneError, match="no key 'algo.target_update_interval'"):
        check_search(parse_search(bad))


@pytest.mark.parametrize("spec, message", [
    ({"type": "float", "low": 0.01, "high": 0.01}, r"range \[0.01, 0.01\] is empty"),
    ({"type": "int", "low": 8, "high": 2}, r"range \[8, 2\] is empty"),
    ({"type": "float", "low": 0.0, "high": 1.0, "log": True}, "log range needs low > 0"),
    ({"type": "categorical", "choices": []}, "empty list of choices"),
    ({"type": "uniform", "low": 0, "high": 1}, "valid choices: \\['float', 'int', 'categorical'\\]"),
])
def test_an_empty_or_malformed_range_is_refused(spec, message):
    with pytest.raises(TuneError, match=message):
        parse_search(quick_search(**{"algo.clip_epsilon": spec}))


def test_a_bound_the_training_checks_refuse_is_refused_at_start():
    search = parse_search(quick_search(**{"algo.lr": {"type": "float", "low": -1.0, "high": 1e-2}}))
    with pytest.raises(TuneError, match="algo.lr=-1.0 is refused by the training config"):
        check_search(search)


@pytest.mark.parametrize("url, message", [
    ("sqlite:////no/such/directory/study.db", "cannot be opened"),
    ("no-scheme-here", "is not a storage URL"),
    ("nosuchdialect://user@host/db", "cannot be opened"),
    ("journal:/no/such/directory/study.journal", "no directory /no/such/directory"),
])
def test_a_storage_url_that_cannot_be_opened_is_refused(url, message):
    with pytest.raises(TuneError, match=message):
        open_storage(url, TuneSettings(storage=url))


def test_a_study_name_existing_with_another_search_space_is_refused(tmp_path):
    url = f"sqlite:///{tmp_path / 'quick.db'}"
    settings = TuneSettings(storage=url)
    first = parse_search(quick_search())
    open_study(first, open_storage(url, settings), eval_interval=640, worker=0)
    open_study(first, open_storage(url, settings), eval_interval=640, worker=1)  # the same search continues
    changed = quick_search()
    changed.params["algo.lr"]["high"] = 0.5
    with pytest.raises(TuneError, match=r"exists in the storage with another search: params.algo.lr was "
                                        r"float \[1e-05, 0.1\] log, now float \[1e-05, 0.5\] log"):
        open_study(parse_search(changed), open_storage(url, settings), eval_interval=640, worker=0)


def _tune_config(tmp_path: Path, overrides: list[str], params: dict):
    """The tune app's composed config (what each worker of ``warehouse-marl-tune search=quick`` gets),
    with ``params`` merged into its search space (its keys hold dots, which command-line overrides split)."""
    from hydra import compose, initialize_config_module
    from omegaconf import open_dict

    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        cfg = compose(config_name="tune", overrides=["search=quick", f"tune.dir={tmp_path / 'quick'}", *overrides])
    with open_dict(cfg):
        for key, spec in params.items():
            cfg.search.params[key] = {**cfg.search.params.get(key, {}), **spec}
    return cfg


@pytest.mark.parametrize("overrides, params, message", [
    ([], {"algo.lrr": {"type": "float", "low": 0.1, "high": 0.2}}, "no key 'algo.lrr'"),
    ([], {"algo.epochs": {"low": 4, "high": 4}}, r"range \[4, 4\] is empty"),
    (["tune.storage=sqlite:////no/such/directory/quick.db"], {}, "cannot be opened"),
    ([], {"algo.lr": {"high": 0.5}}, "exists in the storage with another search"),
], ids=["unknown key", "empty range", "storage", "another search"])
def test_the_app_refuses_a_bad_search_before_any_trial_runs(tmp_path, overrides, params, message):
    """Each refusal of the issue's list through a worker of the app (tune_worker, what the command runs):
    the error names the problem, and no trial has started (no trial directory, nothing asked of the study)."""
    from warehouse_marl.tune import storage_url, tune_worker

    default = TuneSettings(dir=str(tmp_path / "quick"))  # the default storage, tuning/quick.db
    url = storage_url(default, parse_search(quick_search()))
    if message.startswith("exists"):  # the study of that name, made by the shipped search
        open_study(parse_search(quick_search()), open_storage(url, default), eval_interval=640, worker=0)
    with pytest.raises(TuneError, match=message):
        tune_worker(_tune_config(tmp_path, overrides, params))
    assert not (tmp_path / "quick" / "tuning" / "trials").exists()
    if Path(url[len("sqlite:///"):]).exists():
        assert optuna.load_study(study_name="quick", storage=url).trials == []


def test_a_dead_workers_trial_is_failed_and_queued_again_and_a_live_ones_is_left(tmp_path):
    url = f"sqlite:///{tmp_path / 'quick.db'}"
    settings = TuneSettings(storage=url, max_retry=1)
    search = parse_search(quick_search())
    study = open_study(search, open_storage(url, settings), eval_interval=640, worker=0)
    finished = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(finished.stdout)  # a process that has exited: what SIGKILL leaves behind
    dead, live = study.ask(), study.ask()
    for trial, pid in ((dead, dead_pid), (live, os.getpid())):
        trial.suggest_float("algo.lr", 1e-5, 1e-1, log=True)
        trial.set_user_attr("worker_host", HOST)
        trial.set_user_attr("worker_pid", pid)
        trial.set_user_attr("worker_trial", trial.number)
    assert recover_dead_trials(study, settings) == [dead.number]
    states = {t.number: t.state for t in study.get_trials()}
    assert states[dead.number] == optuna.trial.TrialState.FAIL
    assert states[live.number] == optuna.trial.TrialState.RUNNING
    waiting = study.get_trials(states=(optuna.trial.TrialState.WAITING,))
    assert [t.params for t in waiting] == [study.trials[dead.number].params]
    assert recover_dead_trials(study, settings) == []  # once only
    # the retry carries a copy of the dead trial's worker attributes; a live worker that has just taken it
    # (RUNNING, not yet claimed for its own number) is not mistaken for the dead one
    retry = study.ask()
    assert retry.number == waiting[0].number and retry.user_attrs["worker_pid"] == dead_pid
    assert recover_dead_trials(study, settings) == []
    assert study.trials[retry.number].state == optuna.trial.TrialState.RUNNING


def test_student_t_interval_of_three_seeds():
    interval = mean_interval([1.0, 2.0, 3.0])
    # mean 2, sample sd 1, t(0.975, 2 dof) = 4.302653: half width 4.302653 / sqrt(3) = 2.484138
    assert interval.mean == pytest.approx(2.0)
    assert (interval.low, interval.high) == pytest.approx((2.0 - 2.484138, 2.0 + 2.484138), abs=1e-5)
    assert mean_interval([5.0]).low == mean_interval([5.0]).high == 5.0


def test_the_winners_experiment_composes_and_trains(tmp_path):
    search = parse_search(quick_search())
    groups = check_search(search)
    best = Candidate(3, "quick trial 3", -80.0, {"algo.lr": 0.00123, "algo.epochs": 2}, {100: -80.0, 101: -84.0})
    path = export_experiment(search, best, groups, TuneSettings(export_dir=str(tmp_path / "experiment")))
    assert path.name == "tuned_quick.yaml"
    run = run_in_process("experiment=tuned_quick", f"hydra.searchpath=[file://{tmp_path}]", run_dir=tmp_path / "run")
    assert run.settings.algo.lr == pytest.approx(0.00123) and run.settings.algo.epochs == 2
    assert run.settings.experiment == "tuned_quick" and run.settings.env.name == "mpe_simple_spread"
    assert run.trainer.frames >= run.settings.train.total_frames
    # a file of that name that the command did not write is never replaced
    path.write_text("# my own experiment\n")
    with pytest.raises(TuneError, match="was not written by warehouse-marl-tune"):
        export_experiment(search, best, groups, TuneSettings(export_dir=str(tmp_path / "experiment")))
    assert path.read_text() == "# my own experiment\n"


def assert_pruned_trials_kept(study, pruner: str) -> list:
    """At least one trial of ``study`` was pruned, and each pruned trial's run directory is kept and marked
    pruned in its trial.json at the frame count it stopped at, its metrics.csv kept and nothing saved as
    final (it stopped at once, before a final evaluation). Returns the pruned trials."""
    pruned = [t for t in study.trials if t.state == optuna.trial.TrialState.PRUNED]
    assert pruned, f"{pruner} stopped no trial"
    for trial in pruned:
        run_dir = Path(trial.user_attrs["run_dir"])
        record = json.loads((run_dir / "trial.json").read_text())
        assert record["state"] == "pruned" and record["frames"] == trial.last_step
        assert (run_dir / "metrics.csv").is_file()
        assert not (run_dir / "checkpoints" / "last.pt").exists()
    return pruned


def test_hyperband_prunes_a_trial_below_the_first_at_the_first_rung_and_keeps_its_directory(tmp_path):
    """A real two-trial search with the Hyperband pruner (one worker, in this process): trials of 1280
    frames, evaluated at 640, so Hyperband (reduction factor 3) has one bracket whose rung is at 640
    frames. The first trial learns (lr 3e-3) and completes; the second (lr 0.1, which wrecks IPPO on
    simple_spread) is below it at 640 frames and is pruned there. The first trial's rung value is
    recorded only because the pruner knows the trials' budget from the start: with Optuna's "auto" budget
    Hyperband records nothing until a trial completes, and the second trial would have been compared with
    itself alone."""
    from warehouse_marl.tune import Worker

    node = quick_search()
    node.trials = 2
    node.overrides.append("train.total_frames=1280")
    node.pruner = {"name": "hyperband", "min_frames": None, "reduction_factor": 3}  # min_frames: the eval interval
    search = parse_search(node)
    worker = Worker(search, TuneSettings(dir=str(tmp_path / "quick")), check_search(search))
    for lr in (3e-3, 0.1):
        worker.study.enqueue_trial({"algo.lr": lr, "algo.epochs": 2})
    worker.run_search()
    learned, wrecked = worker.study.trials
    assert learned.state == optuna.trial.TrialState.COMPLETE
    assert [t.number for t in assert_pruned_trials_kept(worker.study, "Hyperband")] == [wrecked.number]
    assert wrecked.last_step == 640 and wrecked.intermediate_values[640] < learned.intermediate_values[640]


def test_a_hyperband_rung_at_or_beyond_the_trials_budget_is_refused():
    node = quick_search()
    node.pruner = {"name": "hyperband", "min_frames": 3200, "reduction_factor": 3}
    with pytest.raises(TuneError, match=r"min_frames=3200 .* must be below the trials' train.total_frames=3200"):
        check_search(parse_search(node))
    node.pruner = {"name": "hyperband", "min_frames": 640, "reduction_factor": 1}
    with pytest.raises(TuneError, match="reduction_factor >= 2"):
        parse_search(node)


# ------------------------------------------------------------------------------------------ learning tier
def _tune_command(tmp_path: Path) -> list[str]:
    return [sys.executable, "-m", "warehouse_marl.tune", "search=quick", "search.trials=6", "search.rerun.top_k=1",
            "tune.workers=2", "hydra/launcher=joblib_pool", "hydra.launcher.n_jobs=2", "tune.poll_interval=1",
            f"tune.export_dir={tmp_path / 'experiment'}"]


@pytest.mark.learning
def test_two_workers_search_prune_survive_a_kill_and_the_rerun_finishes(tmp_path):
    """The issue's test: two joblib workers on one SQLite storage; one worker is killed with SIGKILL in
    the middle of a trial; the same command run again finishes the study (6 trials, none RUNNING),
    prunes at least one, re-runs the best and the defaults, exports a winner that trains; the report
    has its tuning section and the marl-eval export round-trips the re-runs."""
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore", "OMP_NUM_THREADS": "1"}
    database = tmp_path / "studies" / "quick" / "tuning" / "quick.db"
    first = subprocess.Popen(_tune_command(tmp_path), cwd=tmp_path, env=environment, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    killed = None
    deadline = time.monotonic() + 900
    while killed is None and time.monotonic() < deadline and first.poll() is None:
        time.sleep(1)
        if not database.exists():
            continue
        try:
            study = optuna.load_study(study_name="quick", storage=f"sqlite:///{database}")
        except KeyError:  # the database is there, the study not yet
            continue
        trials = study.get_trials(deepcopy=False)
        finished = [t for t in trials if t.state.is_finished()]
        running = [t for t in trials if t.state == optuna.trial.TrialState.RUNNING and "worker_pid" in t.user_attrs
                   and t.intermediate_values]  # mid-trial: it has reported an evaluation
        if finished and running:
            killed = running[0]
            os.kill(int(killed.user_attrs["worker_pid"]), signal.SIGKILL)
    try:
        assert killed is not None, f"no trial to kill:\n{first.communicate(timeout=60)[0][-3000:]}"
        first.communicate(timeout=900)  # joblib stops the pool when one of its workers is killed
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate()
    rerun = subprocess.run(_tune_command(tmp_path), cwd=tmp_path, env=environment, capture_output=True, text=True,
                           timeout=1800)
    assert rerun.returncode == 0, rerun.stdout[-2000:] + rerun.stderr[-3000:]
    study = optuna.load_study(study_name="quick", storage=f"sqlite:///{database}")
    states = [t.state for t in study.get_trials()]
    assert optuna.trial.TrialState.RUNNING not in states and optuna.trial.TrialState.WAITING not in states
    assert sum(s in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED) for s in states) >= 6
    assert study.trials[killed.number].state == optuna.trial.TrialState.FAIL
    assert_pruned_trials_kept(study, "the median pruner")

    summary = json.loads((tmp_path / "studies" / "quick" / "tuning" / "summary.json").read_text())
    assert {c["number"] for c in summary["candidates"]} == {-1, summary["winner"]}
    assert all(len(c["returns"]) == 2 for c in summary["candidates"])  # seeds 100 and 101
    run = run_in_process("experiment=tuned_quick", f"hydra.searchpath=[file://{tmp_path}]", run_dir=tmp_path / "winner")
    winner = study.trials[summary["winner"]]
    assert run.settings.algo.lr == pytest.approx(winner.params["algo.lr"])

    from warehouse_marl.reporting.cli import export_marl_eval, make_report
    from warehouse_marl.reporting.runs import load_runs

    report = make_report([tmp_path / "studies"], tmp_path / "report", reps=100)
    text = report.read_text()
    assert "## Tuning" in text and "(winner)" in text and "tuning_quick_history.png" in text
    runs, skipped = load_runs([tmp_path / "studies"])
    assert len(runs) == 4 and all("search trial" in s.reason for s in skipped)  # 2 candidates x 2 seeds
    data = json.loads(export_marl_eval([tmp_path / "studies"], tmp_path / "marl").read_text())
    exported = data["mpe"]["simple_spread"]
    for run in runs:
        record = exported[run.variant.lower()][f"seed_{run.seed}"]
        counts = [record[f"step_{i}"]["step_count"] for i in range(len(record) - 1)]
        assert counts == sorted(set(counts)) and counts[-1] == run.final_frames
        assert record["absolute_metrics"]["return"] == [run.final_return]


def test_the_tuning_section_draws_optunas_plots_and_the_rerun_table(tmp_path):
    from optuna.distributions import FloatDistribution, IntDistribution

    from warehouse_marl.reporting.tuning import render_tuning, tuning_sections

    url = f"sqlite:///{tmp_path / 'tuning' / 'demo.db'}"
    (tmp_path / "tuning").mkdir()
    search = optuna.create_study(study_name="demo", storage=url, direction="maximize")
    space = {"algo.lr": FloatDistribution(1e-4, 1e-2, log=True), "algo.epochs": IntDistribution(1, 4)}
    for lr, epochs, value in [(1e-3, 2, 5.0), (5e-3, 4, 9.0), (2e-4, 1, 1.0), (1e-2, 3, 7.0)]:
        search.add_trial(optuna.trial.create_trial(params={"algo.lr": lr, "algo.epochs": epochs},
                                                   distributions=space, value=value))
    rerun = optuna.create_study(study_name="demo:rerun", storage=url, direction="maximize")
    seeds = {"candidate": IntDistribution(-1, 10**9), "seed": IntDistribution(0, 2**31 - 1)}
    for candidate, returns in ((1, [8.0, 9.0, 10.0]), (-1, [4.0, 5.0, 6.0])):
        for seed, value in zip((100, 101, 102), returns):
            rerun.add_trial(optuna.trial.create_trial(params={"candidate": candidate, "seed": seed},
                                                      distributions=seeds, value=value))
    sections = tuning_sections([url], tmp_path / "report")
    assert [s.name for s in sections] == ["demo"] and sections[0].best_number == 1
    assert (tmp_path / "report" / "tuning_demo_history.png").stat().st_size > 1000
    assert (tmp_path / "report" / "tuning_demo_importance.png").stat().st_size > 1000
    text = "\n".join(render_tuning(sections))
    # mean 9 and 5, sd 1: half width t(0.975, 2) / sqrt(3) = 2.48
    assert "| **demo trial 1** (winner) | 9.00 | 100: 8.00, 101: 9.00, 102: 10.00 | 9.00 [6.52, 11.48] |" in text
    assert "| demo defaults | — | 100: 4.00, 101: 5.00, 102: 6.00 | 5.00 [2.52, 7.48] |" in text
    assert "Winner against the defaults: +80% in mean; their 95 % intervals overlap." in text


def test_the_trainers_evaluation_callback_sees_every_intermediate_evaluation_and_can_stop_the_run(tmp_path):
    """What pruning rests on: the callback gets (frames, the greedy evaluation) after each intermediate
    evaluation, and what it raises ends the run there, metrics.csv kept, nothing saved as final."""
    from training_app import compose_settings

    from warehouse_marl.training import Trainer

    class Stop(Exception):
        pass

    seen = []

    def on_evaluation(frames, evaluation):
        seen.append((frames, evaluation["eval/team_return"]))
        if len(seen) == 2:
            raise Stop

    settings = compose_settings("env=mpe_simple_spread", "experiment=quick", "train.eval_interval=640",
                                "train.eval_sampled=false", "train.gif=false", "train.progress_bar=false",
                                "threads=1", run_dir=tmp_path / "run")
    with pytest.raises(Stop):
        Trainer(settings, on_evaluation=on_evaluation).run()
    assert [frames for frames, _ in seen] == [640, 1280]
    from warehouse_marl.training.metrics import read_metrics

    table = read_metrics(tmp_path / "run" / "metrics.csv")
    evaluated = table.dropna(subset=["eval/team_return"])
    assert list(evaluated["frames"]) == [640, 1280] and table["frames"].max() == 1280
    assert list(evaluated["eval/team_return"]) == pytest.approx([value for _, value in seen])
    assert not (tmp_path / "run" / "checkpoints" / "last.pt").exists()


def test_a_journal_storage_trial_without_heartbeat_for_the_grace_period_is_failed_and_queued_again(tmp_path):
    """Optuna's heartbeats need an SQL storage; on the journal file (clusters without a database server)
    our own heartbeat attribute decides: a trial of another machine silent for the grace period is dead."""
    url = f"journal:{tmp_path / 'quick.journal'}"
    settings = TuneSettings(storage=url, heartbeat_interval=1, grace_period=5)
    study = open_study(parse_search(quick_search()), open_storage(url, settings), eval_interval=640, worker=0)
    silent, beating = study.ask(), study.ask()
    for trial, beat in ((silent, time.time() - 60), (beating, time.time())):
        trial.suggest_int("algo.epochs", 1, 4)
        trial.set_user_attr("worker_host", "another-machine")
        trial.set_user_attr("worker_pid", 1)
        trial.set_user_attr("worker_trial", trial.number)
        trial.set_user_attr("heartbeat", beat)
    assert recover_dead_trials(study, settings) == [silent.number]
    assert study.trials[beating.number].state == optuna.trial.TrialState.RUNNING
    waiting = study.get_trials(states=(optuna.trial.TrialState.WAITING,))
    assert [t.params for t in waiting] == [study.trials[silent.number].params]
    # its retry inherits the old heartbeat; taken just now, it counts from its own start
    retry = study.ask()
    assert retry.number == waiting[0].number and retry.user_attrs["heartbeat"] < time.time() - 50
    assert recover_dead_trials(study, settings) == []


def test_a_trial_failed_by_another_worker_while_it_trains_stops_and_the_worker_goes_on(tmp_path, monkeypatch):
    """Another worker that takes a live trial for a dead one (a heartbeat stale under load) fails it and
    queues it again: the worker training it stops at its next evaluation, marks its directory, and goes on
    with the study (the retry included) instead of crashing on Optuna's refusal to tell a finished trial."""
    from optuna.storages import RetryHeartbeatStaleTrialCallback

    import warehouse_marl.tune as tune_module

    cfg = _tune_config(tmp_path, ["search.trials=2", "search.rerun.seeds=[100]", "search.rerun.baseline=false",
                                  "tune.poll_interval=0.1", f"tune.export_dir={tmp_path / 'experiment'}"], {})
    real_train_run, failed_once = tune_module.train_run, []

    def train_run_failed_from_outside(overrides, run_dir, on_evaluation=None, resume=False):
        def on_evaluation_after_another_worker(frames, evaluation):
            if not failed_once and on_evaluation is not None:  # the other worker's recovery, through its own handle
                url = storage_url(parse_tune(cfg.tune), parse_search(cfg.search))
                other = optuna.load_study(study_name="quick", storage=url)
                running = other.get_trials(states=(optuna.trial.TrialState.RUNNING,))
                other.tell(running[0].number, state=optuna.trial.TrialState.FAIL)
                RetryHeartbeatStaleTrialCallback(max_retry=2)(other, other.trials[running[0].number])
                failed_once.append(running[0].number)
            if on_evaluation is not None:
                on_evaluation(frames, evaluation)
        return real_train_run(overrides, run_dir, on_evaluation_after_another_worker, resume)

    monkeypatch.setattr(tune_module, "train_run", train_run_failed_from_outside)
    summary = tune_module.tune_worker(cfg)
    study = optuna.load_study(study_name="quick", storage=summary["storage"])
    states = [t.state for t in study.trials]
    assert states[failed_once[0]] == optuna.trial.TrialState.FAIL
    assert states.count(optuna.trial.TrialState.COMPLETE) + states.count(optuna.trial.TrialState.PRUNED) == 2
    assert optuna.trial.TrialState.RUNNING not in states
    record = json.loads((tmp_path / "quick" / "tuning" / "trials" / f"{failed_once[0]:04d}" / "trial.json").read_text())
    assert record["state"] == "failed" and "another worker" in record["reason"]
    assert summary["winner"] is not None
