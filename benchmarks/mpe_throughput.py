"""env-steps/s of MPE simple_spread through ``step_and_maybe_reset``: ``MpeEnv`` against TorchRL's own
``SerialEnv`` of ``PettingZooWrapper`` (same mpe2 env, same keys), random actions.

    python benchmarks/mpe_throughput.py --batch 1 16 64 --steps 300
"""

from __future__ import annotations

import argparse
import time

import torch

from warehouse_marl.envs.mpe import MpeEnv, make_torchrl_mpe

SPREAD = {"N": 3, "local_ratio": 0.5, "max_cycles": 25}


def measure(env, steps: int) -> float:
    td = env.reset()
    batch = env.batch_size[0]
    start = time.perf_counter()
    for _ in range(steps):
        td["agents", "action"] = torch.randint(0, 5, (batch, 3))
        _, td = env.step_and_maybe_reset(td)
    return batch * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 16, 64])
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    print("| num_envs | MpeEnv | SerialEnv(PettingZooWrapper) | ratio |\n|---|---|---|---|")
    for batch in args.batch:
        ours = measure(MpeEnv("simple_spread", num_envs=batch, seed=0, **SPREAD), args.steps)
        theirs = measure(make_torchrl_mpe("simple_spread", batch, seed=0, **SPREAD), max(args.steps // 4, 30))
        print(f"| {batch} | {ours:,.0f} | {theirs:,.0f} | {ours / theirs:.1f}× |")


if __name__ == "__main__":
    main()
