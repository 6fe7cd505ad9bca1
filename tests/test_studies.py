"""Studies, launchers and the random policy: configs that compose, sweeps that really run, reruns
that skip finished runs and resume interrupted ones, and results/ without machine paths."""

from __future__ import annotations

import csv
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.types import RunMode
from machine_paths import MACHINE_PATH
from omegaconf import OmegaConf

import warehouse_marl.train  # noqa: F401  (registers the resolvers and schemas)
from warehouse_marl.algorithms.random import UniformActions
from warehouse_marl.studies import (
    ABSOLUTE_PATH,
    available_cpus,
    export_study,
    fraction,
    prepare_run_dir,
    study_names,
    threads_per_job,
)
from warehouse_marl.training import Trainer, to_settings
from warehouse_marl.training.checkpoint import load_checkpoint
from warehouse_marl.training.config import protocol_episode_steps

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"
# A tiny study: two experiments on tiny-2ag, one seed, 640 frames.
TINY_STUDY = ["study.frames=640", "study.seeds=1", "hydra.sweeper.params.experiment='random,iql'",
              "hydra.sweeper.params.env=tiny_2ag", "algo.num_envs=8", "algo.frames_per_batch=160",
              "train.eval_episodes=2"]


def compose_config(*overrides: str, hydra_config: bool = False):
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides), return_hydra_config=hydra_config)


def settings(*overrides: str):
    return to_settings(compose_config("run_dir=unused", *overrides))


def run_cli(module: str, *arguments: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "OMP_NUM_THREADS": "1"}
    result = subprocess.run([sys.executable, "-m", module, *arguments], cwd=cwd, capture_output=True, text=True,
                            timeout=600, env=env)
    if result.returncode != 0:
        raise AssertionError(f"{module} failed ({result.returncode}):\n{result.stdout[-2000:]}\n{result.stderr[-3000:]}")
    return result


def frames_column(run_dir: Path) -> list[int]:
    with open(run_dir / "metrics.csv", newline="") as handle:
        return [int(float(row["frames"])) for row in csv.DictReader(handle)]


# ---------------------------------------------------------------------------------------------- random policy
def test_uniform_actions_respect_the_mask_and_are_uniform_among_allowed_ones():
    torch.manual_seed(0)
    n_actions = 5
    mask = torch.zeros(4000, 3, n_actions, dtype=torch.bool)
    mask[:, 0, [1, 3]] = True  # agent 0: two allowed actions
    mask[:, 1, 4] = True  # agent 1: one
    mask[:, 2] = True  # agent 2: all five
    actions = UniformActions(n_actions, obs_dims=1)(torch.zeros(4000, 3, 7), mask)
    assert actions.shape == (4000, 3) and actions.dtype == torch.int64
    assert bool(mask.gather(-1, actions.unsqueeze(-1)).all()), "an action outside its mask was chosen"
    assert set(actions[:, 0].tolist()) == {1, 3} and set(actions[:, 1].tolist()) == {4}
    # 4000 draws over 5 actions: each count within 4 standard deviations of 800 (sd = sqrt(4000 * .2 * .8) = 25.3).
    counts = torch.bincount(actions[:, 2], minlength=n_actions)
    assert bool(((counts - 800).abs() < 4 * 25.3).all()), counts
    share = (actions[:, 0] == 1).float().mean()
    assert abs(float(share) - 0.5) < 4 * (0.25 / 4000) ** 0.5


def test_uniform_actions_without_a_mask_and_a_mask_that_allows_nothing():
    actions = UniformActions(3, obs_dims=2)(torch.zeros(6, 2, 4, 4))
    assert actions.shape == (6, 2) and int(actions.min()) >= 0 and int(actions.max()) < 3
    with pytest.raises(ValueError, match="allows no action"):
        UniformActions(3, obs_dims=1)(torch.zeros(1, 2, 4), torch.zeros(1, 2, 3, dtype=torch.bool))


def test_random_algorithm_runs_through_the_trainer_and_learns_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = to_settings(compose_config("algo=random", "env=easy_corridor", "env.action_mask=true",
                                        "experiment=quick", "train.gif=false", "train.progress_bar=false",
                                        f"run_dir={tmp_path / 'run'}"))
    trainer = Trainer(config)
    final = trainer.run()
    assert trainer.frames >= 3200 and trainer.learner.updates == 0
    assert "eval/team_return" in final and final["eval/team_return"] >= 0
    saved = OmegaConf.load(tmp_path / "run" / "config.yaml")
    assert saved.algo.name == "random" and saved.run_dir == "run", "run_dir must be recorded relative"
    assert (tmp_path / "run" / "checkpoints" / "last.pt").is_file()


# ---------------------------------------------------------------------------------------------- configs
def test_threads_per_job_shares_the_cores_among_concurrent_jobs():
    joblib = "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"
    assert threads_per_job({"_target_": joblib, "n_jobs": -1}, cpus=2) == 1  # one job per core
    assert threads_per_job({"_target_": joblib, "n_jobs": 2}, cpus=8) == 4
    assert threads_per_job({"_target_": joblib, "n_jobs": -2}, cpus=8) == 1  # 7 jobs on 8 cores
    assert threads_per_job({"_target_": joblib, "n_jobs": 16}, cpus=4) == 1
    assert threads_per_job({"_target_": joblib, "n_jobs": 1}, cpus=6) == 6
    slurm = "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert threads_per_job({"_target_": slurm, "cpus_per_task": 4}, cpus=64) == 4
    ray = "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher"
    assert threads_per_job({"_target_": ray, "ray": {"remote": {"num_cpus": 2}}}, cpus=64) == 2
    basic = "hydra._internal.core_plugins.basic_launcher.BasicLauncher"
    assert threads_per_job({"_target_": basic}, cpus=8) is None
    assert fraction(200_000, 10) == 20_000 and fraction(5, 10) == 1


@pytest.mark.parametrize("launcher, target, cpus", [
    ("joblib_pool", "JoblibLauncher", None),
    ("slurm", "SlurmLauncher", 4),
    ("slurm_gpu", "SlurmLauncher", 8),
    ("local_processes", "LocalLauncher", 1),
])
def test_shipped_launcher_configs_compose(launcher, target, cpus):
    config = compose_config("study=paper", f"hydra/launcher={launcher}", "run_dir=unused", hydra_config=True)
    chosen = config.hydra.launcher
    assert chosen._target_.endswith(target)
    if cpus is not None:
        assert chosen.cpus_per_task == cpus
        assert threads_per_job(OmegaConf.to_container(chosen), cpus=64) == cpus
    if launcher.startswith("slurm"):
        assert chosen.timeout_min > 0 and chosen.max_num_timeout > 0 and chosen.array_parallelism > 0
    if launcher == "slurm_gpu":
        assert chosen.gpus_per_node == 1


@pytest.mark.parametrize("launcher, address, task_cpus", [("ray_local", None, 1), ("ray_cluster", "auto", 4)])
def test_ray_launcher_configs_compose(launcher, address, task_cpus):
    pytest.importorskip("hydra_plugins.hydra_ray_launcher", reason="the ray extra is not installed")
    config = compose_config("study=paper", f"hydra/launcher={launcher}", "run_dir=unused", hydra_config=True)
    chosen = config.hydra.launcher
    assert chosen._target_.endswith("RayLauncher")
    assert chosen.ray.init.address == address and chosen.ray.remote.num_cpus == task_cpus
    assert threads_per_job(OmegaConf.to_container(chosen, resolve=True), cpus=64) == task_cpus


def test_study_protocols_set_the_episode_length_and_the_budget():
    assert study_names() == ["continuous", "mpe", "paper", "scale"]
    assert (protocol_episode_steps("paper"), protocol_episode_steps("standard")) == (100, 500)
    paper = settings("study=paper", "experiment=qmix_gru_paper_default", "study.frames=200000")
    assert paper.env.overrides.max_steps == 100 and paper.train.total_frames == 200_000
    assert (paper.algo.name, paper.model.name, paper.algo.eps_anneal_frames) == ("qmix", "gru", 50_000)
    assert paper.train.eval_interval == 20_000 and paper.resume == "auto" and paper.study.protocol == "paper"
    standard = settings("study=paper", "study.protocol=standard", "experiment=ippo")
    assert standard.env.overrides.max_steps == 500 and standard.algo.name == "ippo"
    assert standard.train.total_frames == 2_000_000
    # the MPE study keeps each algorithm's tuned budget; one budget for every run is set on both keys
    assert settings("study=mpe", "experiment=masac", "env=mpe_simple_spread").train.total_frames == 30_000
    assert settings("study=mpe", "experiment=masac", "env=mpe_simple_spread", "study.frames=1000",
                    "train.total_frames=1000").train.total_frames == 1000
    with pytest.raises(Exception, match="study.frames=1000 but train.total_frames=30000"):
        settings("study=mpe", "experiment=masac", "env=mpe_simple_spread", "study.frames=1000")
    # the continuous study too: the tuned 998,400 frames (the paper's 1M) for QMIX+GRU and IPPO
    qmix = settings("study=continuous", "experiment=qmix_gru", "env=continuous_warehouse")
    assert (qmix.algo.name, qmix.model.name, qmix.train.total_frames) == ("qmix", "gru", 998_400)
    assert qmix.env.family == "continuous" and qmix.resume == "auto"
    with pytest.raises(Exception, match="study.seeds must be > 0"):
        settings("study=paper", "study.seeds=0")


@pytest.mark.parametrize("study", ["continuous", "mpe", "paper"])  # scale's sections: tests/test_scale_study.py
def test_every_grid_entry_of_a_study_composes_and_the_study_is_a_multirun(study):
    config = compose_config(f"study={study}", "run_dir=unused", hydra_config=True)
    assert config.hydra.mode == RunMode.MULTIRUN
    sweep = OmegaConf.to_container(config.hydra.sweep)  # unresolved: the job's choices exist only in the app
    assert sweep["subdir"] == "${hydra:runtime.choices.experiment}/${env.name}/seed_${seed}"
    for experiment in str(config.hydra.sweeper.params.experiment).split(","):
        for env in str(config.hydra.sweeper.params.env).split(","):
            assert settings(f"study={study}", f"experiment={experiment}", f"env={env}").algo.name == experiment.split("_")[0]


def test_the_4x32_experiment_splits_the_replay_of_qmix_gru_fast_into_four_updates():
    fast = settings("study=paper", "experiment=qmix_gru_fast")
    split = settings("study=paper", "experiment=qmix_gru_fast_4x32")
    assert (split.algo.name, split.model.name) == ("qmix", "gru")
    assert (split.algo.updates_per_batch, split.algo.sequences_per_update) == (4, 32)
    # the same replayed steps per collected frame; the target refreshed every 50 batches (32k frames), not 200
    assert (split.algo.updates_per_batch * split.algo.sequences_per_update
            == fast.algo.updates_per_batch * fast.algo.sequences_per_update)
    assert split.algo.target_update_interval // split.algo.updates_per_batch * split.algo.frames_per_batch == 32_000
    assert fast.algo.target_update_interval // fast.algo.updates_per_batch * fast.algo.frames_per_batch == 128_000
    assert split.env.action_mask and split.env.state == "concat" and split.algo.window_starts == "episode"


def test_the_eps50k_ablation_is_the_4x32_experiment_with_the_paper_default_schedule():
    split = settings("study=paper", "experiment=qmix_gru_fast_4x32")
    short = settings("study=paper", "experiment=qmix_gru_fast_4x32_eps50k")
    default = settings("study=paper", "experiment=qmix_gru_paper_default")
    assert short.algo.eps_anneal_frames == default.algo.eps_anneal_frames == 50_000
    assert split.algo.eps_anneal_frames == 2_000_000
    split_algo, short_algo = dataclasses.asdict(split.algo), dataclasses.asdict(short.algo)
    differing = {key for key in split_algo if split_algo[key] != short_algo[key]}
    assert differing == {"eps_anneal_frames"} and short.env == split.env and short.model == split.model


def test_study_cli_rejects_an_unknown_study_and_names_the_valid_ones():
    from warehouse_marl.studies import main

    with pytest.raises(SystemExit, match=r"unknown study 'papr'; valid choices: \['continuous', 'mpe', 'paper', 'scale'\]"):
        main(["papr"])
    for own in ("study=mpe", "-m"):
        with pytest.raises(SystemExit, match="is set by the study itself"):
            main(["paper", own])


def test_study_cli_runs_the_training_app_with_the_study_as_its_config(capsys):
    from warehouse_marl.studies import main, study_command

    command = study_command("paper", ["study.frames=640", "hydra/launcher=joblib"])
    assert command[1:] == ["-m", "warehouse_marl.train", "study=paper", "study.frames=640", "hydra/launcher=joblib"]
    main(["list"])
    assert capsys.readouterr().out.split() == study_names()


# ---------------------------------------------------------------------------------------------- real sweeps
@pytest.mark.learning
def test_study_through_joblib_runs_in_parallel_and_a_rerun_skips_finished_runs(tmp_path):
    first = run_cli("warehouse_marl.studies", "paper", *TINY_STUDY, "hydra/launcher=joblib_pool", cwd=tmp_path)
    sweep = tmp_path / "studies" / "paper" / "paper_protocol_640_frames"
    assert "is launching 2 jobs" in first.stdout + first.stderr
    runs = {name: sweep / name / "tiny_2ag" / "seed_0" for name in ("random", "iql")}
    for name, run_dir in runs.items():
        config = OmegaConf.load(run_dir / "config.yaml")
        assert config.algo.name == name and config.experiment == name and config.study.protocol == "paper"
        assert config.env.overrides.max_steps == 100 and config.train.total_frames == 640
        threads = load_checkpoint(run_dir / "checkpoints" / "last.pt")["threads"]
        assert config.threads == "auto" and max(threads) <= max(available_cpus() // 2, 1), "two joblib jobs share the cores"
        assert config.run_dir == f"studies/paper/paper_protocol_640_frames/{name}/tiny_2ag/seed_0"
        assert frames_column(run_dir)[-1] == 640
    before = {name: (run_dir / "metrics.csv").read_bytes() for name, run_dir in runs.items()}
    again = run_cli("warehouse_marl.studies", "paper", *TINY_STUDY, "hydra/launcher=joblib_pool", cwd=tmp_path)
    assert again.stdout.count("finished earlier") == 2
    assert {name: (run_dir / "metrics.csv").read_bytes() for name, run_dir in runs.items()} == before
    exported = export_study(sweep, tmp_path / "results")
    assert sorted(str(p.relative_to(tmp_path / "results")) for p in exported if p.name == "metrics.csv") == [
        "iql/tiny_2ag/seed_0/metrics.csv", "random/tiny_2ag/seed_0/metrics.csv"]
    assert not list((tmp_path / "results").rglob("*.pt")) and not list((tmp_path / "results").rglob("hydra.yaml"))


@pytest.mark.slow
@pytest.mark.learning
def test_study_rerun_with_a_larger_budget_resumes_from_the_checkpoint(tmp_path):
    sweep = tmp_path / "sweep"
    run_cli("warehouse_marl.studies", "paper", *TINY_STUDY, f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    run_dir = sweep / "iql" / "tiny_2ag" / "seed_0"
    first_rows = (run_dir / "metrics.csv").read_text().splitlines()
    more = [o if not o.startswith("study.frames") else "study.frames=960" for o in TINY_STUDY]
    run_cli("warehouse_marl.studies", "paper", *more, f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    rows = (run_dir / "metrics.csv").read_text().splitlines()
    frames = frames_column(run_dir)
    assert frames[-1] == 960 and 800 in frames
    # the rows up to the checkpoint's 640 frames are kept as they were: resumed, not restarted
    kept = [row for row in first_rows[1:] if int(float(row.split(",")[0])) < 640]
    assert rows[1:1 + len(kept)] == kept


@pytest.mark.learning
def test_submitit_local_sweep_runs_each_job_in_its_own_process(tmp_path):
    sweep = tmp_path / "sweep"
    run_cli("warehouse_marl.train", "-m", "algo=random", "env=easy_corridor", "experiment=quick", "seed=0,1",
            "train.gif=false", "train.progress_bar=false", "hydra/launcher=local_processes",
            f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    run_dirs = sorted(path.parent for path in sweep.glob("*/config.yaml"))
    # <job number>_<its overrides> (conf/config.yaml's hydra.sweep.subdir): unique and readable
    assert [path.name.split("_", 1)[0] for path in run_dirs] == ["0", "1"]
    assert [f"seed={seed}" in path.name for seed, path in enumerate(run_dirs)] == [True, True]
    for seed, run_dir in enumerate(run_dirs):
        config = OmegaConf.load(run_dir / "config.yaml")
        assert config.seed == seed and frames_column(run_dir)[-1] == 3200
        assert set(load_checkpoint(run_dir / "checkpoints" / "last.pt")["threads"]) == {1}, "cpus_per_task=1"
    assert list((sweep / ".submitit").glob("*/*_result.pkl")), "submitit wrote no job results"


@pytest.mark.slow
@pytest.mark.learning
def test_ray_sweep_on_a_local_ray_instance(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_ray_launcher", reason="the ray extra is not installed")
    sweep = tmp_path / "sweep"
    run_cli("warehouse_marl.train", "-m", "algo=random", "env=easy_corridor", "experiment=quick", "seed=0,1",
            "train.gif=false", "train.progress_bar=false", "hydra/launcher=ray_local", "hydra.launcher.ray.init.num_cpus=2",
            f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    run_dirs = sorted(path.parent for path in sweep.glob("*/config.yaml"))
    assert [path.name for path in run_dirs] == ["0_seed=0", "1_seed=1"]
    assert all(frames_column(run_dir)[-1] == 3200 for run_dir in run_dirs)


# ---------------------------------------------------------------------------------------------- run dirs
def test_prepare_run_dir_moves_a_run_without_checkpoint_aside_and_never_deletes_it(tmp_path):
    run_dir = tmp_path / "sweep" / "ippo" / "tiny_2ag" / "seed_0"
    run_dir.mkdir(parents=True)
    (run_dir / "config.yaml").write_text("seed: 0\n")
    (run_dir / "metrics.csv").write_text("frames,eval/team_return\n160,0.5\n")
    assert prepare_run_dir(run_dir, total_frames=640) == ("start", None)
    assert not run_dir.exists()
    (aside,) = (run_dir.parent / ".incomplete").iterdir()
    assert (aside / "metrics.csv").read_text() == "frames,eval/team_return\n160,0.5\n"
    assert prepare_run_dir(tmp_path / "never_used", total_frames=640) == ("start", None)


@pytest.mark.parametrize("evaluated, saved, by_files, by_checkpoint", [
    ([320, 640], 640, 1.0, 1.0),  # finished: evaluated at its budget, then saved
    ([320], 320, None, None),  # interrupted before its budget
    ([320, 640], 320, 1.0, None),  # killed between the final evaluation row and the last save
    ([], None, None, None),  # killed before any evaluation: no checkpoint either
])
def test_one_finished_rule_for_resume_and_export(evaluated, saved, by_files, by_checkpoint, tmp_path):
    """run_files.finished_return decides for export (by the files) and for resume=auto (with the frames the
    checkpoint holds: a run whose last save is older than its final evaluation resumes)."""
    from warehouse_marl.reporting.export import is_finished
    from warehouse_marl.run_files import finished_return
    from warehouse_marl.training.checkpoint import save_checkpoint

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text("env: {name: tiny_2ag, family: rware, task: tiny-2ag}\nalgo: {name: random}\n"
                                         "seed: 0\ntrain: {total_frames: 640}\nrun_dir: .\n")
    rows = "".join(f"{frames - 160},,1.0\n{frames},{0.5 + frames / 1280},\n" for frames in evaluated)
    (run_dir / "metrics.csv").write_text(f"frames,eval/team_return,train/loss\n{rows}")
    if saved is not None:
        save_checkpoint(run_dir / "checkpoints" / "last.pt", {"frames": saved})
    assert finished_return(run_dir, 640) == by_files and is_finished(run_dir) == (by_files is not None)
    assert finished_return(run_dir, 640, saved_frames=saved) == by_checkpoint
    state = "finished" if by_checkpoint is not None else "resume" if saved is not None else "start"
    assert prepare_run_dir(run_dir, total_frames=640) == (state, by_checkpoint)


def test_export_copies_only_small_machine_independent_files(tmp_path):
    run_dir = tmp_path / "sweep" / "random" / "tiny_2ag" / "seed_0"
    (run_dir / "checkpoints").mkdir(parents=True)
    (run_dir / ".hydra").mkdir()
    (run_dir / "config.yaml").write_text("seed: 0\nrun_dir: sweep/random/tiny_2ag/seed_0\n")
    (run_dir / "metrics.csv").write_text("frames,eval/team_return\n640,0.5\n")
    (run_dir / "checkpoints" / "last.pt").write_bytes(b"weights")
    (run_dir / ".hydra" / "hydra.yaml").write_text(f"cwd: {tmp_path}\n")
    (run_dir / ".hydra" / "overrides.yaml").write_text("- experiment=random\n")
    (run_dir / "eval_episode.gif").write_bytes(b"G" * 400_000)
    assert export_study(tmp_path / "sweep", tmp_path / "unfinished") == [], "a run without checkpoint is not finished"
    copied = export_study(tmp_path / "sweep", tmp_path / "out", finished_only=False)
    names = sorted(str(path.relative_to(tmp_path / "out")) for path in copied)
    assert names == ["random/tiny_2ag/seed_0/.hydra/overrides.yaml", "random/tiny_2ag/seed_0/config.yaml",
                     "random/tiny_2ag/seed_0/metrics.csv"]
    (run_dir / "config.yaml").write_text(f"seed: 0\nrun_dir: {run_dir}\n")
    with pytest.raises(ValueError, match="names an absolute path"):
        export_study(tmp_path / "sweep", tmp_path / "other", finished_only=False)


def test_export_takes_finished_runs_only_and_never_replaces_a_file(tmp_path, monkeypatch, capsys):
    from warehouse_marl.studies import main

    config = ("env: {name: tiny_2ag, family: rware, task: tiny-2ag}\nalgo: {name: random}\nseed: 0\n"
              "train: {total_frames: 640}\nrun_dir: .\n")
    for name, last_frames in (("finished", 640), ("interrupted", 320)):
        run_dir = tmp_path / "sweep" / name / "tiny_2ag" / "seed_0"
        (run_dir / "checkpoints").mkdir(parents=True)
        (run_dir / "config.yaml").write_text(config)
        (run_dir / "metrics.csv").write_text(f"frames,eval/team_return\n160,0.25\n{last_frames},0.5\n")
        (run_dir / "checkpoints" / "last.pt").write_bytes(b"weights")
    monkeypatch.chdir(tmp_path)
    main(["export", "sweep", "results"])
    assert "copied 2 files into results" in capsys.readouterr().out
    assert sorted(str(p.relative_to(tmp_path / "results")) for p in (tmp_path / "results").rglob("*.*")) == [
        "finished/tiny_2ag/seed_0/config.yaml", "finished/tiny_2ag/seed_0/metrics.csv"]
    main(["export", "sweep", "results", "--all"])  # the same files again: nothing to refuse
    assert (tmp_path / "results" / "interrupted" / "tiny_2ag" / "seed_0" / "metrics.csv").is_file()
    (tmp_path / "sweep" / "finished" / "tiny_2ag" / "seed_0" / "metrics.csv").write_text("frames,eval/team_return\n640,0.75\n")
    with pytest.raises(SystemExit, match="exists with other content; it is left untouched"):
        main(["export", "sweep", "results"])
    with pytest.raises(SystemExit, match="no such directory"):
        main(["export", "nowhere", "results"])


def test_committed_results_name_no_path_of_the_machine_that_made_them():
    offending = []
    for path in RESULTS.rglob("*"):
        if path.is_file() and path.suffix in (".yaml", ".csv", ".json", ".md", ".txt"):
            for number, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
                if MACHINE_PATH.search(line) or ABSOLUTE_PATH.search(line):
                    offending.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:80]}")
    assert not offending, "absolute paths in results/:\n" + "\n".join(offending[:20])
    assert not list(RESULTS.rglob("*.pt")), "checkpoints in results/"
    assert not [p for p in RESULTS.rglob("*.gif") if p.stat().st_size > 300_000], "GIFs over 300 kB in results/"


def test_a_random_run_evaluates_from_its_checkpoint(tmp_path, monkeypatch):
    from warehouse_marl.evaluate import evaluate_checkpoint

    monkeypatch.chdir(tmp_path)
    Trainer(to_settings(compose_config("algo=random", "env=easy_corridor", "experiment=quick", "train.gif=false",
                                       "train.progress_bar=false", "train.total_frames=640",
                                       f"run_dir={tmp_path / 'run'}"))).run()
    results = evaluate_checkpoint(tmp_path / "run", episodes=4, gif="none")
    assert results["eval/team_return"] >= 0 and "eval/agent_return" in results
