"""A scripted reference for the continuous warehouse: steer straight at the target, no path planning.

Each robot heads for its target (the nearest requested package nobody carries, or the nearest zone
while carrying a requested package): it turns until the target is within half a turn step of straight
ahead, drives forward, picks up within range and drops in a zone; a robot carrying an unrequested
package drops it. Robots stuck against a shelf stay stuck (no detours), so this is a floor, not the
ceiling, of what a policy can deliver. The rule is ``algo=scripted``'s
(:func:`warehouse_marl.algorithms.scripted.straight_line_actions`, reading the robots' observations),
run here outside the training loop. Prints deliveries per episode over a batch, with a random policy
next to it, and the policy's time per step (one call for the whole batch, env stepping excluded).

    python benchmarks/continuous_scripted.py [--episodes 64] [--task default|large-16] [--robots N]
"""

from __future__ import annotations

import argparse
import time

import torch

from warehouse_marl.algorithms.scripted import StraightLineGeometry, straight_line_actions
from warehouse_marl.envs.continuous import N_ACTIONS, ContinuousWarehouseEnv


def run(env: ContinuousWarehouseEnv, policy: str, seed: int) -> tuple[torch.Tensor, float]:
    """Deliveries per episode ``[num_envs]`` over one episode of every env, and the policy's seconds per step."""
    generator = torch.Generator().manual_seed(seed)
    geometry = StraightLineGeometry.from_config(env.config)
    td = env.reset()
    delivered = torch.zeros(env.num_envs)
    seconds = 0.0
    for _ in range(env.config.max_steps):
        started = time.perf_counter()
        if policy == "scripted":
            td["agents", "action"] = straight_line_actions(td["agents", "observation"], geometry)
        else:
            td["agents", "action"] = torch.randint(0, N_ACTIONS, (env.num_envs, env.n_agents), generator=generator)
        seconds += time.perf_counter() - started
        stepped, td = env.step_and_maybe_reset(td)
        delivered += stepped["next", "stats", "deliveries"].view(-1).float()
    return delivered, seconds / env.config.max_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--task", default="default", help="the continuous warehouse's task (default, large-16)")
    parser.add_argument("--robots", type=int, default=None, help="override the task's number of robots")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    overrides = {} if args.robots is None else {"n_robots": args.robots}
    print("| policy | task | robots | episodes | deliveries per episode (mean ± std) | policy ms per step |\n"
          "|---|---|---|---|---|---|")
    for policy in ("random", "scripted"):
        env = ContinuousWarehouseEnv(args.task, num_envs=args.episodes, seed=args.seed, **overrides)
        delivered, seconds = run(env, policy, args.seed)
        print(f"| {policy} | {args.task} | {env.n_agents} | {args.episodes} | {delivered.mean():.2f} ± "
              f"{delivered.std():.2f} | {1000 * seconds:.3f} |")


if __name__ == "__main__":
    main()
