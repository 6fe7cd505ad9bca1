"""The torch thread count of a run: the ``auto`` rule, the load reading it rests on, the setting's checks."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from warehouse_marl.envs import FAMILIES
from warehouse_marl.training.settings import PPOSettings, TrainConfig
from warehouse_marl.training.threads import (
    AUTO,
    CpuLoadMeter,
    CpuSample,
    TorchThreads,
    _cgroup_cpu_limit,
    busy_elsewhere,
    decide_threads,
    parse_proc_stat,
    threads_per_job,
)

JOBLIB = "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"


@pytest.fixture
def keep_torch_threads():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def test_auto_takes_every_core_of_a_quiet_machine():
    assert decide_threads(cores=2, busy_elsewhere=0.0) == 2
    assert decide_threads(cores=16, busy_elsewhere=0.1) == 16
    assert decide_threads(cores=2, busy_elsewhere=None) == 2  # no reading: the cores alone decide


def test_auto_leaves_the_cores_other_processes_keep_busy():
    # the defect: one busy process beside a 2-thread run on 2 cores tripled its time
    assert decide_threads(cores=2, busy_elsewhere=1.0) == 1
    assert decide_threads(cores=8, busy_elsewhere=3.0) == 5
    # a core counts as free only while others use at most a quarter of it
    assert decide_threads(cores=2, busy_elsewhere=0.2) == 2
    assert decide_threads(cores=2, busy_elsewhere=0.3) == 1
    # never fewer than one thread, however busy the machine
    assert decide_threads(cores=2, busy_elsewhere=5.0) == 1


def test_auto_keeps_within_the_share_of_jobs_that_run_side_by_side():
    share = threads_per_job({"_target_": JOBLIB, "n_jobs": 2}, cpus=8)
    assert decide_threads(cores=8, busy_elsewhere=0.0, job_share=share) == 4  # the sibling has not started yet
    assert decide_threads(cores=8, busy_elsewhere=4.0, job_share=share) == 4  # the sibling's load is its share
    assert decide_threads(cores=8, busy_elsewhere=6.0, job_share=share) == 2  # and something else runs too
    two_on_two = threads_per_job({"_target_": JOBLIB, "n_jobs": -1}, cpus=2)
    assert decide_threads(cores=2, busy_elsewhere=0.0, job_share=two_on_two) == 1
    assert decide_threads(cores=4, busy_elsewhere=0.0, job_share=16) == 4  # a share beyond the cores is capped


def test_the_load_elsewhere_is_the_cores_busy_time_less_this_process_own():
    before = CpuSample(wall_s=100.0, busy_s=50.0, own_s=10.0)
    # 2 s: the cores were busy 3.5 s, 1.5 s of it this process's threads: others kept 1 core busy
    assert busy_elsewhere(before, CpuSample(wall_s=102.0, busy_s=53.5, own_s=11.5)) == pytest.approx(1.0)
    # this process alone: nothing elsewhere (clock ticks may put its own time slightly above the cores')
    assert busy_elsewhere(before, CpuSample(wall_s=102.0, busy_s=53.0, own_s=13.1)) == 0.0
    assert busy_elsewhere(before, before) == 0.0


def test_proc_stat_counts_only_the_busy_fields_of_the_cores_asked_for():
    text = ("cpu  900 90 300 5000 70 10 20 0 0 0\n"
            "cpu0 100 10 50 2000 40 5 5 30 0 0\n"  # user nice system idle iowait irq softirq steal ...
            "cpu1 200 0 100 1000 30 5 15 0 0 0\n"
            "cpu2 600 80 150 2000 0 0 0 0 0 0\n"
            "intr 12345 0 0\nctxt 999\n")
    assert parse_proc_stat(text, cpus={0}, ticks_per_s=100) == pytest.approx(2.0)  # (100+10+50+5+5+30)/100
    assert parse_proc_stat(text, cpus={0, 1}, ticks_per_s=100) == pytest.approx(5.2)
    assert parse_proc_stat(text, cpus={7}, ticks_per_s=100) == 0.0


def test_a_cgroup_cpu_quota_is_read_as_cores(tmp_path):
    quota = tmp_path / "cpu.max"
    quota.write_text("150000 100000\n")  # docker --cpus=1.5
    assert _cgroup_cpu_limit(quota) == 1.5
    quota.write_text("max 100000\n")
    assert _cgroup_cpu_limit(quota) is None
    assert _cgroup_cpu_limit(tmp_path / "absent") is None


@pytest.mark.skipif(not Path("/proc/stat").is_file(), reason="reads /proc/stat (Linux)")
def test_the_meter_sees_a_busy_process_beside_this_one():
    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)  # let it start
        stat = Path(f"/proc/{spinner.pid}/stat")
        ticks = CpuLoadMeter().ticks_per_s

        def spinner_cpu_s() -> float:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / ticks  # utime, stime

        meter, start, started = CpuLoadMeter(), spinner_cpu_s(), time.monotonic()
        time.sleep(1.5)
        reading, spun = meter.read(), (spinner_cpu_s() - start) / (time.monotonic() - started)
    finally:
        spinner.kill()
        spinner.wait()
    assert spun > 0, "the spinner never ran"
    # whatever else runs on this machine, the reading includes at least the spinner's share (ticks: ±2 %)
    assert reading >= spun - 0.05, (reading, spun)


@pytest.mark.parametrize("setting", [AUTO, 1, 3, None])
def test_a_valid_threads_setting_is_accepted(setting):
    env = FAMILIES["rware"].settings_class(task="tiny-2ag")
    assert TrainConfig(env=env, algo=PPOSettings(), threads=setting).threads == setting


@pytest.mark.parametrize("setting", [0, -2, "two", "Auto", True, 1.5])
def test_a_bad_threads_setting_names_the_valid_choices(setting):
    env = FAMILIES["rware"].settings_class(task="tiny-2ag")
    with pytest.raises(ValueError, match=r"threads=.* is not valid; valid choices: 'auto' .*positive.*null"):
        TrainConfig(env=env, algo=PPOSettings(), threads=setting)


def test_an_explicit_count_is_set_once_and_kept(keep_torch_threads):
    threads = TorchThreads(1)
    assert threads.start() == 1 and torch.get_num_threads() == 1
    torch.set_num_threads(2)  # someone else changed it: a recheck of a fixed count leaves it alone
    assert threads.recheck() == 2 and threads.history == [1, 2]


def test_null_leaves_torch_default(keep_torch_threads):
    torch.set_num_threads(2)
    threads = TorchThreads(None)
    assert threads.start() == 2 and threads.recheck() == 2


def test_auto_keeps_to_omp_num_threads_when_it_is_set(keep_torch_threads, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert TorchThreads(AUTO).start() == 1 == torch.get_num_threads()
    assert TorchThreads(2).start() == 2, "an explicit count is the user's choice"


def test_auto_sets_what_the_rule_decides_from_its_own_reading(keep_torch_threads, monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    threads = TorchThreads(AUTO, job_share=1)
    assert threads.start() == 1 == torch.get_num_threads(), "a share of one core gives one thread, however idle"
    free = TorchThreads(AUTO)
    chosen = free.start()
    assert chosen == decide_threads(free.cores, free.busy_elsewhere) == torch.get_num_threads()
