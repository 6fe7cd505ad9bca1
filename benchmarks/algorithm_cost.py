"""What each value-decomposition algorithm with GRU agents costs at the paper protocol's ratio on tiny-2ag.

    python benchmarks/algorithm_cost.py                     # every registered one, 3 rounds of 4 batches
    python benchmarks/algorithm_cost.py --algos qmix qplex --batches 8 --rounds 5

The algorithms are read from the registry (those with ``ValueDecompositionSettings`` or a subclass and
recurrent agents), so one registered later appears without an edit here. Each runs the paper study's
QMIX+GRU setting, ``experiment=qmix_gru_fast_4x32`` (64 warehouses, 640 frames per batch, four updates of
32 windows x 100 steps per batch), or ``experiment=<name>_gru_fast_4x32`` where the algorithm ships one,
with the paper protocol's 100-step episodes (``study.protocol=paper``).

After a warm-up (every warehouse's stream holds one window, the first updates done), each measured batch
is timed in two parts, as ``warehouse-marl-train`` runs them (no evaluation or logging): the collection
(``Collector`` with the exploring policy) and the learning step (store, then the updates: sample the
windows, unroll the GRUs, mix, TD(lambda) targets, backward, optimiser and target-network steps). The
table gives the frames/s of both together and the time of one update (learning time / updates), the
median over ``--rounds`` rounds that measure every algorithm in turn (on a shared machine the load
drifts: interleaving gives each algorithm the same drift), with the range of the update times.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_module
from torchrl.collectors import Collector

from warehouse_marl.algorithms import ALGORITHMS, ValueDecompositionSettings
from warehouse_marl.training import Trainer, register_schemas, to_settings

register_schemas()

EXPERIMENTS = Path(__file__).resolve().parents[1] / "conf" / "experiment"
PAPER_PROTOCOL = ["env=tiny_2ag", "env.overrides.max_steps=100"]  # EPyMARL's 100-step time limit


def value_decomposition_algorithms() -> list[str]:
    """The registered algorithms with value-decomposition settings and recurrent agents."""
    return sorted(name for name, algorithm in ALGORITHMS.items()
                  if issubclass(algorithm.settings_class, ValueDecompositionSettings) and algorithm.recurrent)


def experiment_for(name: str) -> list[str]:
    """``experiment=<name>_gru_fast_4x32`` where it exists, else QMIX's with ``algo=<name>``."""
    own = f"{name}_gru_fast_4x32"
    if (EXPERIMENTS / f"{own}.yaml").exists():
        return [f"experiment={own}"]
    return ["experiment=qmix_gru_fast_4x32", f"algo={name}"]


def measure(name: str, batches: int, threads: int) -> dict[str, float]:
    run_dir = tempfile.mkdtemp(prefix="warehouse_marl_cost_")  # a fresh directory: runs are never overwritten
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[*experiment_for(name), *PAPER_PROTOCOL, "logger=none",
                                                       "train.progress_bar=false", f"threads={threads}",
                                                       f"run_dir={run_dir}"])
    trainer = Trainer(to_settings(cfg))
    algo = trainer.config.algo
    assert algo.name == name, (algo.name, name)
    fpb = algo.frames_per_batch
    seq_len = trainer.parts.sequence_replay[0]
    warmup = -(-seq_len // (fpb // algo.num_envs)) + 1  # every stream holds a window, then one batch of updates
    collector = Collector(trainer.env, trainer.parts.collection_policy, frames_per_batch=fpb,
                          total_frames=fpb * (warmup + batches), trust_policy=True)
    collect_s = learn_s = collect_cpu = learn_cpu = 0.0
    updates_before = 0
    tick, tick_cpu = time.perf_counter(), time.process_time()
    for index, batch in enumerate(collector):
        collected, collected_cpu = time.perf_counter(), time.process_time()
        if index == warmup:
            updates_before = trainer.learner.updates
        trainer.parts.exploration.set_frames((index + 1) * fpb)
        trainer.learner.learn(batch)
        learned, learned_cpu = time.perf_counter(), time.process_time()
        if index >= warmup:
            collect_s += collected - tick
            learn_s += learned - collected
            collect_cpu += collected_cpu - tick_cpu
            learn_cpu += learned_cpu - collected_cpu
        tick, tick_cpu = time.perf_counter(), time.process_time()
    collector.shutdown()
    updates = trainer.learner.updates - updates_before
    return {"fps": fpb * batches / (collect_s + learn_s), "update_ms": 1000 * learn_s / max(updates, 1),
            "collect_fps": fpb * batches / collect_s, "updates": updates,
            # per CPU-second of this process (one torch thread): what the load on a shared machine
            # disturbs least, as it does not count the time other processes hold the core
            "cpu_fps": fpb * batches / (collect_cpu + learn_cpu), "update_cpu_ms": 1000 * learn_cpu / max(updates, 1),
            "parameters": sum(p.numel() for p in trainer.parts.loss.mixer_network_params.values(True, True)),
            "setting": " ".join(experiment_for(name))}


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        return next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        return platform.processor() or platform.machine()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="*", default=None, help="default: every registered one (see above)")
    parser.add_argument("--batches", type=int, default=4, help="measured batches per algorithm (after the warm-up)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds, each measuring every algorithm once")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (the run's `threads`)")
    args = parser.parse_args()
    names = args.algos or value_decomposition_algorithms()
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start; "
          f"{args.threads} torch thread(s), torch {torch.__version__}; {args.rounds} rounds of {args.batches} "
          f"batches of 640 frames per algorithm")
    results: dict[str, list[dict[str, float]]] = {name: [] for name in names}
    for _ in range(args.rounds):
        for name in names:
            results[name].append(measure(name, args.batches, args.threads))
    reference = "qmix" if "qmix" in results else None
    print("| algorithm | setting | mixer parameters | frames/s (collect + learn) | collection frames/s | "
          "ms per update (median) | ms per update (range) | frames per CPU-second | CPU ms per update (range) |"
          + (" CPU per update / QMIX's |" if reference else ""))
    print("|---|---|---|---|---|---|---|---|---|" + ("---|" if reference else ""))
    for name, rounds in results.items():
        update_ms = [result["update_ms"] for result in rounds]
        update_cpu = [result["update_cpu_ms"] for result in rounds]
        ratio = ""
        if reference:  # round by round: each round measured both under the same load
            ratios = [mine["update_cpu_ms"] / theirs["update_cpu_ms"] for mine, theirs in zip(rounds, results[reference])]
            ratio = f" {statistics.median(ratios):.2f} ({min(ratios):.2f}–{max(ratios):.2f}) |"
        print(f"| {name} | `{rounds[0]['setting']}` | {rounds[0]['parameters']:,} | "
              f"{statistics.median(result['fps'] for result in rounds):,.0f} | "
              f"{statistics.median(result['collect_fps'] for result in rounds):,.0f} | "
              f"{statistics.median(update_ms):,.0f} | {min(update_ms):,.0f}–{max(update_ms):,.0f} | "
              f"{statistics.median(result['cpu_fps'] for result in rounds):,.0f} | "
              f"{statistics.median(update_cpu):,.0f} ({min(update_cpu):,.0f}–{max(update_cpu):,.0f}) |" + ratio)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
