"""Random-policy rollout: prints env throughput and writes an episode GIF.

    warehouse-marl-demo                       # tiny-2ag, 4096 warehouses, 500 steps
    warehouse-marl-demo --task small-4ag --num-envs 1024 --gif small.gif
"""

from __future__ import annotations

import argparse
import time

import torch

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.video import record_episode


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="tiny-2ag")
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--compile", action="store_true", help="torch.compile the dynamics (faster, ~20 s to compile)")
    parser.add_argument("--gif", default="rware_random.gif", help="where to write one random episode")
    args = parser.parse_args(argv)

    env = RwareEnv(args.task, num_envs=args.num_envs, device=args.device, seed=0, compile_dynamics=args.compile)
    print(f"{env}: observation {tuple(env.observation_spec['agents', 'observation'].shape)}")
    td = env.reset()
    deliveries = 0
    start = time.perf_counter()
    for _ in range(args.steps):
        td["agents", "action"] = torch.randint(0, 5, (env.num_envs, env.n_agents), device=env.device)
        step, td = env.step_and_maybe_reset(td)
        deliveries += int(step["next", "stats", "deliveries"].sum())
    elapsed = time.perf_counter() - start
    frames = env.num_envs * args.steps
    print(f"{frames:,} env-steps in {elapsed:.2f} s = {frames / elapsed:,.0f} env-steps/s "
          f"({deliveries} deliveries by the random policy)")
    path = record_episode(RwareEnv(args.task, num_envs=1, seed=0), args.gif)
    print(f"wrote a random episode to {path}")


if __name__ == "__main__":
    main()
