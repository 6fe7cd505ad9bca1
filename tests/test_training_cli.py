"""The training and evaluation apps end to end, as a user runs them (subprocesses)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from training_app import train

from warehouse_marl.training.checkpoint import load_checkpoint

QUICK = ["env=easy_corridor", "train.total_frames=1280", "train.log_interval=640", "train.eval_interval=640",
         "train.eval_episodes=2", "train.checkpoint_interval=640", "train.progress_bar=false"]
SMALL_ALGO = {
    "ippo": ["algo.num_envs=16", "algo.frames_per_batch=640", "algo.minibatch_size=320"],
    "mappo": ["algo.num_envs=16", "algo.frames_per_batch=640", "algo.minibatch_size=320"],
    "qmix": ["algo.batch_size=128", "algo.num_envs=16", "algo.frames_per_batch=320"],
    "vdn": ["algo.batch_size=128", "algo.num_envs=16", "algo.frames_per_batch=320"],
    "iql": ["algo.batch_size=128", "algo.num_envs=16", "algo.frames_per_batch=320"],
    "masac": ["algo.batch_size=128", "algo.num_envs=16", "algo.frames_per_batch=320"],
}


def read_metrics(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.parametrize("algo", sorted(SMALL_ALGO))
def test_every_algorithm_through_the_cli(algo, tmp_path):
    run_dir = tmp_path / algo
    train(f"algo={algo}", *QUICK, *SMALL_ALGO[algo], f"hydra.run.dir={run_dir}", cwd=tmp_path)
    for name in ("config.yaml", "metrics.csv", "learning_curve.png", "eval_episode.gif", "checkpoints/last.pt"):
        assert (run_dir / name).is_file(), name
    rows = read_metrics(run_dir)
    assert {"frames", "train/fps", "train/wall_time", "eval/team_return", "eval/agent_return",
            "eval/deliveries"} <= set(rows[0])
    assert float(rows[-1]["frames"]) >= 1280
    assert any(key.startswith("loss/") for row in rows for key, value in row.items() if value), "no loss logged"
    payload = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert payload["config"]["algo"]["name"] == algo and payload["frames"] >= 1280
    assert payload["learner"]["updates"] > 0
    assert not (run_dir / "torchrl_csv").exists(), "metrics.csv is the one CSV of a run"


def test_n_step_returns_train_even_when_a_batch_is_shorter_than_the_window(tmp_path):
    # 2 steps per batch, 3-step windows: the first batch stores nothing, the later ones 2 steps each
    run_dir = tmp_path / "masac_n3"
    train("algo=masac", *QUICK, "algo.batch_size=64", "algo.num_envs=16", "algo.frames_per_batch=32",
          "algo.n_steps=3", f"hydra.run.dir={run_dir}", cwd=tmp_path)
    payload = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert payload["config"]["algo"]["n_steps"] == 3 and payload["learner"]["updates"] > 0
    result = train("algo=ippo", "algo.n_steps=3", f"hydra.run.dir={tmp_path / 'x'}", cwd=tmp_path, check=False)
    assert result.returncode != 0 and "unknown config key 'algo.n_steps'" in result.stderr


def test_mistyped_key_names_the_valid_ones(tmp_path):
    result = train("algo=qmix", "algo.lrr=0.1", f"hydra.run.dir={tmp_path / 'x'}", cwd=tmp_path, check=False)
    assert result.returncode != 0
    assert "unknown config key 'algo.lrr'. Did you mean 'algo.lr'?" in result.stderr
    assert "'eps_anneal_frames'" in result.stderr
    result = train("algo=ippo", "trian.total_frames=5", cwd=tmp_path, check=False)
    assert result.returncode != 0 and "Did you mean 'train'?" in result.stderr
    assert "Valid keys of '<root>'" in result.stderr and "'train'" in result.stderr


@pytest.mark.parametrize("override, message", [
    ("algo.lr=-1", "algo.lr must be > 0"),
    ("algo=qmx", "Could not find 'algo/qmx'"),
    ("algo.frames_per_batch=1000", "must be a multiple of algo.num_envs=512"),
    ("env.task=tiny-2agg", "Unknown task 'tiny-2agg'. Did you mean 'tiny-2ag'"),
    ("algo.lr=fast", "Value 'fast' of type 'str' could not be converted to Float"),
    ("logger.backends=[csv,mlflow]", "logger.backends='mlflow' is not valid"),
    ("train.stop_after_minutes=0", "train.stop_after_minutes must be > 0, got 0.0"),
])
def test_bad_values_fail_at_start(override, message, tmp_path):
    result = train(override, f"hydra.run.dir={tmp_path / 'x'}", cwd=tmp_path, check=False)
    assert result.returncode != 0
    assert message in result.stderr, result.stderr[-2000:]
    assert not (tmp_path / "x" / "checkpoints").exists()


def test_multirun_sweep(tmp_path):
    sweep = tmp_path / "sweep"
    train("-m", "algo=iql,ippo", "seed=0,1", *QUICK, "train.total_frames=320", "train.gif=false",
          "algo.num_envs=16", "algo.frames_per_batch=320", f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    runs = sorted(p.name for p in sweep.iterdir() if p.is_dir() and (p / "metrics.csv").exists())
    assert len(runs) == 4 and all(name.split("_")[0] in "0123" for name in runs), runs
    assert "0_algo=iql,seed=0" in runs and "3_algo=ippo,seed=1" in runs


def test_sweep_over_unnamed_keys_keeps_every_run(tmp_path):
    """Jobs that differ only in keys the old directory name ignored (lr, hidden) each keep their run."""
    sweep = tmp_path / "sweep"
    train("-m", "algo=iql", "algo.lr=0.001,0.0005", "model.hidden=[32],[16,16]", *QUICK, "train.total_frames=320",
          "train.gif=false", "algo.num_envs=16", "algo.frames_per_batch=320", "algo.batch_size=64",
          f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    runs = sorted(p for p in sweep.iterdir() if p.is_dir())
    assert len(runs) == 4, [p.name for p in runs]
    seen = set()
    for run in runs:
        assert (run / "metrics.csv").is_file() and (run / "checkpoints" / "last.pt").is_file(), run.name
        config = load_checkpoint(run / "checkpoints" / "last.pt")["config"]
        seen.add((config["algo"]["lr"], tuple(config["model"]["hidden"])))
        assert f"algo.lr={config['algo']['lr']}" in run.name
    assert seen == {(0.001, (32,)), (0.001, (16, 16)), (0.0005, (32,)), (0.0005, (16, 16))}


def test_a_finished_run_is_never_overwritten(tmp_path):
    run_dir = tmp_path / "r"
    args = ["algo=iql", *QUICK, *SMALL_ALGO["iql"], "train.gif=false", f"hydra.run.dir={run_dir}"]
    train(*args, cwd=tmp_path)
    before = {name: (run_dir / name).read_bytes() for name in ("metrics.csv", "config.yaml", "checkpoints/last.pt")}
    result = train(*args, "algo.lr=0.01", cwd=tmp_path, check=False)
    assert result.returncode != 0
    assert "already holds a run" in result.stderr and "resume=true" in result.stderr, result.stderr[-2000:]
    assert "Traceback" not in result.stderr
    for name, content in before.items():
        assert (run_dir / name).read_bytes() == content, f"{name} was touched"


def test_env_config_names_the_run(tmp_path):
    result = train("algo=iql", *QUICK, *SMALL_ALGO["iql"], "train.gif=false", "hydra.run.dir=runs/x", cwd=tmp_path)
    assert "iql on easy_corridor (rware tiny-2ag" in result.stdout, result.stdout[-1000:]
    train("algo=iql", *QUICK, *SMALL_ALGO["iql"], "train.gif=false", cwd=tmp_path)
    assert len(list((tmp_path / "outputs").glob("*/*_iql_easy_corridor_s0"))) == 1


def test_env_overrides_take_every_reference_parameter(tmp_path):
    """The README's form (no '+') works for every reference parameter; an unknown one names the valid ones."""
    from warehouse_marl.envs import PARAMETER_NAMES

    run_dir = tmp_path / "short"
    train("algo=iql", "env=tiny_2ag", "env.overrides.max_steps=100", "env.overrides.request_queue_size=3",
          *QUICK[1:], *SMALL_ALGO["iql"], "train.gif=false", f"hydra.run.dir={run_dir}", cwd=tmp_path)
    config = load_checkpoint(run_dir / "checkpoints" / "last.pt")["config"]["env"]["overrides"]
    assert config["max_steps"] == 100 and config["request_queue_size"] == 3
    result = train(*[f"env.overrides.{name}=null" for name in PARAMETER_NAMES], "--cfg", "job", cwd=tmp_path)
    assert result.returncode == 0
    result = train("env.overrides.max_step=100", cwd=tmp_path, check=False)
    assert result.returncode != 0
    assert "Did you mean 'env.overrides.max_steps'?" in result.stderr
    assert all(f"'{name}'" in result.stderr for name in PARAMETER_NAMES), result.stderr[-2000:]


def test_wandb_offline_run_files(tmp_path):
    run_dir = tmp_path / "w"
    train("algo=iql", *QUICK, *SMALL_ALGO["iql"], "logger=wandb", "train.gif=false", f"hydra.run.dir={run_dir}",
          cwd=tmp_path)
    offline = list((run_dir / "wandb").glob("offline-run-*"))
    assert offline and any(offline[0].rglob("*.wandb")), "no offline wandb run was written"


def test_eval_cli_and_bad_checkpoints(tmp_path):
    run_dir = tmp_path / "r"
    train("algo=vdn", *QUICK, *SMALL_ALGO["vdn"], "train.gif=false", f"hydra.run.dir={run_dir}", cwd=tmp_path)
    gif = tmp_path / "eval.gif"
    result = subprocess.run([sys.executable, "-m", "warehouse_marl.evaluate", f"checkpoint={run_dir}", "episodes=3",
                             f"gif={gif}"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "eval/team_return=" in result.stdout and gif.is_file()

    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes((run_dir / "checkpoints" / "last.pt").read_bytes()[:1000])
    for argument, message in ((f"checkpoint={corrupt}", "not a readable warehouse-marl checkpoint"),
                              (f"checkpoint={tmp_path / 'missing.pt'}", "no checkpoint at"),
                              ("checkpont=x", "unknown key 'checkpont'. Did you mean 'checkpoint'?")):
        result = subprocess.run([sys.executable, "-m", "warehouse_marl.evaluate", argument], capture_output=True,
                                text=True, timeout=300)
        assert result.returncode != 0 and message in result.stderr, result.stderr[-2000:]
        assert "Traceback" not in result.stderr


def test_resume_with_another_algorithm_is_refused(tmp_path):
    run_dir = tmp_path / "r"
    train("algo=iql", *QUICK, *SMALL_ALGO["iql"], "train.gif=false", f"hydra.run.dir={run_dir}", cwd=tmp_path)
    result = train("algo=vdn", *QUICK, *SMALL_ALGO["vdn"], "resume=true", f"hydra.run.dir={run_dir}", cwd=tmp_path,
                   check=False)
    assert result.returncode != 0
    assert "does not match this configuration" in result.stderr and "algo.name: checkpoint has 'iql'" in result.stderr


def test_resume_after_a_kill(tmp_path):
    run_dir = tmp_path / "killed"
    args = ["algo=ippo", "env=easy_corridor", "algo.num_envs=16", "algo.frames_per_batch=640",
            "algo.minibatch_size=320", "train.total_frames=64000", "train.log_interval=640",
            "train.checkpoint_interval=1280", "train.eval_interval=1000000", "train.progress_bar=false",
            "train.gif=false", f"hydra.run.dir={run_dir}"]
    process = subprocess.Popen([sys.executable, "-m", "warehouse_marl.train", *args], cwd=tmp_path,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    checkpoint = run_dir / "checkpoints" / "last.pt"
    deadline = time.time() + 300
    while time.time() < deadline and not (checkpoint.exists() and load_checkpoint(checkpoint)["frames"] >= 3840):
        time.sleep(0.5)
    process.send_signal(signal.SIGKILL)
    process.wait()
    saved = load_checkpoint(checkpoint)
    assert 3840 <= saved["frames"] < 64000, "the run finished before it could be killed"
    train(*args, "resume=true", cwd=tmp_path)
    final = load_checkpoint(checkpoint)
    assert final["frames"] == 64000
    assert final["learner"]["updates"] > saved["learner"]["updates"]
    # The optimiser kept its state: Adam's step count continues from the checkpoint's.
    saved_steps = next(iter(saved["learner"]["optimizer"]["state"].values()))["step"]
    final_steps = next(iter(final["learner"]["optimizer"]["state"].values()))["step"]
    assert final_steps > saved_steps
    rows = read_metrics(run_dir)
    assert all(row["frames"].isdigit() for row in rows), "frame counts stay integers across the resume"
    frames = [float(row["frames"]) for row in rows]
    assert frames == sorted(frames) and frames[-1] == 64000, "metrics must continue, not restart"
    assert len(frames) == len(set(frames)) + 1, "only the final evaluation row shares a frame count"


def test_a_run_stopped_by_its_time_limit_is_evaluated_at_the_cut_and_resumes(tmp_path):
    run_dir = tmp_path / "budget"
    args = ["algo=ippo", "env=easy_corridor", "algo.num_envs=16", "algo.frames_per_batch=640",
            "algo.minibatch_size=320", "train.total_frames=3200", "train.log_interval=640",
            "train.checkpoint_interval=1280", "train.eval_interval=1000000", "train.eval_episodes=2",
            "train.progress_bar=false", "train.gif=false", f"hydra.run.dir={run_dir}"]
    # 6 ms: every batch takes longer, so the run stops after its first one
    cut = train(*args, "train.stop_after_minutes=0.0001", cwd=tmp_path)
    assert "train.stop_after_minutes=0.0001 reached at 640 of 3,200 frames" in cut.stderr
    assert load_checkpoint(run_dir / "checkpoints" / "last.pt")["frames"] == 640
    rows = read_metrics(run_dir)
    assert float(rows[-1]["frames"]) == 640 and rows[-1]["eval/team_return"], "evaluated at the cut"
    train(*args, "resume=true", cwd=tmp_path)
    assert load_checkpoint(run_dir / "checkpoints" / "last.pt")["frames"] == 3200
    assert float(read_metrics(run_dir)[-1]["frames"]) == 3200


def test_configs_ship_inside_the_wheel(tmp_path):
    """A non-editable install finds its Hydra configs in the package."""
    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(tmp_path), str(root)], check=True, capture_output=True, timeout=300)
    wheel = next(tmp_path.glob("warehouse_marl-*.whl"))
    import zipfile

    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    assert (site / "warehouse_marl" / "conf" / "algo" / "qmix.yaml").is_file()
    code = ("import sys; sys.argv=['x','algo=qmix','--cfg','job']; import warehouse_marl.train as t; "
            "assert t.__file__.startswith(sys.path[0]), t.__file__; t.main()")
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                            env={**os.environ, "PYTHONPATH": str(site)})
    assert result.returncode == 0, result.stderr[-2000:]
    assert "eps_anneal_frames: 50000" in result.stdout


def test_checkpoints_are_plain_tensors(tmp_path):
    """weights_only loading: a checkpoint holds tensors and plain containers, nothing pickled."""
    run_dir = tmp_path / "p"
    train("algo=masac", *QUICK, *SMALL_ALGO["masac"], "train.gif=false", f"hydra.run.dir={run_dir}", cwd=tmp_path)
    payload = torch.load(run_dir / "checkpoints" / "last.pt", weights_only=True)
    assert isinstance(payload["rng"]["torch"], torch.Tensor)
