"""Parity report: run every case of the parity matrix against rware==2.0.0 and print a table.

    python benchmarks/parity_report.py                  # 16 envs x 1500 steps per case
    python benchmarks/parity_report.py --envs 8 --steps 250

Any mismatch outside an equal-length chain tie raises. The table counts env-steps, deliveries,
tie steps (env-steps where the reference's longest-chain choice is arbitrary) and their rate.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

from rware_reference import PARITY_CASES, run_parity  # noqa: E402

from warehouse_marl.envs import RwareEnv  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=2)
    args = parser.parse_args()
    print("| case | env-steps | deliveries | episodes | tie steps | tie rate | mismatches |")
    print("|---|---|---|---|---|---|---|")
    totals = [0, 0, 0]
    for case_id, task, overrides, probs in PARITY_CASES:
        env = RwareEnv(task, num_envs=args.envs, seed=0, **overrides)
        kwargs = {"action_probs": probs} if probs else {}
        start = time.perf_counter()
        report = run_parity(env, args.steps, seed=args.seed, **kwargs)
        totals[0] += report.env_steps
        totals[1] += report.deliveries
        totals[2] += report.tie_steps
        print(f"| {case_id} | {report.env_steps:,} | {report.deliveries:,} | {report.episodes:,} | "
              f"{report.tie_steps:,} | {report.tie_steps / report.env_steps:.2%} | 0 |  <!-- {time.perf_counter() - start:.0f} s -->",
              flush=True)
    print(f"| **all** | {totals[0]:,} | {totals[1]:,} | | {totals[2]:,} | {totals[2] / totals[0]:.2%} | 0 |")


if __name__ == "__main__":
    main()
