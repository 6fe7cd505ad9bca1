"""How many torch threads a run takes (the ``threads`` setting: ``auto`` | a positive int | null).

Why ``auto`` exists: torch's intra-op threads meet at a barrier after every parallel operator, so a
run is as fast as its slowest thread. When another process takes one of the cores, the thread that
shares it runs at half speed and every operator waits for it: the default IPPO run (1.024M frames,
2 cores) took 75 s alone with 2 threads but 223 s beside one busy process, against 104 s with 1
thread beside the same process (106 s alone). Too many threads costs 3x, too few 1.4x, so ``auto``
counts a core as free only while other processes leave most of it idle (:data:`FREE_CORE_TOLERANCE`).

``auto`` takes the smallest of

- the cores this process may run on (:func:`available_cpus`: its affinity mask, a cgroup quota),
- its share of them when a Hydra launcher runs several jobs at once (:func:`threads_per_job`),
- ``OMP_NUM_THREADS`` when it is set (the user's own limit),
- the cores that other processes left free over the last window (:class:`CpuLoadMeter`: ``/proc/stat``
  on this process's cores minus this process's own CPU time),

and :class:`TorchThreads` re-checks it at every log interval (``torch.set_num_threads`` may be called
again at any time between operators). :func:`decide_threads` is the rule, a pure function.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import torch

AUTO = "auto"
# A core counts as free while other processes use at most this fraction of it (see the module
# docstring: a thread on a shared core slows every operator down, one thread fewer costs far less).
FREE_CORE_TOLERANCE = 0.25
# The first reading of ``auto``, before the run has a log interval to average over.
START_WINDOW_S = 0.2


def check_threads_setting(value: object) -> None:
    """Raise a ValueError naming the valid choices unless ``value`` is ``"auto"``, a positive int or None."""
    if value is None or value == AUTO:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ValueError(f"threads={value!r} is not valid; valid choices: 'auto' (the cores this process may use "
                         f"and other processes leave free, re-checked at every log interval), a positive number "
                         f"of torch threads, or null (torch's default: every core)")


def _cgroup_cpu_limit(path: Path = Path("/sys/fs/cgroup/cpu.max")) -> float | None:
    """Cores' worth of CPU time a cgroup v2 quota allows (``docker --cpus``), None without a quota."""
    try:
        quota, period = path.read_text().split()[:2]
    except (OSError, ValueError):
        return None
    return None if quota == "max" else int(quota) / int(period)


def available_cpus() -> int:
    """Cores this process may run on: its affinity mask (a SLURM allocation, ``taskset``), capped by a
    cgroup CPU quota (a container's ``--cpus``, rounded up), else every core."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    quota = _cgroup_cpu_limit()
    return max(min(cores, math.ceil(quota)), 1) if quota else cores


def threads_per_job(launcher: Mapping | None, cpus: int) -> int | None:
    """Torch threads for one job, so that the jobs a launcher runs at once share ``cpus`` cores.

    ``launcher`` is the ``hydra.launcher`` config: joblib runs ``n_jobs`` jobs at once on this machine
    (``-1``: one per core; ``-k``: cores + 1 - k), so each gets ``cpus // n_jobs`` threads (at least 1);
    submitit gives each job ``cpus_per_task`` cores; Ray ``ray.remote.num_cpus``. None (no share: every
    core) for Hydra's basic launcher, which runs one job at a time, or when the launcher does not say.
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
        num_cpus = ((launcher.get("ray") or {}).get("remote") or {}).get("num_cpus")
        return int(num_cpus) if num_cpus else None
    return None


def threads_of_current_launcher() -> int | None:
    """:func:`threads_per_job` of the Hydra launcher running this job; None outside a Hydra job."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    if not HydraConfig.initialized():
        return None
    launcher = HydraConfig.get().launcher
    return threads_per_job(OmegaConf.to_container(launcher, resolve=True), available_cpus())


def decide_threads(cores: int, busy_elsewhere: float | None, job_share: int | None = None) -> int:
    """The ``auto`` thread count: the cores other processes leave free, within this job's share.

    ``cores``: cores this process may run on; ``busy_elsewhere``: cores' worth of CPU time other
    processes used on them lately (0 .. cores; None when unknown: taken as 0); ``job_share``: this
    job's share of the cores when a launcher runs several jobs at once (:func:`threads_per_job`;
    None: all ``cores``). A core counts as free while others use at most :data:`FREE_CORE_TOLERANCE`
    of it. Always at least 1.
    """
    share = cores if job_share is None else min(job_share, cores)
    free = cores - max(busy_elsewhere or 0.0, 0.0)
    return max(1, min(share, math.floor(free + FREE_CORE_TOLERANCE)))


def environment_thread_limit() -> int | None:
    """``OMP_NUM_THREADS`` as a positive int (a limit ``auto`` keeps to), None when unset or not a number."""
    text = os.environ.get("OMP_NUM_THREADS", "").strip()
    return int(text) if text.isdigit() and int(text) > 0 else None


@dataclass(frozen=True)
class CpuSample:
    """Cumulative CPU counters at one moment: ``busy_s`` the CPU seconds every process spent on the
    cores of interest (``/proc/stat``: user, nice, system, irq, softirq, steal), ``own_s`` this
    process's CPU seconds (all its threads), ``wall_s`` a monotonic clock."""

    wall_s: float
    busy_s: float
    own_s: float


def busy_elsewhere(before: CpuSample, after: CpuSample) -> float:
    """Cores' worth of CPU time processes other than this one used between two samples (>= 0)."""
    wall = after.wall_s - before.wall_s
    if wall <= 0:
        return 0.0
    return max((after.busy_s - before.busy_s) - (after.own_s - before.own_s), 0.0) / wall


def parse_proc_stat(text: str, cpus: set[int], ticks_per_s: float) -> float:
    """CPU seconds the cores ``cpus`` spent busy, from the text of ``/proc/stat`` (its ``cpuN`` lines:
    user nice system idle iowait irq softirq steal ...; idle and iowait are not busy)."""
    busy = 0
    for line in text.splitlines():
        name, *fields = line.split()
        if name.startswith("cpu") and name[3:].isdigit() and int(name[3:]) in cpus:
            values = [int(v) for v in fields[:8]] + [0] * max(8 - len(fields), 0)
            user, nice, system, _idle, _iowait, irq, softirq, steal = values
            busy += user + nice + system + irq + softirq + steal
    return busy / ticks_per_s


class CpuLoadMeter:
    """How busy other processes keep this process's cores, between one :meth:`read` and the next.

    Reads ``/proc/stat`` (Linux); elsewhere falls back on the 1-minute load average less this
    process's torch threads (coarse: it counts runnable threads, not CPU time).
    """

    def __init__(self):
        try:
            self.cpus = set(os.sched_getaffinity(0))
        except AttributeError:
            self.cpus = set(range(os.cpu_count() or 1))
        self.ticks_per_s = float(os.sysconf("SC_CLK_TCK")) if hasattr(os, "sysconf") else 100.0
        self._last = self._sample()

    def _sample(self) -> CpuSample | None:
        try:
            text = Path("/proc/stat").read_text()
        except OSError:
            return None
        return CpuSample(time.monotonic(), parse_proc_stat(text, self.cpus, self.ticks_per_s), time.process_time())

    def read(self) -> float | None:
        """Cores' worth of CPU time other processes used since the last call (or since construction)."""
        sample = self._sample()
        if sample is None or self._last is None:
            try:
                return max(os.getloadavg()[0] - torch.get_num_threads(), 0.0)
            except (AttributeError, OSError):
                return None
        before, self._last = self._last, sample
        return busy_elsewhere(before, sample)


class TorchThreads:
    """Applies a run's ``threads`` setting to torch and, for ``auto``, re-checks it when asked.

    An int sets that many threads once; None leaves torch's default; ``auto`` sets
    :func:`decide_threads` of the cores, the launcher's share (and ``OMP_NUM_THREADS`` when set)
    and a short load reading at :meth:`start`, then of the load since the previous check at
    every :meth:`recheck`. ``history``: the thread count after the start and after every recheck.
    """

    def __init__(self, setting: int | str | None, job_share: int | None = None):
        check_threads_setting(setting)
        self.setting = setting
        self.cores = available_cpus()
        limits = [limit for limit in (job_share, environment_thread_limit()) if limit]
        self.job_share = min(limits) if limits else None
        self.meter = CpuLoadMeter()
        self.busy_elsewhere: float | None = None
        self.history: list[int] = []  # the thread count after start and after every recheck

    def start(self) -> int:
        """Set torch's thread count for the start of the run; returns it."""
        if self.setting == AUTO:
            time.sleep(START_WINDOW_S)  # a first load reading (its window needs some length)
            return self.recheck()
        if self.setting is not None:
            torch.set_num_threads(int(self.setting))
        self.busy_elsewhere = self.meter.read()
        self.history.append(torch.get_num_threads())
        return self.history[-1]

    def recheck(self) -> int:
        """Read the load since the last check; for ``auto``, set the thread count it calls for."""
        self.busy_elsewhere = self.meter.read()
        if self.setting == AUTO:
            threads = decide_threads(self.cores, self.busy_elsewhere, self.job_share)
            if threads != torch.get_num_threads():
                torch.set_num_threads(threads)
        self.history.append(torch.get_num_threads())
        return self.history[-1]

    def likely_slowdown_cause(self) -> str:
        """What most likely slows the run down, from the last load reading (for a progress-bar warning)."""
        threads = torch.get_num_threads()
        if self.busy_elsewhere is not None and self.busy_elsewhere >= FREE_CORE_TOLERANCE:
            cause = (f"other processes use {self.busy_elsewhere:.1f} of the {self.cores} cores this run may use "
                     f"(torch threads: {threads})")
            if self.setting != AUTO and threads + self.busy_elsewhere > self.cores + FREE_CORE_TOLERANCE:
                cause += "; threads=auto would use fewer threads while they run"
            return cause
        return "no other process keeps the cores busy: the machine may be swapping, throttled or suspended"
