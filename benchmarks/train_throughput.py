"""End-to-end training throughput (collect + store + update) per algorithm on tiny-2ag.

    python benchmarks/train_throughput.py                    # every algorithm, default settings
    python benchmarks/train_throughput.py --paper-ratio      # off-policy at the paper's update ratio
    python benchmarks/train_throughput.py --algos qmix ippo --batches 20
    python benchmarks/train_throughput.py --algos --gru --gru-rows "paper protocol"   # GRU rows only

Frames/s are measured after a warm-up (replay buffers filled, first updates done) over whole
collector batches, exactly as ``warehouse-marl-train`` runs them (no evaluation or logging).
The paper's ratio (EPyMARL's episode runner): one update on 32 episodes (16,000 transitions of
a 500-step episode) per 500 collected frames.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time

import torch
from hydra import compose, initialize_config_module
from torchrl.collectors import Collector

from warehouse_marl.training import Trainer, register_schemas, to_settings

register_schemas()

PAPER_RATIO = ["algo.num_envs=50", "algo.frames_per_batch=500", "algo.batch_size=16000", "algo.updates_per_batch=1"]
# Recurrent agents at the paper's ratio: 16,000 replayed steps (32 episodes' worth) per 500 frames,
# as 32 whole 500-step windows or as 160 windows of 100 steps (the same work, wider GRU batches).
GRU = ["model=gru", "algo.num_envs=50", "algo.frames_per_batch=500", "algo.updates_per_batch=1"]
PAPER_RATIO_GRU = {
    "paper ratio, 32 x 500-step windows": GRU + ["algo.seq_len=500", "algo.sequences_per_update=32"],
    "paper ratio, 160 x 100-step windows": GRU + ["algo.seq_len=100", "algo.sequences_per_update=160"],
    "paper ratio, 160 x 100, shared hypernet trunk": GRU + ["algo.seq_len=100", "algo.sequences_per_update=160",
                                                           "algo.hypernet_shared_trunk=true"],
    # EPyMARL's RWARE state: the agents' observations concatenated (142 values) instead of the
    # 6 x 11 x 10 grid (660), which the mixer's hypernetworks read for every replayed step.
    "paper ratio, 160 x 100, concatenated-observation state": GRU + ["algo.seq_len=100",
                                                                    "algo.sequences_per_update=160",
                                                                    "env.state=concat"],
    "paper ratio, 160 x 100, concat state + shared trunk": GRU + ["algo.seq_len=100", "algo.sequences_per_update=160",
                                                                 "env.state=concat", "algo.hypernet_shared_trunk=true"],
    # The paper's protocol (100-step episodes): windows anywhere cross an episode start almost always
    # (the GRU then runs two padded segments per window); tiled windows are whole episodes.
    "paper protocol (100-step episodes), concat + trunk, windows anywhere": GRU + [
        "algo.seq_len=100", "algo.sequences_per_update=160", "env.state=concat", "algo.hypernet_shared_trunk=true",
        "env.overrides.max_steps=100"],
    "paper protocol (100-step episodes), concat + trunk, windows tile episodes": GRU + [
        "algo.seq_len=100", "algo.sequences_per_update=160", "env.state=concat", "algo.hypernet_shared_trunk=true",
        "env.overrides.max_steps=100", "algo.window_starts=episode"],
    "experiment=paper_default (100-step episodes)": ["model=gru", "experiment=paper_default", "env.overrides.max_steps=100"],
}
# The setting of the tiny-2ag run in benchmarks/README.md (experiment=qmix_gru_fast before issue 28, which
# since also turns on the action mask, the concatenated-observation state and episode-aligned windows).
FAST_GRU = {"qmix_gru_fast: 128 x 100-step windows per 640 frames": [
    "experiment=qmix_gru_fast", "env.action_mask=false", "env.state=native", "algo.window_starts=anywhere"]}
OFF_POLICY = ("qmix", "vdn", "iql", "masac")


def measure(algo: str, overrides: list[str], batches: int) -> dict[str, float]:
    run_dir = tempfile.mkdtemp(prefix="warehouse_marl_bench_")  # a fresh directory: runs are never overwritten
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"algo={algo}", "logger=none", "train.progress_bar=false",
                                                       f"run_dir={run_dir}", *overrides])
    trainer = Trainer(to_settings(cfg))
    algo_cfg = trainer.config.algo
    fpb = algo_cfg.frames_per_batch
    warmup = 3
    sequences = trainer.parts.sequence_replay
    if sequences is not None:  # every environment's stream must hold one sequence first
        warmup += -(-sequences[0] // (fpb // algo_cfg.num_envs))
    elif trainer.parts.off_policy:  # fill the buffer so that every measured batch runs its updates
        warmup += -(-algo_cfg.batch_size // fpb)
    collector = Collector(trainer.env, trainer.parts.collection_policy, frames_per_batch=fpb,
                          total_frames=fpb * (warmup + batches), trust_policy=True)
    updates_before, start = 0, None
    for index, batch in enumerate(collector):
        if index == warmup:
            start, updates_before = time.perf_counter(), trainer.learner.updates
        if trainer.parts.exploration is not None:
            trainer.parts.exploration.set_frames((index + 1) * fpb)
        trainer.learner.learn(batch)
    elapsed = time.perf_counter() - start
    collector.shutdown()
    updates = trainer.learner.updates - updates_before
    if sequences is not None:
        sampled = updates * sequences[0] * sequences[1]
    elif trainer.parts.off_policy:
        sampled = updates * algo_cfg.batch_size
    else:
        sampled = updates * algo_cfg.minibatch_size
    return {"fps": fpb * batches / elapsed, "updates_per_1k_frames": 1000 * updates / (fpb * batches),
            "samples_per_frame": sampled / (fpb * batches), "num_envs": algo_cfg.num_envs, "frames_per_batch": fpb}


def _row(algo: str, setting: str, result: dict[str, float]) -> str:
    return (f"| {algo} | {setting} | {result['num_envs']} | {result['frames_per_batch']} | "
            f"{result['updates_per_1k_frames']:.2f} | {result['samples_per_frame']:.1f} | {result['fps']:,.0f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="*", default=["ippo", "mappo", "qmix", "vdn", "iql", "masac"])
    parser.add_argument("--batches", type=int, default=10)
    parser.add_argument("--paper-ratio", action="store_true", help="off-policy algorithms at the paper's ratio")
    parser.add_argument("--compile", action="store_true", help="env.compile=true")
    parser.add_argument("--gru", action="store_true", help="also qmix with GRU agents at the paper's ratio")
    parser.add_argument("--gru-rows", default="", help="only the GRU rows whose setting contains this text")
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} torch threads, "
          f"torch {torch.__version__}")
    print("| algorithm | setting | num_envs | frames/batch | updates / 1k frames | sampled transitions / frame | frames/s |")
    print("|---|---|---|---|---|---|---|")
    for algo in args.algos:
        settings = ["default"] + (["paper ratio"] if args.paper_ratio and algo in OFF_POLICY else [])
        for setting in settings:
            overrides = (PAPER_RATIO if setting == "paper ratio" else []) + (["env.compile=true"] if args.compile else [])
            result = measure(algo, overrides, args.batches)
            print(_row(algo, setting, result), flush=True)
    if args.gru:
        for setting, overrides in {**PAPER_RATIO_GRU, **FAST_GRU}.items():
            if args.gru_rows not in setting:
                continue
            print(_row("qmix + GRU(64)", setting, measure("qmix", overrides, args.batches)), flush=True)


if __name__ == "__main__":
    main()
