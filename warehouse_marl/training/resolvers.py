"""Every OmegaConf resolver that the configs in ``conf/`` use, registered in one place.

:func:`register_resolvers` is called by :func:`warehouse_marl.training.config.register_schemas`,
so an app, a test or a notebook that registers the schemas can compose and resolve every shipped
config. The resolvers, by the name a YAML file calls them:

- ``choice``: the option chosen for a config group (:func:`group_choice`);
- ``protocol_episode_steps``: RWARE episode length of a study protocol (``paper`` 100, ``standard`` 500);
- ``fraction``: a log / evaluation / checkpoint interval from a budget (:func:`fraction`);
- ``budget_name``: a study directory's budget part (:func:`budget_name`);
- ``study_budget``: a run's frames in a study with budgets by env and by algorithm (:func:`study_budget`);
- ``budget_scale_name``: such a study directory's budget part (:func:`budget_scale_name`);
- ``job_dir``: a sweep job's directory name (:func:`job_dir_name`);
- ``output_dir``: the run's directory (:func:`output_dir`).
"""

from __future__ import annotations

import hashlib
import re

from omegaconf import OmegaConf

from warehouse_marl.training.settings import protocol_episode_steps

MAX_JOB_DIR = 120  # characters of a sweep job's directory name


def group_choice(group: str, default: str | None = None) -> str | None:
    """The option chosen for config group ``group`` (``hydra.runtime.choices``); ``default`` when none
    is, or outside a Hydra app (a config composed with ``hydra.compose`` has no runtime)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return default
    chosen = HydraConfig.get().runtime.choices.get(group)
    return default if chosen is None else chosen


def fraction(frames: int, parts: int) -> int:
    """``frames // parts``, at least 1 (log / evaluation / checkpoint intervals from a budget)."""
    return max(int(frames) // int(parts), 1)


def budget_name(frames: int | None) -> str:
    """A study directory's budget part: ``200000_frames``, or ``tuned_frames`` when each run keeps its own."""
    return "tuned_frames" if frames is None else f"{int(frames)}_frames"


def study_budget(budgets, fixed_budgets, env_name: str, algo_name: str, scale: float, frames_per_batch: int) -> int:
    """A run's ``train.total_frames`` in a study whose budgets depend on the env (``conf/study/scale.yaml``).

    ``fixed_budgets[algo_name]`` when the algorithm has one (methods that learn nothing: their frames
    do not grow with the env's difficulty), else ``budgets[env_name]``; times ``scale``, rounded down
    to whole batches of ``frames_per_batch`` (the loop collects whole batches), at least one batch.
    A ValueError names an env without a budget and the envs that have one.
    """
    fixed_budgets, budgets = dict(fixed_budgets or {}), dict(budgets or {})
    if algo_name in fixed_budgets:
        frames = fixed_budgets[algo_name]
    elif env_name in budgets:
        frames = budgets[env_name]
    else:
        raise ValueError(f"study.budgets has no budget for env {env_name!r} (and study.fixed_budgets none for algo "
                         f"{algo_name!r}); envs with a budget: {sorted(budgets)}: add study.budgets.{env_name}=FRAMES")
    batch = int(frames_per_batch)
    return max(int(int(frames) * float(scale)) // batch, 1) * batch


def budget_scale_name(scale: float) -> str:
    """The budget part of a directory of such a study: ``rung_budgets``, or ``rung_budgets_x0.001`` when
    ``study.budget_scale`` is not 1 (a scaled grid never lands among the full one's runs)."""
    scale = float(scale)
    return "rung_budgets" if scale == 1.0 else f"rung_budgets_x{scale:g}"


def job_dir_name(job_number, overrides) -> str:
    """A sweep job's directory: ``<job number>_<its overrides>``, safe as one path component.

    ``overrides`` is Hydra's ``hydra.job.override_dirname`` (the job's command-line overrides, sorted,
    without ``hydra.job.config.override_dirname.exclude_keys``). The job number makes the name unique
    within the sweep; the overrides make it readable. Characters other than letters, digits and
    ``._=,+-`` become ``_``; a name longer than ``MAX_JOB_DIR`` is cut and ends with a hash of the
    full one, so that it stays unique and the same on a rerun.
    """
    text = str(overrides or "")
    safe = re.sub(r"[^A-Za-z0-9._=,+\-]", "_", text)
    if len(safe) > MAX_JOB_DIR:
        safe = safe[:MAX_JOB_DIR - 9] + "-" + hashlib.sha1(text.encode()).hexdigest()[:8]
    return f"{job_number}_{safe}" if safe else str(job_number)


def output_dir() -> str:
    """The directory of the running Hydra job (``hydra.runtime.output_dir``); before a job runs
    (``--cfg job --resolve`` shows the config Hydra composed, without running it), the directory it
    would get: ``hydra.run.dir``, or ``hydra.sweep.dir/hydra.sweep.subdir`` for a multirun.

    Outside a Hydra app (a config from ``hydra.compose``) there is none: a ValueError asks for
    ``run_dir=PATH``.
    """
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized():
        raise ValueError("no Hydra app runs, so there is no run directory to default to: compose the config with "
                         "run_dir=PATH")
    hydra = HydraConfig.get()
    if not OmegaConf.is_missing(hydra.runtime, "output_dir") and hydra.runtime.output_dir is not None:
        return hydra.runtime.output_dir
    if hydra.mode == RunMode.MULTIRUN:
        return f"{hydra.sweep.dir}/{hydra.sweep.subdir}"
    return hydra.run.dir


RESOLVERS = {"choice": group_choice,
             "protocol_episode_steps": protocol_episode_steps, "fraction": fraction, "budget_name": budget_name,
             "study_budget": study_budget, "budget_scale_name": budget_scale_name,
             "job_dir": job_dir_name, "output_dir": output_dir}


def register_resolvers() -> None:
    """Register :data:`RESOLVERS` with OmegaConf (once per process; a later call changes nothing)."""
    for name, function in RESOLVERS.items():
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, function)
