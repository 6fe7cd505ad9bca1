"""Experiments and studies (conf/): every committed run under results/ recomposes to the settings it
saved, each key of a shipped experiment has at most three homes, and the experiments compose into
what they say they are."""

from __future__ import annotations

import dataclasses
import functools
from collections import defaultdict
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from hydra.types import RunMode
from omegaconf import OmegaConf

from warehouse_marl.reporting.runs import recorded_experiment
from warehouse_marl.training import TrainConfig, register_schemas, to_settings
from warehouse_marl.training.settings import StudySettings

register_schemas()

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "conf"
RESULTS = ROOT / "results"
EXPERIMENTS = sorted(path.stem for path in (CONF / "experiment").glob("*.yaml"))
STUDIES = sorted(path.stem for path in (CONF / "study").glob("*.yaml"))


def settings(*overrides: str):
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        return to_settings(compose(config_name="config", overrides=["run_dir=unused", *overrides]))


# ---------------------------------------------------------------------------------------------- committed runs
# Keys a run's config.yaml records that are not settings of what it learned, and so are not compared:
# run_dir (where it ran), threads (the cores of the machine it ran on), resume (the trainer records what
# resume=auto decided: true or false), train.gif / train.progress_bar (an evaluation GIF, a progress
# bar: outputs beside the learning). `experiment` is compared on its own (the report's reading of it).
RUNTIME_KEYS = {"run_dir", "threads", "resume", "train.gif", "train.progress_bar", "experiment"}
# Keys renamed since a committed run was made: (old key, old value) -> (new key, new value).
RENAMED_KEYS = {("algo.normalize_advantage", True): ("algo.advantage_scaling", "minibatch"),
                ("algo.normalize_advantage", False): ("algo.advantage_scaling", "none")}
# Runs exported without .hydra/overrides.yaml, by the benchmark scripts that made them: their command lines.
SCRIPTED = {
    "mpe": ["env=mpe_simple_spread", "algo={algo}", "seed={seed}"],  # benchmarks/mpe_validation.py
    "mpe/masac_200k": ["env=mpe_simple_spread", "algo=masac", "seed={seed}", "train.total_frames=200000",
                       "algo.buffer_size=200000", "train.eval_interval=50000", "train.checkpoint_interval=50000",
                       "train.log_interval=10000"],  # its LONGER row
    "continuous": ["env=continuous_warehouse", "algo={algo}", "model={model}", "seed={seed}"],  # continuous_learning.py
}
# Committed runs made before a default changed (not by renaming): what their overrides meant then, they
# mean today with these overrides added.
BEFORE = {
    # conf/tuning/tiny_2ag_{ippo,mappo}.yaml turned the action mask on for PPO on tiny-2ag
    "paper_quick/ippo/tiny_2ag": ["env.action_mask=false"], "paper_quick/mappo/tiny_2ag": ["env.action_mask=false"],
    "paper_standard_20M_unmasked": ["env.action_mask=false"],
    # conf/algo/ippo.yaml's entropy bonus went from 0.01 to 0.03 (its comment says why)
    "paper_quick/ippo": ["algo.entropy_coef=0.01"],
}


def translated_overrides(run_dir: Path, saved: dict) -> list[str]:
    """The overrides that made ``run_dir``, in today's names: ``variant=X`` is ``experiment=X`` (the
    variant group was folded into experiment with the same names), and a tuned-budget study's
    ``study.frames=N`` also meant ``train.total_frames=N`` (a Python rule then, YAML now); see
    :data:`SCRIPTED` and :data:`BEFORE` for the rest."""
    relative = run_dir.relative_to(RESULTS).as_posix()
    recorded = run_dir / ".hydra" / "overrides.yaml"
    if recorded.is_file():
        overrides = [str(item) for item in OmegaConf.load(recorded)]
    else:
        key = next(key for key in sorted(SCRIPTED, key=len, reverse=True) if relative.startswith(key))
        overrides = [item.format(algo=saved["algo"]["name"], model=saved["model"]["name"], seed=saved["seed"])
                     for item in SCRIPTED[key]]
    overrides = [f"experiment={item.split('=', 1)[1]}" if item.startswith("variant=") else item for item in overrides]
    frames = [item.split("=", 1)[1] for item in overrides if item.startswith("study.frames=")]
    if frames and "study=paper" not in overrides:
        overrides.append(f"train.total_frames={frames[-1]}")
    for folder, extra in BEFORE.items():
        overrides += [item for item in extra if relative.startswith(folder)
                      and not any(o.startswith(item.split("=")[0] + "=") for o in overrides)]
    return overrides


def flat(tree, prefix: str = "") -> dict:
    if not isinstance(tree, dict):
        return {prefix[:-1]: tree}
    return {key: value for name, child in tree.items() for key, value in flat(child, f"{prefix}{name}.").items()}


def test_every_committed_run_recomposes_from_its_overrides_to_the_settings_it_saved():
    runs = sorted(path.parent for path in RESULTS.rglob("config.yaml"))
    assert len(runs) >= 145
    groups = defaultdict(list)  # one composition per command line but the seed (seed is a plain key)
    for run_dir in runs:
        saved = OmegaConf.to_container(OmegaConf.load(run_dir / "config.yaml"))
        overrides = translated_overrides(run_dir, saved)
        groups[tuple(o for o in overrides if not o.startswith("seed="))].append((run_dir, saved))
    problems = []
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        for overrides, members in groups.items():
            config = to_settings(compose(config_name="config", overrides=[*overrides, "run_dir=unused"]))
            composed = flat(dataclasses.asdict(config))
            defaults = schema_defaults(type(config.env), type(config.algo))
            experiment = next((o.split("=", 1)[1] for o in overrides if o.startswith("experiment=")), "default")
            for run_dir, saved in members:
                where = run_dir.relative_to(RESULTS)
                recorded = dict(RENAMED_KEYS.get((key, value), (key, value)) if isinstance(value, (bool, str))
                                else (key, value) for key, value in flat(saved).items())
                reported = recorded_experiment(OmegaConf.create(saved))
                if reported not in (experiment, None if experiment == "default" else experiment):
                    problems.append(f"{where}: the report reads experiment {reported!r}, recomposed {experiment!r}")
                for key in sorted(set(composed) | set(recorded)):
                    if key in RUNTIME_KEYS or key == "seed" or key.startswith("study.variant"):
                        continue
                    if key not in recorded:  # a key added since the run: its default must be what the run did
                        if composed[key] != defaults.get(key, "<no default>"):
                            problems.append(f"{where}: {key}={composed[key]!r} is new, not its default {defaults.get(key)!r}")
                    elif recorded[key] != composed.get(key, "<absent>"):
                        problems.append(f"{where}: {key} saved {recorded[key]!r}, recomposed {composed.get(key, '<absent>')!r}")
    assert not problems, f"{len(problems)} differences:\n" + "\n".join(problems[:40])


@functools.cache
def schema_defaults(env_schema: type, algo_schema: type) -> dict:
    """Every key's dataclass default (``env.*`` from the env family's settings class, ``algo.*`` from the
    algorithm's, the rest from TrainConfig's)."""
    config = OmegaConf.to_container(OmegaConf.structured(TrainConfig))
    config["env"] = OmegaConf.to_container(OmegaConf.structured(env_schema))
    config["algo"] = OmegaConf.to_container(OmegaConf.structured(algo_schema))
    defaults = flat(config)  # study: None (a run outside a study); a study run's study.* keys from StudySettings
    defaults.update({f"study.{key}": value
                     for key, value in flat(OmegaConf.to_container(OmegaConf.structured(StudySettings))).items()})
    return defaults


# ---------------------------------------------------------------------------------------------- homes of a key
def files_setting_each_key(overrides: list[str]) -> dict[str, list[str]]:
    """For the composition of ``overrides``: each leaf key -> the YAML files of conf/ that set it
    themselves (not through their own defaults list), in composition order. Schemas (dataclass
    defaults) are not files."""
    loader = GlobalHydra.instance().config_loader()
    defaults = loader.compute_defaults_list(config_name="config", overrides=overrides, run_mode=RunMode.RUN)
    homes = defaultdict(list)
    for entry in defaults.defaults:
        path = CONF / f"{entry.config_path}.yaml"
        if entry.config_path is None or entry.config_path.startswith("hydra/") or not path.is_file():
            continue
        content = own_keys(path)
        package = "" if entry.package in ("", "_global_", None) else f"{entry.package}."
        for key in flat(content):
            if not key.startswith("hydra."):
                homes[f"{package}{key}"].append(str(path.relative_to(CONF)))
    return homes


@functools.cache
def own_keys(path: Path) -> dict:
    """What a YAML file sets itself: its content without its defaults list."""
    return {key: value for key, value in (yaml.safe_load(path.read_text()) or {}).items() if key != "defaults"}


def shipped_compositions() -> list[list[str]]:
    """Every shipped experiment on its own (the default env), every env x algo pair with tuning, and
    every grid entry (experiment x env) of every shipped study."""
    compositions = [[f"experiment={name}"] for name in EXPERIMENTS]
    for path in sorted((CONF / "tuning").glob("*.yaml")):
        env, algo = path.stem.rsplit("_", 1)
        compositions.append([f"env={env}", f"algo={algo}"])
    for study in STUDIES:
        params = yaml.safe_load((CONF / "study" / f"{study}.yaml").read_text())["hydra"]["sweeper"]["params"]
        for experiment in str(params["experiment"]).split(","):
            for env in str(params["env"]).split(","):
                compositions.append([f"study={study}", f"experiment={experiment}", f"env={env}"])
    return compositions


def test_every_key_of_a_shipped_experiment_has_at_most_three_homes():
    crowded = []
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        for overrides in shipped_compositions():
            for key, files in files_setting_each_key(overrides).items():
                if len(files) > 3:
                    crowded.append(f"{' '.join(overrides)}: {key} set in {files}")
    assert not crowded, "\n".join(sorted(set(crowded))[:20])


def test_experiments_extend_one_level_deep():
    """An experiment that sets keys extends at most one that does, which extends none that does: no
    chain of three experiments sets keys. (One that only chooses the algorithm and model on top of
    another, as qmix_gru_paper_optimized on paper_optimized, adds no level.)"""
    def parents(name: str) -> list[str]:
        defaults = (yaml.safe_load((CONF / "experiment" / f"{name}.yaml").read_text()) or {}).get("defaults", [])
        return [entry for entry in defaults if isinstance(entry, str) and entry != "_self_"]

    def levels(name: str) -> int:
        assert name in EXPERIMENTS, f"an experiment extends {name}, which is not an experiment"
        return bool(own_keys(CONF / "experiment" / f"{name}.yaml")) + max(map(levels, parents(name)), default=0)

    assert {name: levels(name) for name in EXPERIMENTS if levels(name) > 2} == {}
    assert levels("qmix_gru_fast_4x32_eps50k") == levels("paper_optimized") == 2  # the deepest ones


# ---------------------------------------------------------------------------------------------- experiments
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_shipped_experiment_composes_into_valid_settings(name):
    algo = ["algo=qmix"] if name.startswith("paper_") else []  # the paper's schedules are for value decomposition
    config = settings(f"experiment={name}", *algo)
    if name in ("ippo", "iql", "mappo", "masac", "qmix", "random", "vdn"):
        assert config.algo.name == name


@pytest.mark.parametrize("model", ["mlp", "gru"])
@pytest.mark.parametrize("algo", ["qmix", "vdn", "iql"])
def test_paper_optimized_is_paper_default_with_its_larger_batches_buffer_and_schedule(algo, model):
    default = dataclasses.asdict(settings(f"algo={algo}", f"model={model}", "experiment=paper_default"))
    optimized = dataclasses.asdict(settings(f"algo={algo}", f"model={model}", "experiment=paper_optimized"))
    differing = {(group, key) for group in ("algo", "train", "env", "model")
                 for key in default[group] if default[group][key] != optimized[group][key]}
    assert differing == {("algo", "batch_size"), ("algo", "sequences_per_update"), ("algo", "buffer_size"),
                         ("algo", "eps_anneal_frames"), ("train", "total_frames")}
    # 32 episodes of 500 steps per update in the default preset, for transitions and for sequences.
    assert default["algo"]["batch_size"] == default["algo"]["seq_len"] * default["algo"]["sequences_per_update"]


def test_value_decomposition_preset_with_an_actor_critic_algorithm_names_the_bad_key():
    with pytest.raises(Exception, match="batch_size.* not in .PPOSettings"):
        settings("algo=ippo", "experiment=paper_default")


@pytest.mark.parametrize(("overrides", "mask"), [
    (("algo=ippo",), True),  # the main job
    (("algo=mappo",), True),
    (("experiment=ippo",), True),  # a study's grid entry
    (("algo=ippo", "env=small_4ag"), False),  # measured on tiny-2ag only
    (("algo=qmix",), False),
    (("algo=ippo", "env.action_mask=false"), False),  # the command line wins
])
def test_ppo_on_tiny_2ag_gets_the_action_mask_it_was_measured_with(overrides, mask):
    assert settings(*overrides).env.action_mask is mask


def test_the_command_line_wins_over_the_study_and_the_experiment():
    assert settings("experiment=quick", "train.total_frames=640").train.total_frames == 640
    assert settings("experiment=quick", "algo=vdn").algo.name == "vdn"
    config = settings("study=paper", "experiment=qmix_gru_fast_4x32", "study.frames=6400")
    assert config.train.total_frames == 6400 and config.train.log_interval == 320
    with pytest.raises(Exception, match="study.frames=2000000 but train.total_frames=640"):
        settings("study=paper", "experiment=ippo", "train.total_frames=640")
