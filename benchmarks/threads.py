"""Frames/s of the default IPPO run with threads=1, 2 and auto, alone and beside one busy process.

    python benchmarks/threads.py                  # 128k frames per run (5 batches of 25,600)
    python benchmarks/threads.py --frames 51200   # shorter (at least 2 batches: 1 warm-up + 1 timed)
    python benchmarks/threads.py --minutes-per-run 0.5   # each run cut after 30 s (a loaded machine)

Each run is ``warehouse-marl-train``'s default (IPPO on tiny-2ag, 512 envs) through the real
:class:`~warehouse_marl.training.Trainer`, a log row per collector batch; frames/s is that of the
rows after the first (warm-up), evaluation excluded, as ``train/fps`` counts it. "busy" runs beside
a spinning Python process this script starts and stops (``while True: pass``). The table also gives
the thread counts auto chose (start, then at each log row) and the load it read elsewhere. A run
cut by ``--minutes-per-run`` (``train.stop_after_minutes``) before its second batch reports the
first batch's frames/s, warm-up included, marked ``*``.
Measure on a quiet machine: other work on the cores changes every figure (the load is printed).
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import torch
from hydra import compose, initialize_config_module

from warehouse_marl.training import Trainer, register_schemas, to_settings
from warehouse_marl.training.metrics import read_metrics
from warehouse_marl.training.threads import available_cpus

BATCH = 25_600  # the default run's frames per collector batch (algo.frames_per_batch)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@contextmanager
def busy_process(on: bool):
    """A Python process spinning on one core while the block runs (nothing when ``on`` is False)."""
    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if on else None
    try:
        if spinner is not None:
            time.sleep(0.5)  # it runs before the trainer takes its first load reading
        yield
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()


def measure(threads: str, frames: int, run_dir: Path, minutes: float | None) -> tuple[str, list[int], float | None]:
    """Frames/s after the first batch, the thread counts over the run, the last load reading elsewhere."""
    limit = [f"train.stop_after_minutes={minutes}"] if minutes else []
    overrides = [*limit, f"run_dir={run_dir}", f"threads={threads}", f"train.total_frames={frames}",
                 f"train.log_interval={BATCH}", f"train.eval_interval={10 * frames}", "train.eval_episodes=2",
                 "train.eval_sampled=false", f"train.checkpoint_interval={10 * frames}", "train.gif=false",
                 "train.progress_bar=false", "logger=none"]
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        config = to_settings(compose(config_name="config", overrides=overrides))
    trainer = Trainer(config)
    trainer.run()
    rows = read_metrics(run_dir / "metrics.csv").dropna(subset=["train/fps"])
    history, elsewhere = list(trainer.threads.history), trainer.threads.busy_elsewhere
    if len(rows) < 2:  # cut before a second batch: only the warm-up batch to show
        return f"{rows['train/fps'].iloc[0]:,.0f}*", history, elsewhere
    timed = rows.iloc[1:]  # the first batch includes warm-up
    window_frames = timed["frames"].diff().fillna(timed["frames"].iloc[0] - rows["frames"].iloc[0])
    return f"{window_frames.sum() / (window_frames / timed['train/fps']).sum():,.0f}", history, elsewhere


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=128_000, help="frames per run (multiple of 25,600, >= 2 batches)")
    parser.add_argument("--minutes-per-run", type=float, default=None,
                        help="cut each run after so many minutes (train.stop_after_minutes); default: no limit")
    args = parser.parse_args()
    if args.frames < 2 * BATCH:
        parser.error(f"--frames must be at least {2 * BATCH} (one warm-up batch and one timed)")
    register_schemas()
    start_load = os.getloadavg()
    print(f"CPU: {cpu_model()}; cores this process may use: {available_cpus()}; torch {torch.__version__}; "
          f"load average at start {start_load[0]:.2f} / {start_load[1]:.2f} / {start_load[2]:.2f}")
    print(f"default IPPO run on tiny-2ag, {args.frames:,} frames per run\n")
    print("| beside | threads | frames/s | threads over the run | cores busy elsewhere (last reading) |")
    print("|---|---|---|---|---|")
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        for busy in (False, True):
            with busy_process(busy):
                for threads in ("1", "2", "auto"):
                    run_dir = Path(scratch) / f"{'busy' if busy else 'alone'}_{threads}"
                    fps, history, elsewhere = measure(threads, args.frames, run_dir, args.minutes_per_run)
                    load = "n/a" if elsewhere is None else f"{elsewhere:.2f}"
                    print(f"| {'one busy process' if busy else 'nothing'} | {threads} | {fps} | "
                          f"{' '.join(map(str, history))} | {load} |", flush=True)
    end_load = os.getloadavg()
    print(f"\n{time.perf_counter() - started:.0f} s in all; load average at the end "
          f"{end_load[0]:.2f} / {end_load[1]:.2f} / {end_load[2]:.2f}")


if __name__ == "__main__":
    main()
