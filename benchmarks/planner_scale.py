"""The centralised planner (``algo=planner``) up the scale ladder, against the travel-distance bound.

For every rung of ``LADDER_TASKS``: ``--episodes`` 500-step episodes (``--num-envs`` warehouses stepped
together, the planner's own loop over them included in its time), the greedy planner built by the
registry exactly as ``algo=planner`` builds it, run through TorchRL's ``rollout`` with the
``InitTracker`` it asks for. Prints deliveries per episode, deliveries per robot-step, that figure as a
fraction of ``planning.travel_bound``, the share of robot-episodes stranded (no progress for
``stranded_steps``), searches and planning wall time per env-step, and a markdown table; then where a
delivery cycle's steps go: the mean delivery leg (pick-up to goal), return leg (goal to drop) and empty
leg (drop to the next pick-up), each beside its conflict-free length (what the same robot would take
alone from the same state), read from the rollout's observations and rewards.

    python benchmarks/planner_scale.py                       # every rung, 1 episode each (~15 min loaded)
    python benchmarks/planner_scale.py --tasks scale-128ag --episodes 2
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch
from torchrl.envs import Compose, TransformedEnv

from warehouse_marl.algorithms import build_algorithm
from warehouse_marl.algorithms.planner import PlannerSettings
from warehouse_marl.algorithms.planning import Floor, travel_bound
from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.rware.tasks import LADDER_TASKS, task_layout, task_parameters
from warehouse_marl.envs.spec_info import EnvInfo


def cycle_legs(rollout, floor: Floor) -> dict[str, tuple[float, float]]:
    """Mean (steps taken, conflict-free steps) of the delivery, return and empty legs in ``rollout``
    ``[B, T]`` (FLATTENED observations with map coordinates; INDIVIDUAL rewards mark who delivered)."""
    observation = rollout["agents", "observation"].numpy()  # [B, T, n, D]
    cells = (observation[..., 1] * floor.width + observation[..., 0]).round().astype(int)
    headings, carrying = observation[..., 3:7].argmax(-1), observation[..., 2] > 0.5
    delivered = rollout["next", "agents", "reward"].numpy()[..., 0] > 0  # during step t: seen at t + 1
    legs = {"delivery": [], "return": [], "empty": []}
    for env_index, robot in np.ndindex(*cells.shape[::2]):
        last = None  # (event, t, cell, heading)
        for t in range(1, cells.shape[1]):
            event = ("pick" if carrying[env_index, t, robot] and not carrying[env_index, t - 1, robot] else
                     "drop" if carrying[env_index, t - 1, robot] and not carrying[env_index, t, robot] else
                     "deliver" if delivered[env_index, t - 1, robot] else None)
            if event is None:
                continue
            cell, heading = int(cells[env_index, t, robot]), int(headings[env_index, t, robot])
            if last is not None:
                kind, start, from_cell, from_heading = last
                if (kind, event) == ("pick", "deliver"):
                    alone = floor.loaded_estimate(floor.loaded_distance(cell), from_cell, from_heading)
                    legs["delivery"].append((t - start, alone))
                elif (kind, event) == ("deliver", "drop"):  # + the drop itself
                    alone = floor.loaded_estimate(floor.loaded_distance(cell), from_cell, from_heading) + 1
                    legs["return"].append((t - start, alone))
                elif (kind, event) == ("drop", "pick"):  # + the pick-up itself
                    legs["empty"].append((t - start, floor.free_estimate(from_cell, from_heading, cell) + 1))
            last = (event, t, cell, heading)
    return {name: tuple(np.mean(values, 0)) if values else (float("nan"),) * 2 for name, values in legs.items()}


def measure(task: str, episodes: int, num_envs: int, seed: int = 0) -> dict:
    base = RwareEnv(task, num_envs=num_envs, seed=seed)
    parts = build_algorithm("planner", EnvInfo.from_env(base), PlannerSettings(num_envs=num_envs,
                                                                             frames_per_batch=num_envs), None)
    env = TransformedEnv(base, Compose(*parts.env_transforms()))
    policy, steps = parts.greedy_policy, base.config.max_steps
    deliveries, rollouts, started = 0.0, [], time.perf_counter()
    for _ in range(episodes // num_envs or 1):
        rollout = env.rollout(steps, policy, break_when_any_done=False)
        deliveries += float(rollout["next", "stats", "deliveries"].sum())
        rollouts.append(rollout)
    wall = time.perf_counter() - started
    legs = cycle_legs(torch.cat(rollouts, 0), Floor.from_layout(task_layout(task)))
    counted = (episodes // num_envs or 1) * num_envs
    stats = policy.counters()  # the last episode's plans are still running: counted once, as they stand
    params = task_parameters(task)
    bound = travel_bound(task_layout(task), params["n_agents"], params["request_queue_size"], steps)
    per_episode = deliveries / counted
    per_robot_step = per_episode / (steps * base.n_agents)
    return {"task": task, "robots": base.n_agents, "episodes": counted, "per_episode": per_episode,
            "per_robot_step": per_robot_step, "bound": bound.per_robot_step, "fraction": per_robot_step / bound.per_robot_step,
            "stranded": stats["planner/stranded_fraction"], "ms_per_step": stats["planner/ms_per_step"],
            "searches": stats["planner/searches_per_step"], "failed": stats["planner/failed_searches_per_step"],
            "wall_s": wall, **{f"{name}_leg": float(taken) for name, (taken, _) in legs.items()},
            **{f"{name}_alone": float(alone) for name, (_, alone) in legs.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="*", default=list(LADDER_TASKS))
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--num-envs", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(1)
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor() or platform.machine()
    print(f"machine: {cpu}; load average {open('/proc/loadavg').read().split()[:3]}", flush=True)
    rows = []
    for task in args.tasks:
        row = measure(task, args.episodes, args.num_envs)
        rows.append(row)
        print({key: round(value, 4) if isinstance(value, float) else value for key, value in row.items()}, flush=True)
    print("\n| task | robots | episodes | deliveries / episode | deliveries / robot-step | bound | of the bound | "
          "stranded | searches / step | planning ms / env-step |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| `{r['task']}` | {r['robots']} | {r['episodes']} | {r['per_episode']:.1f} | {r['per_robot_step']:.4f} | "
              f"{r['bound']:.4f} | {100 * r['fraction']:.1f} % | {100 * r['stranded']:.1f} % | {r['searches']:.2f} | "
              f"{r['ms_per_step']:.1f} |")
    print("\n| task | delivery leg (alone) | return leg (alone) | empty leg (alone) | robot-steps per delivery |")
    print("|---|---|---|---|---|")
    for r in rows:
        cycle = 1 / max(r["per_robot_step"], 1e-9)  # robot-steps per delivery
        print(f"| `{r['task']}` | " + " | ".join(f"{r[name + '_leg']:.1f} ({r[name + '_alone']:.1f})"
                                               for name in ("delivery", "return", "empty")) + f" | {cycle:.1f} |")


if __name__ == "__main__":
    main()
