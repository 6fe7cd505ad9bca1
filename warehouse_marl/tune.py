"""``warehouse-marl-tune``: hyperparameter search with Optuna, as workers sharing one storage.

    warehouse-marl-tune search=quick                                               # a smoke search
    warehouse-marl-tune search=small_4ag_ippo tune.workers=2 hydra/launcher=joblib_pool
    warehouse-marl-tune search=small_4ag_ippo tune.workers=16 hydra/launcher=slurm tune.storage=journal:/shared/s.journal
    warehouse-marl-tune search=small_4ag_ippo --cfg job                           # inspect, as every Hydra app

A search (``conf/search/NAME.yaml``) names the training app's overrides every trial starts from, the
parameters to search (``float`` / ``int`` with ``low``, ``high``, ``log``, ``step``; ``categorical``
with ``choices``; a ``when: {key: value}`` makes a parameter exist only where an earlier one, such as
an ``algo`` choice, has that value), the trial count, the pruner and the re-run on fresh seeds.

The command is a Hydra multirun of ``tune.workers`` jobs through the launcher chosen (``basic``:
one after the other; ``joblib_pool``: side by side on this machine; ``slurm``, ``ray_*``: a cluster),
each job one worker with its share of the cores. A worker pulls trials from the storage until the
study holds ``search.trials`` finished (complete or pruned) ones; each trial trains in
``tuning/trials/<number>`` through the compose API (the training app's config, its overrides) and
reports every intermediate greedy evaluation, and a trial the pruner stops ends at once, its
directory kept and marked pruned (``trial.json``). Then the ``rerun.top_k`` best trials and the
defaults are re-run on ``rerun.seeds`` (the study ``NAME:rerun``, pulled the same way), the winner is
the highest mean and is written as ``conf/experiment/<export_name>.yaml``.

Why a command of its own rather than a Hydra sweeper plugin: a sweeper runs in one driver process
that launches trials in batches and waits for each batch, so a pruned trial's core idles until its
batch ends, and a killed driver takes the search with it. Here every worker is independent, pulls
its next trial the moment the last one ends, and needs nothing but the storage; Hydra still
launches the workers (so SLURM, Ray and joblib come from the launchers we ship) and composes every
trial's config. The stale ``hydra-optuna-sweeper`` plugin pins Optuna 2.

A killed worker: its trial stays RUNNING only until another worker (or the rerun of the command)
sees it is dead: at once on the same machine (its process id is gone), after ``tune.grace_period``
seconds without a heartbeat elsewhere (Optuna's heartbeats on SQL storages, ours on the journal).
It is then marked failed and queued again with the same parameters (``RetryFailedTrialCallback``'s
successor in Optuna 5, up to ``tune.max_retry`` times).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf, open_dict

from warehouse_marl.envs.arguments import did_you_mean
from warehouse_marl.reporting.runs import TRIAL_FILE
from warehouse_marl.reporting.tuning import RERUN_SUFFIX, Candidate, rerun_candidates, winner
from warehouse_marl.training.config import register_schemas, to_settings

CONFIG_MODULE = "warehouse_marl.conf"
HOST = socket.gethostname()
EXPORT_MARK = "# Exported by warehouse-marl-tune"
PARAM_TYPES = ("float", "int", "categorical")
PRUNERS = ("median", "hyperband", "none")
SEARCH_KEYS = {"name", "trials", "metric", "direction", "overrides", "params", "pruner", "sampler", "rerun",
               "export_name"}

register_schemas()


class TuneError(Exception):
    """Input a search cannot start from; the message names the problem and the valid choices."""


class TrialTakenOver(Exception):
    """A running trial that another worker failed (its heartbeat looked stale) and queued again."""


# ---------------------------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class Param:
    """One searched key: a config key (``algo.lr``) or a config group (``algo``, whose choices are options)."""

    key: str
    type: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple = ()
    when: tuple[tuple[str, tuple], ...] = ()  # (earlier key, values it must take) pairs

    def applies(self, chosen: dict[str, Any]) -> bool:
        return all(key in chosen and chosen[key] in values for key, values in self.when)

    def bounds(self) -> list:
        """The values that check the key at start: both ends of a range, every choice."""
        return list(self.choices) if self.type == "categorical" else [self.low, self.high]


@dataclass(frozen=True)
class Search:
    name: str
    trials: int
    metric: str
    direction: str
    overrides: tuple[str, ...]
    params: tuple[Param, ...]
    pruner: dict
    sampler: dict
    rerun: dict
    export_name: str

    def fingerprint(self) -> str:
        """What makes two searches the same study: the starting overrides, the space, the objective."""
        return json.dumps({"overrides": list(self.overrides), "params": [asdict(p) for p in self.params],
                           "metric": self.metric, "direction": self.direction}, sort_keys=True, default=str)


@dataclass(frozen=True)
class TuneSettings:
    workers: int = 1
    worker: int = 0
    dir: str = "studies/search"
    storage: str | None = None
    heartbeat_interval: int = 30
    grace_period: int = 120
    max_retry: int = 2
    poll_interval: float = 10
    export_dir: str | None = None

    @property
    def tuning_dir(self) -> Path:
        return Path(self.dir) / "tuning"


def parse_tune(node: DictConfig) -> TuneSettings:
    values = OmegaConf.to_container(node, resolve=True)
    unknown = sorted(set(values) - set(TuneSettings.__dataclass_fields__))
    if unknown:
        raise TuneError(f"unknown key tune.{unknown[0]}.{did_you_mean(unknown[0], TuneSettings.__dataclass_fields__, prefix='tune.')}"
                        f" Valid keys: {sorted(TuneSettings.__dataclass_fields__)}")
    settings = TuneSettings(**values)
    for key in ("workers", "heartbeat_interval", "grace_period"):
        if int(getattr(settings, key)) < 1:
            raise TuneError(f"tune.{key} must be >= 1, got {getattr(settings, key)}")
    if settings.grace_period <= settings.heartbeat_interval:
        raise TuneError(f"tune.grace_period ({settings.grace_period} s) must exceed tune.heartbeat_interval "
                        f"({settings.heartbeat_interval} s), or every live trial would look dead")
    return settings


def parse_search(node: DictConfig) -> Search:
    """The search of ``conf/search/NAME.yaml`` with every structural check (types, ranges, conditions);
    whether its keys exist is checked against the composed training config by :func:`check_search`."""
    values = OmegaConf.to_container(node, resolve=True)
    unknown = sorted(set(values) - SEARCH_KEYS)
    if unknown:
        raise TuneError(f"unknown key search.{unknown[0]}.{did_you_mean(unknown[0], SEARCH_KEYS, prefix='search.')} "
                        f"Valid keys: {sorted(SEARCH_KEYS)}")
    name = str(values.get("name") or "")
    if not name or any(ch in name for ch in "/\\: "):
        raise TuneError(f"search.name must be a non-empty name without '/', ':' or spaces, got {name!r}")
    trials = int(values.get("trials", 0))
    if trials < 1:
        raise TuneError(f"search.trials must be >= 1, got {trials}")
    direction = str(values.get("direction", "maximize"))
    if direction not in ("maximize", "minimize"):
        raise TuneError(f"search.direction={direction!r}; valid choices: ['maximize', 'minimize']")
    overrides = [str(o) for o in values.get("overrides") or []]
    for override in overrides:
        if "=" not in override or override.startswith(("~", "+", "-")) or "," in override.split("=", 1)[0]:
            raise TuneError(f"search.overrides: {override!r} is not a key=value override (sweeps, '+', '~' and "
                            "flags are not allowed: every trial is one run)")
    params: list[Param] = []
    raw_params = values.get("params") or {}
    if not raw_params:
        raise TuneError("search.params is empty: name at least one key to search")
    for key, spec in raw_params.items():
        params.append(_parse_param(key, spec, params))
    pruner = {"name": "median", "startup_trials": 5, "warmup_frames": 0, "min_frames": None, "reduction_factor": 3,
              **(values.get("pruner") or {})}
    if pruner["name"] not in PRUNERS:
        raise TuneError(f"search.pruner.name={pruner['name']!r}; valid choices: {list(PRUNERS)}")
    if int(pruner["reduction_factor"]) < 2 or (pruner["min_frames"] is not None and int(pruner["min_frames"]) < 1):
        raise TuneError(f"search.pruner needs reduction_factor >= 2 and min_frames >= 1 (or null: the evaluation "
                        f"interval), got reduction_factor={pruner['reduction_factor']} min_frames={pruner['min_frames']}")
    sampler = {"seed": 0, "startup_trials": 10, **(values.get("sampler") or {})}
    rerun = {"top_k": 3, "seeds": [100, 101, 102], "frames": None, "baseline": True, **(values.get("rerun") or {})}
    if int(rerun["top_k"]) < 1 or not rerun["seeds"] or len(set(rerun["seeds"])) != len(rerun["seeds"]):
        raise TuneError(f"search.rerun needs top_k >= 1 and distinct seeds, got top_k={rerun['top_k']} "
                        f"seeds={rerun['seeds']}")
    return Search(name, trials, str(values.get("metric", "eval/team_return")), direction, tuple(overrides),
                  tuple(params), pruner, sampler, rerun, str(values.get("export_name") or f"tuned_{name}"))


def _parse_param(key: str, spec: Any, earlier: list[Param]) -> Param:
    where = f"search.params.{key}"
    if not isinstance(spec, dict):
        raise TuneError(f"{where} must be a mapping such as {{type: float, low: 1e-4, high: 1e-2, log: true}}")
    kind = spec.get("type")
    if kind not in PARAM_TYPES:
        raise TuneError(f"{where}.type={kind!r}; valid choices: {list(PARAM_TYPES)}")
    allowed = {"type", "when", *({"choices"} if kind == "categorical" else {"low", "high", "log", "step"})}
    extra = sorted(set(spec) - allowed)
    if extra:
        raise TuneError(f"{where}: unknown field {extra[0]!r} for type {kind}; valid fields: {sorted(allowed)}")
    when = []
    for other, wanted in (spec.get("when") or {}).items():
        source = next((p for p in earlier if p.key == other), None)
        if source is None:
            raise TuneError(f"{where}.when names {other!r}, which is not a parameter listed before {key!r}")
        wanted = tuple(wanted) if isinstance(wanted, list) else (wanted,)
        if source.type == "categorical" and not set(wanted) <= set(source.choices):
            raise TuneError(f"{where}.when: {other} takes {list(source.choices)}, not {list(wanted)}")
        when.append((other, wanted))
    if kind == "categorical":
        choices = spec.get("choices") or []
        if not choices:
            raise TuneError(f"{where}: an empty list of choices")
        labels = tuple(_choice(c) for c in choices)
        if len(set(labels)) != len(labels):
            raise TuneError(f"{where}: repeated choices {list(choices)}")
        return Param(key, kind, choices=labels, when=tuple(when))
    try:
        low, high = float(spec["low"]), float(spec["high"])
    except KeyError as missing:
        raise TuneError(f"{where}: {missing.args[0]} is missing (a {kind} range needs low and high)") from None
    except (TypeError, ValueError):
        raise TuneError(f"{where}: low and high must be numbers, got {spec.get('low')!r}, {spec.get('high')!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
        raise TuneError(f"{where}: the range [{spec['low']}, {spec['high']}] is empty (low must be below high; "
                        "to fix a value put it in search.overrides)")
    log = bool(spec.get("log", False))
    if log and low <= 0:
        raise TuneError(f"{where}: a log range needs low > 0, got {spec['low']}")
    if kind == "int" and (low != int(low) or high != int(high)):
        raise TuneError(f"{where}: an int range needs whole bounds, got [{spec['low']}, {spec['high']}]")
    step = spec.get("step")
    if step is not None and (float(step) <= 0 or log):
        raise TuneError(f"{where}: step must be > 0 and cannot go with log=true, got step={step}")
    if kind == "int":
        return Param(key, kind, int(low), int(high), log, None if step is None else int(step), when=tuple(when))
    return Param(key, kind, low, high, log, None if step is None else float(step), when=tuple(when))


def _choice(value: Any) -> Any:
    """A categorical choice as Optuna stores it: a scalar as it is, a list or mapping as its override text."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return _override_text(value)


def _override_text(value: Any) -> str:
    """``value`` as the right-hand side of a Hydra override (``1e-05``, ``true``, ``[64,64]``, ``null``)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_override_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{_override_text(v)}" for k, v in value.items()) + "}"
    return repr(value) if isinstance(value, float) else str(value)


# ---------------------------------------------------------------------------------------------- composing
@contextlib.contextmanager
def config_module() -> Iterator[None]:
    """Hydra's compose API over the training app's configs: the running app's (a worker job's) or a new one."""
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        yield
    else:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            yield


def compose_run(overrides: Sequence[str]) -> DictConfig:
    """The training app's config for ``overrides``, with its ``hydra`` node (runtime choices included)."""
    from hydra import compose

    with config_module():
        return compose(config_name="config", overrides=list(overrides), return_hydra_config=True)


def settings_of(full: DictConfig):
    """The run's :class:`~warehouse_marl.training.settings.TrainConfig` from a composed config: resolved
    with the run's own Hydra runtime (its group choices), then the caller's runtime put back (a worker
    job's launcher decides its threads)."""
    from hydra.core.hydra_config import HydraConfig

    cfg = full.copy()
    with open_dict(cfg):
        del cfg["hydra"]
    previous = HydraConfig.instance().cfg
    HydraConfig.instance().set_config(full)
    try:
        return to_settings(cfg)
    finally:
        HydraConfig.instance().cfg = previous


def group_options(group: str) -> list[str]:
    from hydra.core.global_hydra import GlobalHydra

    with config_module():
        return sorted(GlobalHydra.instance().config_loader().get_group_options(group))


def check_search(search: Search) -> set[str]:
    """Compose the training config as every trial will: refuse a key that does not exist (naming the
    valid keys and the closest), a group option that does not exist, and a bound or choice the run's
    checks refuse, and a Hyperband rung at or past the trials' budget. Returns the config groups among the
    overrides' and parameters' keys."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        base = compose_run([*search.overrides, "run_dir=."])
    except (HydraException, OmegaConfBaseException) as error:
        raise TuneError(f"search.overrides {list(search.overrides)} do not compose: {_first_line(error)}") from None
    min_frames = search.pruner["min_frames"] or base.train.eval_interval
    if search.pruner["name"] == "hyperband" and int(min_frames) >= int(base.train.total_frames):
        raise TuneError(f"search.pruner.min_frames={min_frames} (null: train.eval_interval) must be below the "
                        f"trials' train.total_frames={base.train.total_frames}, or Hyperband has no rung to prune at")
    groups = set(base.hydra.runtime.choices)
    for param in search.params:
        context = [f"{key}={_override_text(values[0])}" for key, values in param.when]
        try:
            config = compose_run([*search.overrides, *context, "run_dir=."]) if context else base
        except (HydraException, OmegaConfBaseException) as error:
            raise TuneError(f"search.params.{param.key}.when {context}: {_first_line(error)}") from None
        if param.key in groups:
            if param.type != "categorical":
                raise TuneError(f"search.params.{param.key}: {param.key} is a config group: search it as "
                                f"categorical choices among {group_options(param.key)}")
            missing = [c for c in param.choices if str(c) not in group_options(param.key)]
            if missing:
                raise TuneError(f"search.params.{param.key}: no option {missing[0]!r} in the group {param.key}; "
                                f"valid choices: {group_options(param.key)}")
        else:
            _check_key_exists(param.key, config, where=f"search.params.{param.key}")
        for value in param.bounds():
            overrides = [*search.overrides, *context, f"{param.key}={_override_text(value)}", "run_dir=."]
            try:
                settings_of(compose_run(overrides))
            except (HydraException, OmegaConfBaseException, ValueError) as error:
                raise TuneError(f"search.params.{param.key}={_override_text(value)} is refused by the training "
                                f"config: {_first_line(error)}") from None
    return groups


def _check_key_exists(key: str, config: DictConfig, where: str) -> None:
    node, parts = config, key.split(".")
    for depth, part in enumerate(parts):
        if not isinstance(node, DictConfig) or part not in node:
            parent = ".".join(parts[:depth])
            valid = sorted(k for k in node.keys() if k != "hydra") if isinstance(node, DictConfig) else []
            hint = did_you_mean(part, valid, prefix=f"{parent}." if parent else "")
            raise TuneError(f"{where}: the training config has no key '{key}'.{hint} Valid keys of "
                            f"'{parent or '<root>'}': {valid}")
        node = node[part]


def _first_line(error: BaseException) -> str:
    text = str(error).strip() or type(error).__name__
    cause = str(error.__cause__ or "").strip()
    return (text + (f": {cause.splitlines()[0]}" if cause and cause not in text else "")).splitlines()[0]


# ---------------------------------------------------------------------------------------------- storage
def storage_url(tune: TuneSettings, search: Search) -> str:
    if tune.storage:
        return str(tune.storage)
    return f"sqlite:///{(tune.tuning_dir / f'{search.name}.db').resolve()}"


def open_storage(url: str, tune: TuneSettings):
    """Optuna storage for ``url`` (an SQLAlchemy URL, or ``journal:PATH``), with heartbeats and the retry
    of a dead worker's trial. A URL that cannot be opened raises TuneError naming it and why."""
    import warnings

    import optuna
    from optuna.storages import RetryHeartbeatStaleTrialCallback

    # heartbeats and their retry callback are marked experimental since Optuna 2.8; they are what we use
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    if url.startswith("journal:"):
        path = Path(url[len("journal:"):])
        if not path.parent.is_dir():
            raise TuneError(f"tune.storage={url!r} cannot be opened: no directory {path.parent}")
        from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock

        try:
            return optuna.storages.JournalStorage(JournalFileBackend(str(path), lock_obj=JournalFileOpenLock(str(path))))
        except Exception as error:
            raise TuneError(f"tune.storage={url!r} cannot be opened: {_first_line(error)}") from None
    if "://" not in url:
        raise TuneError(f"tune.storage={url!r} is not a storage URL: give an SQLAlchemy URL (sqlite:///PATH, "
                        "postgresql://USER@HOST/DB, mysql://...) or journal:PATH")
    if url.startswith("sqlite:///") and tune.storage is None:
        Path(url[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    for attempt in range(6):
        try:
            return optuna.storages.RDBStorage(
                url, heartbeat_interval=tune.heartbeat_interval, grace_period=tune.grace_period,
                heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=tune.max_retry),
                engine_kwargs={"connect_args": {"timeout": 60}} if url.startswith("sqlite") else None)
        except Exception as error:  # SQLAlchemy's ArgumentError, OperationalError, a driver not installed, ...
            text = str(error)
            # workers started together race to create a new database's tables: the loser tries again
            if attempt < 5 and ("already exists" in text or "locked" in text):
                time.sleep(0.5 * (attempt + 1))
                continue
            raise TuneError(f"tune.storage={_hide_password(url)!r} cannot be opened: {_first_line(error)}") from None
    raise AssertionError("unreachable")


def _hide_password(url: str) -> str:
    head, at, tail = url.rpartition("@")
    if not at or "://" not in head:
        return url
    scheme, _, credentials = head.partition("://")
    return f"{scheme}://{credentials.split(':')[0]}:***@{tail}" if ":" in credentials else url


def make_pruner(search: Search, eval_interval: int, total_frames: int | None = None):
    """Median or Hyperband pruning on the trial's greedy evaluations; steps are frames.

    Hyperband's largest resource is the trials' ``total_frames`` where known: left to Optuna's "auto"
    it is only set once a trial has completed, and until then Hyperband records no rung values, so the
    trials running before the first completion (every worker's first) would be compared with nothing."""
    import optuna

    spec = search.pruner
    if spec["name"] == "none":
        return optuna.pruners.NopPruner()
    if spec["name"] == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=int(spec["startup_trials"]),
                                           n_warmup_steps=int(spec["warmup_frames"]))
    return optuna.pruners.HyperbandPruner(min_resource=int(spec["min_frames"] or eval_interval),
                                          max_resource="auto" if total_frames is None else int(total_frames),
                                          reduction_factor=int(spec["reduction_factor"]))


def open_study(search: Search, storage, eval_interval: int, worker: int, name: str | None = None,
               total_frames: int | None = None):
    """Create or load the study; refuse one of that name made for another search (space, overrides,
    objective), naming the differences."""
    import optuna

    sampler = optuna.samplers.TPESampler(seed=int(search.sampler["seed"]) + worker,
                                         n_startup_trials=int(search.sampler["startup_trials"]))
    study = optuna.create_study(storage=storage, study_name=name or search.name, direction=search.direction,
                                sampler=sampler, pruner=make_pruner(search, eval_interval, total_frames),
                                load_if_exists=True)
    recorded = study.user_attrs.get("search")
    mine = search.fingerprint()
    if recorded is None:
        if study.get_trials(deepcopy=False) and name is None:
            raise TuneError(f"a study named {search.name!r} already exists in the storage, made without a recorded "
                            "search space: choose another search.name or another tune.storage")
        study.set_user_attr("search", mine)
    elif recorded != mine:
        raise TuneError(f"the study {study.study_name!r} exists in the storage with another search: "
                        f"{_difference(json.loads(recorded), json.loads(mine))}. Choose another search.name (or "
                        "tune.storage), or put the search back as it was to continue it")
    return study


def _difference(old: dict, new: dict) -> str:
    changes = []
    for key in ("overrides", "metric", "direction"):
        if old.get(key) != new.get(key):
            changes.append(f"{key} was {old.get(key)}, now {new.get(key)}")
    old_params = {p["key"]: p for p in old.get("params", [])}
    new_params = {p["key"]: p for p in new.get("params", [])}
    for key in sorted(set(old_params) | set(new_params)):
        if old_params.get(key) != new_params.get(key):
            changes.append(f"params.{key} was {_describe(old_params.get(key))}, now {_describe(new_params.get(key))}")
    return "; ".join(changes) or "the recorded search differs"


def _describe(param: dict | None) -> str:
    if param is None:
        return "absent"
    if param["type"] == "categorical":
        return f"categorical {param['choices']}"
    return f"{param['type']} [{param['low']}, {param['high']}]" + (" log" if param["log"] else "")


# ---------------------------------------------------------------------------------------------- dead workers
def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover_dead_trials(study, tune: TuneSettings) -> list[int]:
    """Fail the RUNNING trials whose worker is gone and queue each again (up to ``tune.max_retry``):
    a worker on this machine whose process no longer exists, or (journal storage, which has no Optuna
    heartbeat) one whose last heartbeat is older than ``tune.grace_period``. SQL storages' heartbeats
    are Optuna's (``fail_stale_trials``, also run here). Returns the numbers of the trials failed."""
    import optuna
    from optuna.storages import RetryHeartbeatStaleTrialCallback
    from optuna.trial import TrialState

    if isinstance(study._storage, optuna.storages.RDBStorage):
        optuna.storages.fail_stale_trials(study)
    journal = isinstance(study._storage, optuna.storages.JournalStorage)
    failed = []
    now = time.time()
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        attrs = trial.user_attrs
        # a retried trial starts with a copy of the dead one's user attributes (Optuna's retry callback):
        # its worker, pid and heartbeat are someone else's until a live worker claims it for this number
        claimed = attrs.get("worker_trial") == trial.number
        dead_here = (claimed and attrs.get("worker_host") == HOST and attrs.get("worker_pid")
                     and not _alive(int(attrs["worker_pid"])))
        started = trial.datetime_start.timestamp() if trial.datetime_start else now
        beat = float(attrs.get("heartbeat", started)) if claimed else started
        silent = journal and now - beat > tune.grace_period
        if not (dead_here or silent):
            continue
        try:
            study.tell(trial.number, state=TrialState.FAIL, skip_if_finished=True)
        except Exception:  # another worker failed it first
            continue
        frozen = study.get_trials(deepcopy=False)[trial.number]
        RetryHeartbeatStaleTrialCallback(max_retry=tune.max_retry)(study, frozen)
        run_dir = attrs.get("run_dir")
        if run_dir and (Path(run_dir) / TRIAL_FILE).is_file():
            _write_trial_file(Path(run_dir), {**json.loads((Path(run_dir) / TRIAL_FILE).read_text()),
                                              "state": "failed", "reason": "its worker died"})
        failed.append(trial.number)
        print(f"warehouse-marl-tune: trial {trial.number} of {study.study_name} was left RUNNING by a dead worker "
              f"(pid {attrs.get('worker_pid')} on {attrs.get('worker_host')}): failed, queued again", file=sys.stderr)
    return failed


@contextlib.contextmanager
def journal_heartbeat(trial, tune: TuneSettings) -> Iterator[None]:
    """A heartbeat thread for a journal storage's trial (Optuna's heartbeats need an SQL storage)."""
    import optuna

    if not isinstance(trial.study._storage, optuna.storages.JournalStorage):
        yield
        return
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(tune.heartbeat_interval):
            trial.set_user_attr("heartbeat", time.time())

    trial.set_user_attr("heartbeat", time.time())
    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def _write_trial_file(run_dir: Path, record: dict) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    temporary = run_dir / f".{TRIAL_FILE}.tmp"
    temporary.write_text(json.dumps(record, indent=1, default=str) + "\n")
    temporary.replace(run_dir / TRIAL_FILE)


def _claim(trial, run_dir: Path) -> None:
    """Mark ``trial`` as this process's. ``worker_trial`` goes last: the claim counts once host, pid and a
    first heartbeat of its own are set (a retry's copies of the dead trial's are ignored until then)."""
    trial.set_user_attr("worker_host", HOST)
    trial.set_user_attr("worker_pid", os.getpid())
    trial.set_user_attr("run_dir", str(run_dir.resolve()))
    trial.set_user_attr("heartbeat", time.time())
    trial.set_user_attr("worker_trial", trial.number)


# ---------------------------------------------------------------------------------------------- training
def train_run(overrides: Sequence[str], run_dir: Path, on_evaluation: Callable | None = None,
              resume: bool = False) -> dict[str, float]:
    """Train one run of the training app's config with ``overrides`` in ``run_dir`` (``resume``: the
    run of ``resume=auto``: a finished one is read back, an interrupted one continues)."""
    from warehouse_marl.training import Trainer
    from warehouse_marl.training.resume import resolve_auto_resume

    extra = [f"run_dir={run_dir}"] + (["resume=auto"] if resume else [])
    settings = settings_of(compose_run([*overrides, *extra]))
    finished = resolve_auto_resume(settings)
    if finished is not None:
        return _final_row(run_dir)
    return Trainer(settings, on_evaluation=on_evaluation).run()


def _final_row(run_dir: Path) -> dict[str, float]:
    from warehouse_marl.training.metrics import read_metrics

    table = read_metrics(Path(run_dir) / "metrics.csv")
    evaluated = table.dropna(subset=["eval/team_return"])
    return {k: float(v) for k, v in evaluated.iloc[-1].items() if isinstance(v, (int, float)) and not math.isnan(v)}


def trial_overrides(trial, search: Search) -> list[str]:
    """Sample the trial's parameters (define-by-run: a conditional one only where its condition holds)."""
    chosen: dict[str, Any] = {}
    for param in search.params:
        if not param.applies(chosen):
            continue
        if param.type == "float":
            chosen[param.key] = trial.suggest_float(param.key, param.low, param.high, log=param.log, step=param.step)
        elif param.type == "int":
            chosen[param.key] = trial.suggest_int(param.key, int(param.low), int(param.high), log=param.log,
                                                  step=int(param.step or 1))
        else:
            chosen[param.key] = trial.suggest_categorical(param.key, list(param.choices))
    return [f"{key}={_override_text(value)}" for key, value in chosen.items()]


def params_overrides(params: dict) -> list[str]:
    return [f"{key}={_override_text(value)}" for key, value in params.items()]


# ---------------------------------------------------------------------------------------------- the worker
@dataclass
class Worker:
    search: Search
    tune: TuneSettings
    groups: set[str] = field(default_factory=set)
    consecutive_failures: int = 0
    _taken_over: str = ""  # why the last trial stopped, when another worker failed it while it ran

    def __post_init__(self) -> None:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.url = storage_url(self.tune, self.search)
        self.storage = open_storage(self.url, self.tune)
        base = compose_run([*self.search.overrides, "run_dir=."])
        self.eval_interval = int(base.train.eval_interval)
        self.study = open_study(self.search, self.storage, self.eval_interval, self.tune.worker,
                                total_frames=int(base.train.total_frames))
        self.rerun_study = open_study(self.search, self.storage, self.eval_interval, self.tune.worker,
                                      name=self.search.name + RERUN_SUFFIX)

    # ---- the search
    def finished_and_running(self, study) -> tuple[int, int]:
        from optuna.trial import TrialState

        trials = study.get_trials(deepcopy=False)
        done = sum(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in trials)
        return done, sum(t.state == TrialState.RUNNING for t in trials)

    def search_objective(self, trial) -> float:
        """Train the trial; any error counts towards the worker's three failures in a row."""
        import optuna

        try:
            value = self._train_trial(trial)
        except optuna.TrialPruned:
            self.consecutive_failures = 0
            raise
        except TrialTakenOver as error:  # not this worker's failure: the trial runs again elsewhere
            self._taken_over = str(error)
            raise
        except BaseException:
            self.consecutive_failures += 1
            raise
        self.consecutive_failures = 0
        return value

    def _train_trial(self, trial) -> float:
        import optuna

        run_dir = self.tune.tuning_dir / "trials" / f"{trial.number:04d}"
        overrides = trial_overrides(trial, self.search)
        _claim(trial, run_dir)
        frozen = self.study.get_trials(deepcopy=False)[trial.number]
        record = {"role": "trial", "study": self.search.name, "number": trial.number, "state": "running",
                  "params": dict(trial.params), "overrides": overrides, "host": HOST, "pid": os.getpid(),
                  "retry_of": frozen.system_attrs.get("failed_trial")}
        _write_trial_file(run_dir, record)

        def on_evaluation(frames: int, evaluation: dict[str, float]) -> None:
            value = evaluation.get(self.search.metric)
            if value is None:
                return
            try:
                trial.report(float(value), frames)
            except optuna.exceptions.UpdateFinishedTrialError:
                # another worker failed this trial (its heartbeat looked stale) and queued it again:
                # stop here rather than train on for a trial that no longer counts
                _write_trial_file(run_dir, {**record, "state": "failed", "frames": frames,
                                            "reason": "failed by another worker while it ran; queued again"})
                raise TrialTakenOver(f"trial {trial.number} was failed by another worker at {frames} frames") from None
            if trial.should_prune():
                _write_trial_file(run_dir, {**record, "state": "pruned", "frames": frames, "value": value})
                raise optuna.TrialPruned(f"pruned at {frames} frames ({self.search.metric} {value:.3f})")

        try:
            with journal_heartbeat(trial, self.tune):
                final = train_run([*self.search.overrides, *overrides], run_dir, on_evaluation)
        except optuna.TrialPruned:
            raise
        except BaseException as error:
            _write_trial_file(run_dir, {**record, "state": "failed", "reason": _first_line(error)})
            raise
        if self.search.metric not in final:
            raise TuneError(f"search.metric={self.search.metric!r} is not in the run's final evaluation; "
                            f"valid choices: {sorted(k for k in final if k.startswith('eval'))}")
        value = float(final[self.search.metric])
        _write_trial_file(run_dir, {**record, "state": "complete", "value": value})
        return value

    def run_search(self) -> None:
        while True:
            recover_dead_trials(self.study, self.tune)
            done, running = self.finished_and_running(self.study)
            if done + running >= self.search.trials:
                break
            try:
                self.study.optimize(self.search_objective, n_trials=1, catch=(Exception,))
            except ValueError as error:  # Optuna cannot tell a trial that another worker already finished
                if not self._taken_over:
                    raise
                print(f"warehouse-marl-tune: {error} {self._taken_over}; going on", file=sys.stderr)
            self._taken_over = ""
            if self.consecutive_failures >= 3:
                raise TuneError(f"three trials in a row failed in this worker (see the errors above and "
                                f"{self.tune.tuning_dir / 'trials'}): stopping")
        self.wait_for_running(self.study)

    def wait_for_running(self, study) -> None:
        """Wait until no trial of ``study`` runs (other workers finishing theirs; dead ones are failed)."""
        while True:
            recover_dead_trials(study, self.tune)
            done, running = self.finished_and_running(study)
            if not running:
                return
            time.sleep(self.tune.poll_interval)

    # ---- the re-runs
    def candidates(self) -> list[int]:
        from optuna.trial import TrialState

        complete = [t for t in self.study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
        reverse = self.search.direction == "maximize"
        best = sorted(complete, key=lambda t: (t.value, -t.number), reverse=reverse)[:int(self.search.rerun["top_k"])]
        return [t.number for t in best] + ([-1] if self.search.rerun["baseline"] else [])

    def rerun_objective(self, trial) -> float:
        import optuna

        frozen = self.rerun_study.get_trials(deepcopy=False)[trial.number]
        if not frozen.params and "fixed_params" not in frozen.system_attrs:
            trial.set_user_attr("unused", "asked while another worker took the last queued re-run")
            raise optuna.TrialPruned("no re-run left")
        number = trial.suggest_int("candidate", -1, 10**9)
        seed = trial.suggest_int("seed", 0, 2**31 - 1)
        params = {} if number < 0 else self.study.get_trials(deepcopy=False)[number].params
        run_dir = self.tune.tuning_dir / "reruns" / (f"trial_{number:04d}" if number >= 0 else "defaults") / f"seed_{seed}"
        _claim(trial, run_dir)
        frames = self.search.rerun["frames"]
        overrides = [*self.search.overrides, *params_overrides(params), f"seed={seed}",
                     *([f"train.total_frames={int(frames)}"] if frames else [])]
        _write_trial_file(run_dir, {"role": "rerun", "study": self.search.name, "candidate": number, "seed": seed,
                                    "state": "running", "params": params, "overrides": overrides})
        with journal_heartbeat(trial, self.tune):
            final = train_run(overrides, run_dir, resume=True)
        value = float(final[self.search.metric])
        _write_trial_file(run_dir, {"role": "rerun", "study": self.search.name, "candidate": number, "seed": seed,
                                    "state": "complete", "value": value, "params": params, "overrides": overrides})
        return value

    def run_reruns(self) -> None:
        from optuna.trial import TrialState

        for number in self.candidates():
            for seed in self.search.rerun["seeds"]:
                self.rerun_study.enqueue_trial({"candidate": number, "seed": int(seed)}, skip_if_exists=True)
        while True:
            recover_dead_trials(self.rerun_study, self.tune)
            if not self.rerun_study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
                break
            self.rerun_study.optimize(self.rerun_objective, n_trials=1, catch=(Exception,))
        self.wait_for_running(self.rerun_study)

    # ---- the result
    def summarise(self) -> dict:
        wanted = set(self.candidates())
        table = [c for c in rerun_candidates(self.study, self.rerun_study) if c.number in wanted]
        best = winner(table)
        summary = {"study": self.search.name, "storage": self.url, "trials": self.finished_and_running(self.study)[0],
                   "metric": self.search.metric, "rerun": self.search.rerun,
                   "candidates": [_candidate_record(c) for c in table],
                   "winner": None if best is None else best.number}
        if best is not None:
            path = export_experiment(self.search, best, self.groups, self.tune)
            summary["experiment"] = str(path)
        _atomic_write(self.tune.tuning_dir / "summary.json", json.dumps(summary, indent=1, default=str) + "\n")
        return summary


def _candidate_record(candidate: Candidate) -> dict:
    interval = candidate.interval
    return {"label": candidate.label, "number": candidate.number, "search_value": candidate.search_value,
            "params": candidate.params, "returns": candidate.returns,
            "mean": None if interval is None else interval.mean,
            "ci95": None if interval is None else [interval.low, interval.high]}


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text)
    temporary.replace(path)


# ---------------------------------------------------------------------------------------------- export
def export_dir(tune: TuneSettings) -> Path:
    if tune.export_dir:
        return Path(tune.export_dir)
    from importlib import resources

    return Path(str(resources.files(CONFIG_MODULE))) / "experiment"


def experiment_yaml(search: Search, best: Candidate, groups: set[str]) -> str:
    """The winner as an experiment file: the search's overrides and the winner's parameters, with the
    re-run's budget; a group choice becomes ``override /group: option`` (``experiment=X``: extends X)."""
    import yaml
    from hydra.core.override_parser.overrides_parser import OverridesParser

    overrides = [*search.overrides, *params_overrides(best.params)]
    if search.rerun["frames"]:
        overrides.append(f"train.total_frames={int(search.rerun['frames'])}")
    defaults, keys = [], OmegaConf.create({})
    parser = OverridesParser.create()
    for override in overrides:
        key, value = override.split("=", 1)
        if key == "experiment":
            defaults.insert(0, value)
        elif key in groups:
            defaults.append({f"override /{key}": value})
        else:  # the value as Hydra reads it from the command line (1e-05 a float, [64,64] a list)
            OmegaConf.update(keys, key, parser.parse_override(override).value(), force_add=True)
    interval = best.interval
    header = ["# @package _global_", EXPORT_MARK + f" from the study {search.name} (trial {best.number}): re-run on seeds "
              f"{sorted(best.returns)} at {search.rerun['frames'] or 'the search budget in'} frames, mean "
              f"{search.metric} {interval.describe()} (95 % Student-t interval).",
              "# Rerunning the search rewrites this file; rename it to keep it as it is."]
    body = {"defaults": [*defaults, "_self_"], **OmegaConf.to_container(keys)}
    return "\n".join(header) + "\n" + yaml.safe_dump(body, sort_keys=False, default_flow_style=None)


def export_experiment(search: Search, best: Candidate, groups: set[str], tune: TuneSettings) -> Path:
    """Write the winner as ``<export dir>/<search.export_name>.yaml``; never over a file this command did not write."""
    path = export_dir(tune) / f"{search.export_name}.yaml"
    if path.exists() and not any(line.startswith(EXPORT_MARK) for line in path.read_text().splitlines()[:3]):
        raise TuneError(f"{path} exists and was not written by warehouse-marl-tune: it is left as it is. Set "
                        "search.export_name (or tune.export_dir) to export the winner elsewhere")
    _atomic_write(path, experiment_yaml(search, best, groups))
    return path


# ---------------------------------------------------------------------------------------------- the app
def tune_worker(cfg: DictConfig) -> dict:
    """One worker of the search ``cfg.search`` (the tune app's composed config): check the search, take
    trials until the study has its count, then the re-runs, then the summary and the export."""
    tune = parse_tune(cfg.tune)
    search = parse_search(cfg.search)
    groups = check_search(search)
    worker = Worker(search, tune, groups)
    worker.run_search()
    worker.run_reruns()
    summary = worker.summarise()
    _print_summary(summary)
    return summary


def _print_summary(summary: dict) -> None:
    print(f"warehouse-marl-tune: {summary['study']}: {summary['trials']} trials finished; re-runs "
          f"({summary['metric']}, mean [95% CI] over seeds):")
    for c in summary["candidates"]:
        interval = "—" if c["mean"] is None else f"{c['mean']:.2f} [{c['ci95'][0]:.2f}, {c['ci95'][1]:.2f}]"
        mark = "  <- winner" if c["number"] == summary["winner"] else ""
        print(f"  {c['label']}: {interval}{mark}")
    if summary.get("experiment"):
        print(f"warehouse-marl-tune: the winner is the experiment {summary['experiment']}")


@hydra.main(version_base="1.3", config_path=f"pkg://{CONFIG_MODULE}", config_name="tune")
def run(cfg: DictConfig) -> None:
    try:
        tune_worker(cfg)
    except TuneError as error:
        raise SystemExit(f"warehouse-marl-tune: {error}") from None


def search_names() -> list[str]:
    """The searches shipped in ``conf/search/``."""
    from importlib import resources

    folder = resources.files(CONFIG_MODULE) / "search"
    return sorted(entry.name[:-5] for entry in folder.iterdir() if entry.name.endswith(".yaml"))


def main() -> None:
    """The console script: a search must be named (Hydra's own message for the missing group is an
    interpolation error of the directory it names), then Hydra runs the workers."""
    arguments = sys.argv[1:]
    asking = any(a in ("--help", "-h", "--hydra-help") or a.startswith("--info") for a in arguments)
    if not asking and not any(a.lstrip("+").startswith("search=") for a in arguments):
        raise SystemExit(f"warehouse-marl-tune: name a search: search=NAME, one of {search_names()} "
                         "(conf/search/NAME.yaml); see docs/tuning.md")
    run()


if __name__ == "__main__":
    main()
