"""The training and evaluation apps end to end: in this process through the app's own functions
(``training_app.train_in_process``: the overrides checked, the config composed, the run trained),
Hydra's flags through the app's ``main``, and two real processes: the console script, and a run
killed mid-way and resumed. Real multirun sweeps that train are in the ``learning`` tier."""

from __future__ import annotations

import csv
import logging
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf
from training_app import compose_app_config, train, train_in_process

from warehouse_marl import evaluate
from warehouse_marl import train as train_app
from warehouse_marl.training import to_settings
from warehouse_marl.training.checkpoint import load_checkpoint
from warehouse_marl.training.resolvers import MAX_JOB_DIR, job_dir_name
from warehouse_marl.training.settings import LoggerSettings, ModelSettings, StudySettings, WandbSettings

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
IQL = ["algo=iql", *QUICK, *SMALL_ALGO["iql"], "train.gif=false"]


def read_metrics(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def app_error(*overrides: str, run_dir: Path) -> str:
    """The message the app exits with for ``overrides`` (the test fails if it trains instead)."""
    with pytest.raises(SystemExit) as exit_info:
        train_in_process(*overrides, run_dir=run_dir)
    return str(exit_info.value.code)


@pytest.fixture
def run_app(monkeypatch, capsys):
    """``run_app(*arguments) -> (exit status, stdout, stderr)``: the console script's ``main`` with
    ``arguments`` as its command line, in this process; Hydra's global state restored after."""
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level

    def run(*arguments: str) -> tuple[int, str, str]:
        monkeypatch.setattr(sys, "argv", ["warehouse-marl-train", *arguments])
        status = 0
        try:
            train_app.main()
        except SystemExit as error:
            status = error.code if isinstance(error.code, int) else 1
        finally:
            HydraConfig.instance().cfg = None
            root.handlers[:], root.level = handlers, level  # --info configures logging to stdout
        out, err = capsys.readouterr()
        return status, out, err

    return run


# ---------------------------------------------------------------------------------------------- runs
@pytest.mark.parametrize("algo", sorted(SMALL_ALGO))
def test_every_algorithm_through_the_app(algo, tmp_path):
    run_dir = tmp_path / algo
    final = train_in_process(f"algo={algo}", *QUICK, *SMALL_ALGO[algo], run_dir=run_dir)
    for name in ("config.yaml", "metrics.csv", "learning_curve.png", "eval_episode.gif", "checkpoints/last.pt"):
        assert (run_dir / name).is_file(), name
    rows = read_metrics(run_dir)
    assert {"frames", "train/fps", "train/wall_time", "eval/team_return", "eval/agent_return",
            "eval/deliveries"} <= set(rows[0])
    assert float(rows[-1]["frames"]) >= 1280 and float(rows[-1]["eval/team_return"]) == final["eval/team_return"]
    assert any(key.startswith("loss/") for row in rows for key, value in row.items() if value), "no loss logged"
    payload = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert payload["config"]["algo"]["name"] == algo and payload["frames"] >= 1280
    assert payload["learner"]["updates"] > 0
    assert not (run_dir / "torchrl_csv").exists(), "metrics.csv is the one CSV of a run"


def test_n_step_returns_train_even_when_a_batch_is_shorter_than_the_window(tmp_path):
    # 2 steps per batch, 3-step windows: the first batch stores nothing, the later ones 2 steps each
    run_dir = tmp_path / "masac_n3"
    train_in_process("algo=masac", *QUICK, "algo.batch_size=64", "algo.num_envs=16", "algo.frames_per_batch=32",
                     "algo.n_steps=3", run_dir=run_dir)
    payload = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert payload["config"]["algo"]["n_steps"] == 3 and payload["learner"]["updates"] > 0
    assert "unknown config key 'algo.n_steps'" in app_error("algo=ippo", "algo.n_steps=3", run_dir=tmp_path / "x")


def test_checkpoints_are_plain_tensors(tmp_path):
    """weights_only loading: a checkpoint holds tensors and plain containers, nothing pickled."""
    run_dir = tmp_path / "p"
    train_in_process("algo=masac", *QUICK, *SMALL_ALGO["masac"], "train.gif=false", run_dir=run_dir)
    payload = torch.load(run_dir / "checkpoints" / "last.pt", weights_only=True)
    assert isinstance(payload["rng"]["torch"], torch.Tensor)


def test_wandb_offline_run_files(tmp_path):
    run_dir = tmp_path / "w"
    train_in_process(*IQL, "logger=wandb", run_dir=run_dir)
    offline = list((run_dir / "wandb").glob("offline-run-*"))
    assert offline and any(offline[0].rglob("*.wandb")), "no offline wandb run was written"


def test_env_overrides_take_every_reference_parameter(tmp_path):
    """The README's form (no '+') works for every reference parameter; an unknown one names the valid ones."""
    from warehouse_marl.envs import PARAMETER_NAMES

    run_dir = tmp_path / "short"
    train_in_process("algo=iql", "env=tiny_2ag", "env.overrides.max_steps=100", "env.overrides.request_queue_size=3",
                     *QUICK[1:], *SMALL_ALGO["iql"], "train.gif=false", run_dir=run_dir)
    config = load_checkpoint(run_dir / "checkpoints" / "last.pt")["config"]["env"]["overrides"]
    assert config["max_steps"] == 100 and config["request_queue_size"] == 3
    train_app.check_overrides([f"env.overrides.{name}=null" for name in PARAMETER_NAMES])  # each one composes
    message = app_error("env.overrides.max_step=100", run_dir=tmp_path / "x")
    assert "Did you mean 'env.overrides.max_steps'?" in message
    assert all(f"'{name}'" in message for name in PARAMETER_NAMES), message


# ---------------------------------------------------------------------------------------------- bad input
def test_mistyped_key_names_the_valid_ones(tmp_path):
    message = app_error("algo=qmix", "algo.lrr=0.1", run_dir=tmp_path / "x")
    assert "unknown config key 'algo.lrr'. Did you mean 'algo.lr'?" in message and "'eps_anneal_frames'" in message
    message = app_error("algo=ippo", "trian.total_frames=5", run_dir=tmp_path / "x")
    assert "Did you mean 'train'?" in message and "Valid keys of '<root>'" in message and "'train'" in message
    # in a sweep, every swept value is checked, not only the first
    with pytest.raises(SystemExit, match=r"Could not find 'algo/qmx'"):
        train_app.check_overrides(["-m", "algo=iql,qmx", "seed=0,1"])


@pytest.mark.parametrize("override, message", [
    ("algo.lr=-1", "algo.lr must be > 0"),
    ("algo=qmx", "Could not find 'algo/qmx'"),
    ("algo.frames_per_batch=1000", "must be a multiple of algo.num_envs=512"),
    ("env.task=tiny-2agg", "Unknown task 'tiny-2agg'. Did you mean 'tiny-2ag'"),
    ("algo.lr=fast", "Value 'fast' of type 'str' could not be converted to Float"),
    ("train.stop_after_minutes=0", "train.stop_after_minutes must be > 0, got 0.0"),
])
def test_bad_values_fail_at_start(override, message, tmp_path):
    assert message in app_error(override, run_dir=tmp_path / "x")
    assert not (tmp_path / "x" / "checkpoints").exists()


# Every choice field of the run's own settings (the algorithms' are tested with their settings): the key,
# the settings class and field holding it, a wrong value, and the valid choices in the app's order.
CHOICE_FIELDS = [
    ("model.name", ModelSettings, "name", "lstm", ["mlp", "gru"]),
    ("model.activation", ModelSettings, "activation", "gelu", ["relu", "tanh", "elu"]),
    ("logger.backends", LoggerSettings, "backends", "mlflow", ["csv", "wandb", "tensorboard"]),
    ("logger.wandb.mode", WandbSettings, "mode", "cloud", ["offline", "online"]),
    ("study.protocol", StudySettings, "protocol", "long", ["paper", "standard"]),
]


@pytest.mark.parametrize("key, settings_class, field, wrong, valid", CHOICE_FIELDS, ids=[c[0] for c in CHOICE_FIELDS])
def test_a_wrong_choice_names_the_valid_ones_in_the_app_and_in_python(key, settings_class, field, wrong, valid,
                                                                      tmp_path):
    value = f"[csv,{wrong}]" if field == "backends" else wrong
    message = app_error(*(["study=paper"] if key.startswith("study.") else []), f"{key}={value}", run_dir=tmp_path)
    assert f"Invalid value '{wrong}', expected one of [{', '.join(valid)}]" in message
    assert not (tmp_path / "checkpoints").exists()
    with pytest.raises(ValueError, match=re.escape(f"{key}={wrong!r} is not valid; valid choices: {sorted(valid)}")):
        settings_class(**{field: [wrong] if field == "backends" else wrong})


@pytest.mark.parametrize("override, instead", [("variant=qmix_gru_fast", "experiment=qmix_gru_fast"),
                                               ("+variant=quick", "+experiment=quick"),
                                               ("variant=quick,default", "experiment=quick,default")])
def test_the_old_variant_group_names_its_new_name_in_train_and_study(override, instead):
    from warehouse_marl.studies import study_command

    renamed = f"'{override}': the 'variant' group is now 'experiment'; pass {instead}"
    with pytest.raises(SystemExit, match=re.escape(f"warehouse-marl-train: {renamed}")):
        train_app.check_overrides(["-m", override, "seed=0,1"])
    with pytest.raises(SystemExit, match=re.escape(f"warehouse-marl-study: {renamed}")):
        study_command("paper", [override])


def test_a_config_composed_outside_the_app_asks_for_its_run_dir():
    cfg, _ = compose_app_config("algo=iql")
    with pytest.raises(Exception, match="compose the config with run_dir=PATH"):
        to_settings(cfg)


def test_a_finished_run_is_never_overwritten(tmp_path):
    run_dir = tmp_path / "r"
    train_in_process(*IQL, run_dir=run_dir)
    before = {name: (run_dir / name).read_bytes() for name in ("metrics.csv", "config.yaml", "checkpoints/last.pt")}
    message = app_error(*IQL, "algo.lr=0.01", run_dir=run_dir)
    assert "already holds a run" in message and "resume=true" in message, message
    for name, content in before.items():
        assert (run_dir / name).read_bytes() == content, f"{name} was touched"


def test_resume_with_another_algorithm_is_refused(tmp_path):
    run_dir = tmp_path / "r"
    train_in_process(*IQL, run_dir=run_dir)
    message = app_error("algo=vdn", *QUICK, *SMALL_ALGO["vdn"], "resume=true", run_dir=run_dir)
    assert "does not match this configuration" in message and "algo.name: checkpoint has 'iql'" in message


def test_eval_app_and_bad_checkpoints(tmp_path, capsys):
    run_dir = tmp_path / "r"
    train_in_process("algo=vdn", *QUICK, *SMALL_ALGO["vdn"], "train.gif=false", run_dir=run_dir)
    gif = tmp_path / "eval.gif"
    evaluate.main([f"checkpoint={run_dir}", "episodes=3", f"gif='{gif}'"])  # quoted as Hydra's grammar allows
    assert "eval/team_return=" in capsys.readouterr().out and gif.is_file()

    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes((run_dir / "checkpoints" / "last.pt").read_bytes()[:1000])
    for argument, message in ((f"checkpoint={corrupt}", "not a readable warehouse-marl checkpoint"),
                              (f"checkpoint={tmp_path / 'missing.pt'}", "no checkpoint at"),
                              ("checkpont=x", "unknown key 'checkpont'. Did you mean 'checkpoint'?"),
                              ("episodes=many", "'episodes=many': Value 'many' of type 'str' could not be converted"),
                              ("checkpoint", "expected key=value arguments, got 'checkpoint'; valid keys"),
                              ("seed=0,1", "one plain key=value per key (no sweep"),
                              ("episodes=3", "checkpoint=PATH is required")):
        with pytest.raises(SystemExit) as exit_info:
            evaluate.main([argument])
        assert message in str(exit_info.value.code)


# ---------------------------------------------------------------------------------------------- resume
def test_a_run_stopped_by_its_time_limit_is_evaluated_at_the_cut_and_resumes(tmp_path, capsys):
    run_dir = tmp_path / "budget"
    args = ["algo=ippo", "env=easy_corridor", "algo.num_envs=16", "algo.frames_per_batch=640",
            "algo.minibatch_size=320", "train.total_frames=3200", "train.log_interval=640",
            "train.checkpoint_interval=1280", "train.eval_interval=1000000", "train.eval_episodes=2",
            "train.progress_bar=false", "train.gif=false"]
    # 6 ms: every batch takes longer, so the run stops after its first one
    train_in_process(*args, "train.stop_after_minutes=0.0001", run_dir=run_dir)
    assert "train.stop_after_minutes=0.0001 reached at 640 of 3,200 frames" in capsys.readouterr().err
    assert load_checkpoint(run_dir / "checkpoints" / "last.pt")["frames"] == 640
    rows = read_metrics(run_dir)
    assert float(rows[-1]["frames"]) == 640 and rows[-1]["eval/team_return"], "evaluated at the cut"
    train_in_process(*args, "resume=true", run_dir=run_dir)
    assert load_checkpoint(run_dir / "checkpoints" / "last.pt")["frames"] == 3200
    assert float(read_metrics(run_dir)[-1]["frames"]) == 3200


def test_resume_auto_skips_a_finished_run_and_resumes_an_interrupted_one(tmp_path, capsys):
    run_dir = tmp_path / "auto"
    args = ["algo=random", "env=easy_corridor", "algo.num_envs=8", "algo.frames_per_batch=160",
            "train.log_interval=160", "train.eval_interval=320", "train.checkpoint_interval=320",
            "train.eval_episodes=2", "train.progress_bar=false", "train.gif=false", "resume=auto"]
    first = train_in_process(*args, "train.total_frames=640", run_dir=run_dir)
    metrics = (run_dir / "metrics.csv").read_bytes()
    again = train_in_process(*args, "train.total_frames=640", run_dir=run_dir)
    assert "finished earlier" in capsys.readouterr().out
    assert again["eval/team_return"] == first["eval/team_return"] and (run_dir / "metrics.csv").read_bytes() == metrics
    train_in_process(*args, "train.total_frames=960", run_dir=run_dir)  # a larger budget continues the run
    frames = [int(row["frames"]) for row in read_metrics(run_dir)]
    assert frames[-1] == 960 and frames == sorted(frames)
    assert (run_dir / "metrics.csv").read_bytes().startswith(metrics.split(b"\n")[0]), "the same columns"
    assert load_checkpoint(run_dir / "checkpoints" / "last.pt")["frames"] == 960


def test_resume_after_a_kill(tmp_path):
    """A real process killed mid-run (SIGKILL: no cleanup), then resumed in a new one, to a budget a
    few batches past its last checkpoint."""
    run_dir = tmp_path / "killed"
    args = ["algo=ippo", "env=easy_corridor", "algo.num_envs=16", "algo.frames_per_batch=640",
            "algo.minibatch_size=320", "train.log_interval=640", "train.checkpoint_interval=1280",
            "train.eval_interval=1000000", "train.progress_bar=false", "train.gif=false", f"hydra.run.dir={run_dir}"]
    process = subprocess.Popen([sys.executable, "-m", "warehouse_marl.train", *args, "train.total_frames=6400000"],
                               cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    checkpoint = run_dir / "checkpoints" / "last.pt"
    deadline = time.time() + 600
    while time.time() < deadline and process.poll() is None and not (
            checkpoint.exists() and load_checkpoint(checkpoint)["frames"] >= 3840):
        time.sleep(0.5)
    process.send_signal(signal.SIGKILL)
    process.wait()
    saved = load_checkpoint(checkpoint)
    assert saved["frames"] >= 3840, "the run died or hung before its checkpoints"
    total = saved["frames"] + 1920
    train(*args, f"train.total_frames={total}", "resume=true", cwd=tmp_path)
    final = load_checkpoint(checkpoint)
    assert final["frames"] == total
    assert final["learner"]["updates"] > saved["learner"]["updates"]
    # The optimiser kept its state: Adam's step count continues from the checkpoint's.
    saved_steps = next(iter(saved["learner"]["optimizer"]["state"].values()))["step"]
    final_steps = next(iter(final["learner"]["optimizer"]["state"].values()))["step"]
    assert final_steps > saved_steps
    rows = read_metrics(run_dir)
    assert all(row["frames"].isdigit() for row in rows), "frame counts stay integers across the resume"
    frames = [float(row["frames"]) for row in rows]
    assert frames == sorted(frames) and frames[-1] == total, "metrics must continue, not restart"
    assert len(frames) == len(set(frames)) + 1, "only the final evaluation row shares a frame count"


# ---------------------------------------------------------------------------------------------- Hydra's flags
SWEEP = ["-m", "algo=iql,ippo", "seed=0,1"]


@pytest.mark.parametrize("sweep", [[], SWEEP], ids=["run", "multirun"])
def test_hydra_inspection_flags_show_the_config_with_and_without_a_sweep(sweep, run_app):
    """``--cfg job|hydra|all``, ``--resolve`` (also with ``--cfg hydra``), ``--info``, ``--help``: with a
    sweep, of its first job."""
    algo = ["algo=iql"] if not sweep else []
    status, out, err = run_app(*sweep, *algo, "--cfg", "job")
    job = OmegaConf.create(out)
    assert status == 0 and job.algo.name == "iql" and job.seed == 0 and "hydra" not in job, err
    if sweep:
        assert "a sweep of 4 job(s)" in err and "its first job (algo=iql seed=0)" in err
    status, out, err = run_app(*sweep, *algo, "--cfg", "hydra")
    hydra = OmegaConf.create(out)
    assert status == 0 and set(hydra) == {"hydra"}, err
    assert hydra.hydra.mode == ("MULTIRUN" if sweep else None)
    # resolved: hydra.run.dir interpolates the run's own keys, which Hydra's --cfg hydra removes first
    status, out, err = run_app(*sweep, *algo, "--cfg", "hydra", "--resolve")
    hydra = OmegaConf.create(out).hydra
    assert status == 0 and re.fullmatch(r"outputs/[\d-]+/[\d-]+_iql_tiny_2ag_s0", hydra.run.dir), err
    assert "help" not in hydra and "hydra_help" not in hydra and hydra.mode == ("MULTIRUN" if sweep else None)
    if sweep:
        assert hydra.sweep.subdir == "0_algo=iql,seed=0" and hydra.job.num == 0
    status, out, err = run_app(*sweep, *algo, "--cfg", "hydra", "--resolve", "--package", "hydra.run")
    assert status == 0 and out.startswith("# @package hydra.run") and "_iql_tiny_2ag_s0" in out, err
    status, out, err = run_app(*sweep, *algo, "--cfg", "all", "--resolve")
    everything = OmegaConf.create(out)
    assert status == 0 and everything.algo.name == "iql" and "hydra" in everything, err
    if sweep:  # the first job's own directory: its number, then its overrides
        assert everything.run_dir == f"{everything.hydra.sweep.dir}/0_algo=iql,seed=0"
    else:  # conf/config.yaml's hydra.run.dir: outputs/<date>/<time>_<algo>_<env>_s<seed>
        assert re.fullmatch(r"outputs/[\d-]+/[\d-]+_iql_tiny_2ag_s0", everything.run_dir), everything.run_dir
    status, out, err = run_app(*sweep, *algo, "--cfg", "job", "--package", "algo")
    assert status == 0 and OmegaConf.create(out).name == "iql", err
    for info in (["--info"], ["--info", "defaults"]):
        status, out, err = run_app(*sweep, *algo, *info)
        assert status == 0 and "Defaults List" in out and "algo/iql" in out, err
    status, out, err = run_app(*sweep, *algo, "--help")
    assert status == 0 and "== Configuration groups ==" in out and "algo: " in out and "name: iql" in out, err


@pytest.mark.parametrize("study", ["continuous", "mpe", "paper", "scale"])
def test_a_study_is_a_multirun_of_the_training_app(study, run_app):
    """``warehouse-marl-study NAME`` runs ``warehouse-marl-train study=NAME``: a multirun without ``-m``."""
    status, out, err = run_app(f"study={study}", "--cfg", "hydra")
    assert status == 0 and OmegaConf.create(out).hydra.mode == "MULTIRUN", err


def test_a_sweep_job_directory_is_unique_readable_and_one_path_component():
    assert job_dir_name(3, "algo=iql,seed=1") == "3_algo=iql,seed=1"
    assert job_dir_name(0, "") == "0" and job_dir_name(2, None) == "2"
    assert job_dir_name(1, "model.hidden=[16,16]") == "1_model.hidden=_16,16_"
    long = ",".join(f"algo.key_{n}={n}" for n in range(40))
    name = job_dir_name(12, long)
    assert len(name) <= MAX_JOB_DIR + 3 and "/" not in name
    assert name == job_dir_name(12, long), "the same on a rerun"
    assert name != job_dir_name(12, long.replace("=39", "=40")), "a long name keeps what tells jobs apart"


# ---------------------------------------------------------------------------------------------- real processes
def test_the_console_script_trains_and_inspects_a_sweep(tmp_path):
    """The installed ``warehouse-marl-train`` end to end: a sweep inspected (the argv of issue 28's
    defect), then a tiny run with Hydra's own files."""
    script = shutil.which("warehouse-marl-train", path=str(Path(sys.executable).parent))
    if script is None:
        pytest.skip("warehouse-marl-train is not installed beside this Python (pip install -e .)")
    inspect = subprocess.run([script, "-m", "seed=0,1", "--cfg", "job"], cwd=tmp_path, capture_output=True, text=True,
                             timeout=600)
    assert inspect.returncode == 0 and OmegaConf.create(inspect.stdout).seed == 0, inspect.stderr[-2000:]
    run_dir = tmp_path / "run"
    result = subprocess.run([script, "algo=random", "env=easy_corridor", "experiment=quick", "train.total_frames=640",
                             "train.gif=false", "train.progress_bar=false", f"hydra.run.dir={run_dir}"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "random on easy_corridor (rware tiny-2ag" in result.stdout and f"run directory {run_dir}" in result.stdout
    assert OmegaConf.load(run_dir / ".hydra" / "overrides.yaml")[0] == "algo=random"
    assert OmegaConf.load(run_dir / "config.yaml").experiment == "quick"
    assert int(read_metrics(run_dir)[-1]["frames"]) == 640


def test_configs_ship_inside_the_wheel(tmp_path):
    """A non-editable install finds its Hydra configs in the package."""
    import os
    import zipfile

    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(tmp_path), str(root)], check=True, capture_output=True, timeout=300)
    wheel = next(tmp_path.glob("warehouse_marl-*.whl"))
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    # pyproject.toml lists the packages by hand: every subpackage and every config must be in the wheel
    shipped = set(zipfile.ZipFile(wheel).namelist())
    sources = {path.relative_to(root).as_posix() for path in (root / "warehouse_marl").rglob("*.py")
               if "conf" not in path.relative_to(root).parts}
    configs = {f"warehouse_marl/{path.relative_to(root).as_posix()}" for path in (root / "conf").rglob("*.yaml")}
    assert len(configs) > 50 and not (sources | configs) - shipped, sorted((sources | configs) - shipped)
    code = ("import sys; sys.argv=['x','algo=qmix','--cfg','job']; import warehouse_marl.train as t; "
            "assert t.__file__.startswith(sys.path[0]), t.__file__; t.main()")
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                            env={**os.environ, "PYTHONPATH": str(site)})
    assert result.returncode == 0, result.stderr[-2000:]
    assert OmegaConf.create(result.stdout).algo.name == "qmix"


@pytest.mark.learning
def test_multirun_sweep_names_each_job_by_number_and_overrides(tmp_path):
    sweep = tmp_path / "sweep"
    train("-m", "algo=iql,ippo", "algo.lr=0.001,0.0005", *QUICK, "train.total_frames=320", "train.gif=false",
          "algo.num_envs=16", "algo.frames_per_batch=320", f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    runs = sorted(p for p in sweep.iterdir() if p.is_dir())
    assert [run.name.split("_")[0] for run in runs] == ["0", "1", "2", "3"], [run.name for run in runs]
    seen = set()
    for run in runs:
        assert (run / "metrics.csv").is_file() and (run / "checkpoints" / "last.pt").is_file(), run.name
        config = load_checkpoint(run / "checkpoints" / "last.pt")["config"]
        seen.add((config["algo"]["name"], config["algo"]["lr"]))
        assert f"algo.lr={config['algo']['lr']}" in run.name and f"algo={config['algo']['name']}" in run.name
    assert seen == {("iql", 0.001), ("iql", 0.0005), ("ippo", 0.001), ("ippo", 0.0005)}
