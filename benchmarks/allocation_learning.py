"""Does the central task allocation help IPPO learn? Flat IPPO against IPPO over ``env.task_allocation=true``
(``experiment=ippo`` against ``experiment=ippo_allocation``; or MAPPO's pair, ``--experiments``) on
tiny-2ag at one small budget, several seeds.

Both with the shipped tiny-2ag IPPO (MAPPO) settings (its tuning file: the action mask on) except the budget:
64 envs, 6,400 frames a batch, 3,200 a minibatch, lr 1e-3 (tests/test_learning.py's fast settings), the
paper's 100-step episodes, one torch thread. Each run ends with a greedy evaluation of 32 episodes; the
table gives its deliveries per episode and per robot-step. ``tests/test_task_allocation.py``'s learning
test runs the same settings (``SETTINGS``).

    python benchmarks/allocation_learning.py --frames 300000 --seeds 0 1 2
    python benchmarks/allocation_learning.py --experiments mappo mappo_allocation
    python benchmarks/allocation_learning.py --one ippo_allocation 0 300000     # one run, one JSON line
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EPISODE_STEPS = 100
SETTINGS = ("env=tiny_2ag", f"env.overrides.max_steps={EPISODE_STEPS}", "algo.num_envs=64",
            "algo.frames_per_batch=6400", "algo.minibatch_size=3200", "algo.lr=1e-3", "train.eval_episodes=32",
            "train.gif=false", "train.progress_bar=false", "logger=none", "threads=1")
EXPERIMENTS = ("ippo", "ippo_allocation")


def train(experiment: str, seed: int, frames: int, run_dir: Path) -> dict:
    """One run through the app (in this process); its final greedy evaluation and wall time."""
    from warehouse_marl.tune import train_run  # the training app's config, composed and run in this process

    started = time.time()
    final = train_run([f"experiment={experiment}", *SETTINGS, f"seed={seed}", f"train.total_frames={frames}",
                       f"train.log_interval={frames // 10}", f"train.eval_interval={frames}",
                       f"train.checkpoint_interval={frames}"], run_dir)
    return {"experiment": experiment, "seed": seed, "frames": frames, "wall_s": time.time() - started,
            "deliveries": final["eval/deliveries"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=300_000)
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--experiments", nargs="*", default=list(EXPERIMENTS))
    parser.add_argument("--one", nargs=3, metavar=("EXPERIMENT", "SEED", "FRAMES"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        experiment, seed, frames = args.one
        with tempfile.TemporaryDirectory() as scratch:
            print(json.dumps(train(experiment, int(seed), int(frames), Path(scratch) / "run")))
        return
    rows = []
    for seed in args.seeds:
        for experiment in args.experiments:  # each run in its own process: nothing carries over between runs
            out = subprocess.run([sys.executable, __file__, "--one", experiment, str(seed), str(args.frames)],
                                 capture_output=True, text=True, check=True).stdout
            rows.append(json.loads(out.strip().splitlines()[-1]))
            print(json.dumps(rows[-1]), flush=True)
    print(f"\n| experiment | frames | seed | greedy deliveries / episode ({EPISODE_STEPS} steps) | "
          f"deliveries / robot-step | wall min |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['experiment']} | {row['frames']} | {row['seed']} | {row['deliveries']:.2f} | "
              f"{row['deliveries'] / (2 * EPISODE_STEPS):.4f} | {row['wall_s'] / 60:.1f} |")
    for experiment in args.experiments:
        values = [row["deliveries"] for row in rows if row["experiment"] == experiment]
        print(f"| {experiment} | {args.frames} | mean of {len(values)} | {sum(values) / len(values):.2f} | "
              f"{sum(values) / len(values) / (2 * EPISODE_STEPS):.4f} | |")


if __name__ == "__main__":
    main()
