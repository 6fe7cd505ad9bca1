"""The public API: every exported name imports in a fresh interpreter and loads only what it needs.

A TorchRL user who takes our warehouse, mixer or GRU into their own loop must not pay for (or
need installed) PettingZoo, Gymnasium, Hydra, wandb or matplotlib. Each case below imports a
group of public names in a process of its own (a fork of one fresh ``python`` that has imported
only torch, tensordict and torchrl) and reports which of the heavy modules ended up in
``sys.modules``; the names that need one of them (the PettingZoo view, the Hydra glue) are
imported in their own process and must load exactly what they declare.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import json
import os
import subprocess
import sys

import pytest

HEAVY = ("pettingzoo", "gymnasium", "gym", "hydra", "omegaconf", "wandb", "matplotlib", "mpe2", "vmas", "pandas",
         "rliable", "tensorboard", "PIL", "pygame", "IPython")
PACKAGES = ("warehouse_marl.envs", "warehouse_marl.modules", "warehouse_marl.algorithms", "warehouse_marl.training",
            "warehouse_marl.reporting")
# Names whose import loads a heavy module on purpose, with the modules it may load.
NEEDS = {
    ("warehouse_marl.envs", "RwareParallelEnv"): {"pettingzoo", "gymnasium"},
    ("warehouse_marl.training", "register_schemas"): {"hydra", "omegaconf"},
    ("warehouse_marl.training", "to_settings"): {"hydra", "omegaconf"},
    ("warehouse_marl.training", "Trainer"): {"omegaconf"},  # writes config.yaml
    ("warehouse_marl.training", "make_env"): {"omegaconf"},  # lives beside the Trainer
    ("warehouse_marl.training", "CheckpointError"): set(),
}
# What importing the package itself (and its plain names) may load.
# run directories hold OmegaConf configs and a metrics.csv table, which reports read with pandas
PACKAGE_ALLOWS = {"warehouse_marl.reporting": {"omegaconf", "pandas"}}

# One interpreter probes every group: it imports what all of them share and none of HEAVY (torch and
# TorchRL, most of a fresh interpreter's import time) once, then imports each group in a fork of itself,
# which starts from exactly those modules, as a fresh interpreter that imported torch first would.
PROBE = """
import importlib, json, os, sys, traceback
groups, heavy = json.loads(sys.argv[1]), json.loads(sys.argv[2])
import tensordict, torch, torchrl  # noqa: E401,F401  (shared by every group)
shared = sorted(h for h in heavy if h in sys.modules)
if shared:
    sys.exit(f"importing torch, tensordict and torchrl loaded heavy modules {shared}: the probe cannot share them")
reports = []
for names in groups:
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            report = {}
            for module, name in names:  # in order: each name is charged with the heavy modules it brought in
                before = {h for h in heavy if h in sys.modules}
                getattr(importlib.import_module(module), name)
                report[module + "." + name] = sorted({h for h in heavy if h in sys.modules} - before)
            message, status = json.dumps(report), 0
        except BaseException:
            message, status = traceback.format_exc(), 1
        with os.fdopen(write, "w") as pipe:
            pipe.write(message)
        os._exit(status)
    os.close(write)
    with os.fdopen(read) as pipe:
        message = pipe.read()
    if os.waitpid(pid, 0)[1] != 0:
        sys.exit(f"importing {names} failed:\\n{message}")
    reports.append(json.loads(message))
print(json.dumps(reports))
"""
OPTIONAL_GROUPS = {
    "pettingzoo-view": [("warehouse_marl.envs", "RwareParallelEnv")],
    "trainer-then-hydra-glue": [("warehouse_marl.training", "CheckpointError"), ("warehouse_marl.training", "Trainer"),
                                ("warehouse_marl.training", "make_env"), ("warehouse_marl.training", "register_schemas"),
                                ("warehouse_marl.training", "to_settings")],
}


def public_names(package: str) -> list[str]:
    return list(importlib.import_module(package).__all__)


def plain_names() -> list[tuple[str, str]]:
    """envs, modules, algorithms and training, in dependency order, then the settings module itself."""
    settings = [("warehouse_marl.training.settings", name) for name in
                ("TrainConfig", "ModelSettings", "PPOSettings", "ValueDecompositionSettings", "SACSettings",
                 "TrainSettings", "LoggerSettings")]
    return [(package, name) for package in PACKAGES if package not in PACKAGE_ALLOWS
            for name in public_names(package) if (package, name) not in NEEDS] + settings


def allowed_names(package: str) -> list[tuple[str, str]]:
    return [(package, name) for name in public_names(package) if (package, name) not in NEEDS]


def probe(groups: list[list[tuple[str, str]]]) -> list[dict[str, set[str]]]:
    """For each group, ``{"package.name": heavy modules its import loaded}``, importing the group's names
    in order into a process that has loaded only torch, tensordict and torchrl."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run([sys.executable, "-c", PROBE, json.dumps(groups), json.dumps(HEAVY)], capture_output=True,
                            text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    reports = json.loads(result.stdout.strip().splitlines()[-1])
    return [{name: set(loaded) for name, loaded in report.items()} for report in reports]


@functools.cache
def probed_groups() -> dict[tuple[tuple[str, str], ...], dict[str, set[str]]]:
    """Every group the tests below check, probed in one interpreter."""
    groups = [plain_names(), *(allowed_names(package) for package in sorted(PACKAGE_ALLOWS)),
              *OPTIONAL_GROUPS.values()]
    return {tuple(group): report for group, report in zip(groups, probe(groups))}


def loaded_heavy_modules(names: list[tuple[str, str]]) -> dict[str, set[str]]:
    return probed_groups()[tuple(names)]


def test_public_names_load_no_heavy_module():
    """envs, modules, algorithms and training (each name is charged with what it brings in), then the
    settings module itself: it must need neither Hydra nor OmegaConf."""
    plain = plain_names()
    assert len(plain) > 50
    loaded = {name: heavy for name, heavy in loaded_heavy_modules(plain).items() if heavy}
    assert not loaded, f"these public names loaded heavy modules: {loaded}"


@pytest.mark.parametrize("package", sorted(PACKAGE_ALLOWS))
def test_packages_with_allowances_load_only_those(package):
    loaded = set().union(*loaded_heavy_modules(allowed_names(package)).values())
    assert loaded <= PACKAGE_ALLOWS[package], f"{package} loaded {sorted(loaded - PACKAGE_ALLOWS[package])}"


@pytest.mark.parametrize("group", list(OPTIONAL_GROUPS.values()), ids=list(OPTIONAL_GROUPS))
def test_names_with_optional_dependencies_load_only_those(group):
    assert set(group) <= set(NEEDS)
    for name, loaded in loaded_heavy_modules(group).items():
        package, _, attribute = name.rpartition(".")
        needs = NEEDS[(package, attribute)]
        assert loaded <= needs, f"{name} loaded {sorted(loaded - needs)}"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_resolves_and_documents_itself(package):
    module = importlib.import_module(package)
    assert module.__doc__ and len(module.__doc__) > 200, f"{package} needs a package docstring"
    for name in module.__all__:
        value = getattr(module, name)  # lazily exported names resolve too
        if inspect.isclass(value) or inspect.isfunction(value):
            assert inspect.getdoc(value), f"{package}.{name} has no docstring"
    assert set(module.__all__) <= set(dir(module))


def test_notebook_walkthrough_objects_work_from_the_public_names():
    """The public names are the real ones: a GRU Q-network and the QMIX mixer run on RWARE shapes."""
    import torch

    from warehouse_marl.envs import RwareEnv
    from warehouse_marl.modules import MonotonicMixer, RecurrentQNetwork

    env = RwareEnv("tiny-2ag", num_envs=3, seed=0)
    td = env.reset()
    obs = td["agents", "observation"]
    net = RecurrentQNetwork(obs.shape[2:], n_actions=5, n_agents=2, hidden_size=8)
    q, hidden = net(obs, torch.zeros(3, 2, 8), torch.ones(3, 1, dtype=torch.bool))
    assert q.shape == (3, 2, 5) and hidden.shape == (3, 2, 8)
    mixer = MonotonicMixer(td["state"].shape[1:], n_agents=2)
    assert mixer(q.max(-1, keepdim=True).values, td["state"]).shape == (3, 1)


def test_every_subpackage_ships_in_the_wheel():
    """pyproject lists the packages explicitly (conf/ is mapped in): a new subpackage must be listed too."""
    from pathlib import Path

    import tomllib

    root = Path(__file__).resolve().parents[1]
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(init.parent.relative_to(root).parts) for init in (root / "warehouse_marl").rglob("__init__.py")}
    assert found <= listed, f"add {sorted(found - listed)} to [tool.setuptools] packages in pyproject.toml"
