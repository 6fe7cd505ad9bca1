"""A scripted reference for the continuous warehouse: steer straight at the target, no path planning.

Each robot heads for its target (the nearest requested package nobody carries, or the nearest zone
while carrying a requested package): it turns until the target is within half a turn step of straight
ahead, drives forward, picks up within range and drops in a zone; a robot carrying an unrequested
package drops it. Robots stuck against a shelf stay stuck (no detours), so this is a floor, not the
ceiling, of what a policy can deliver. Prints deliveries per 200-step episode over a batch, with a
random policy next to it.

    python benchmarks/continuous_scripted.py [--episodes 64] [--robots 3]
"""

from __future__ import annotations

import argparse
import math

import torch

from warehouse_marl.envs.continuous import Action, ContinuousWarehouseEnv
from warehouse_marl.envs.continuous.dynamics import targets, wrap_angle


def scripted_actions(env: ContinuousWarehouseEnv) -> torch.Tensor:
    state, config = env._state, env.config
    target, has_target, carrying_requested, _ = targets(env.layout, env.rules, state)
    offset = target - state.robot_pos
    bearing = wrap_angle(torch.atan2(offset[..., 1], offset[..., 0]) - state.robot_heading)
    distance = offset.norm(dim=-1)
    half_turn = math.radians(config.turn_speed_deg) * config.decision_seconds / 2
    actions = torch.where(bearing > half_turn, int(Action.TURN_LEFT),
                          torch.where(bearing < -half_turn, int(Action.TURN_RIGHT), int(Action.FORWARD)))
    carrying = state.robot_carrying >= 0
    at_package = ~carrying & (distance <= config.pickup_range)
    at_zone = carrying_requested & (distance <= config.zone_radius)
    junk = carrying & ~carrying_requested
    actions = torch.where(at_package | at_zone | junk, int(Action.PICKUP_DROP), actions)
    return torch.where(has_target | carrying, actions, int(Action.NOOP))


def run(env: ContinuousWarehouseEnv, policy: str, seed: int) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    td = env.reset()
    delivered = torch.zeros(env.num_envs)
    for _ in range(env.config.max_steps):
        if policy == "scripted":
            td["agents", "action"] = scripted_actions(env)
        else:
            td["agents", "action"] = torch.randint(0, 6, (env.num_envs, env.n_agents), generator=generator)
        stepped, td = env.step_and_maybe_reset(td)
        delivered += stepped["next", "stats", "deliveries"].view(-1).float()
    return delivered


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--robots", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print("| policy | robots | episodes | deliveries per 200-step episode (mean ± std) |\n|---|---|---|---|")
    for policy in ("random", "scripted"):
        env = ContinuousWarehouseEnv(num_envs=args.episodes, n_robots=args.robots, seed=args.seed)
        delivered = run(env, policy, args.seed)
        print(f"| {policy} | {args.robots} | {args.episodes} | {delivered.mean():.2f} ± {delivered.std():.2f} |")


if __name__ == "__main__":
    main()
