"""How many torch threads a run takes: the cores this process may use, shared among the jobs a
Hydra launcher runs at once (``threads: ${threads_per_job:}`` in ``conf/config.yaml``)."""

from __future__ import annotations

import os
from collections.abc import Mapping

from omegaconf import OmegaConf


def available_cpus() -> int:
    """Cores this process may run on (its affinity mask: a SLURM allocation, ``taskset``), else all."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def threads_per_job(launcher: Mapping | None, cpus: int) -> int | None:
    """Torch threads for one job, so that the jobs a launcher runs at once share ``cpus`` cores.

    ``launcher`` is the ``hydra.launcher`` config: joblib runs ``n_jobs`` jobs at once on this machine
    (``-1``: one per core; ``-k``: cores + 1 - k), so each gets ``cpus // n_jobs`` threads (at least 1);
    submitit gives each job ``cpus_per_task`` cores; Ray ``ray.remote.num_cpus``. None (torch's
    default, every core) for Hydra's basic launcher, which runs one job at a time, or when the
    launcher does not say.
    """
    if not launcher:
        return None
    target = str(launcher.get("_target_", ""))
    if target.endswith("JoblibLauncher"):
        n_jobs = launcher.get("n_jobs", -1)
        n_jobs = 1 if n_jobs is None else int(n_jobs)
        if n_jobs < 0:
            n_jobs = max(cpus + 1 + n_jobs, 1)
        return max(cpus // max(n_jobs, 1), 1)
    if "submitit" in target:
        cpus_per_task = launcher.get("cpus_per_task")
        return int(cpus_per_task) if cpus_per_task else None
    if target.endswith("RayLauncher"):
        num_cpus = OmegaConf.select(OmegaConf.create(dict(launcher)), "ray.remote.num_cpus", default=None)
        return int(num_cpus) if num_cpus else None
    return None


def threads_of_current_launcher() -> int | None:
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return None
    launcher = HydraConfig.get().launcher
    return threads_per_job(OmegaConf.to_container(launcher, resolve=True), available_cpus())
