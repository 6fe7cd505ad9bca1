"""How a trained RWARE policy spends its agents' steps: what they carry, how often they pick up and
put down shelves, how often they deliver. Tells a plateaued run from a good one.

    python benchmarks/shelf_handling.py outputs/<run>                 # last checkpoint of a run
    python benchmarks/shelf_handling.py a/checkpoints/last.pt b --episodes 64

For each run, greedy and with sampled actions (policies with a distribution), over ``--episodes``
fresh warehouses of the run's task, one whole episode each: the share of agent-steps spent empty,
carrying a requested shelf and carrying one that is not (or no longer) requested, then per
episode and agent the pick-ups, put-downs and deliveries. A policy that has learned the task
spends its carrying time mostly on the way back from a delivery; one that picks up shelves
nobody asked for carries them around instead.
"""

from __future__ import annotations

import argparse
import platform

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from warehouse_marl.evaluate import restore_run

COLUMNS = ("run", "actions", "empty", "carrying requested", "carrying unrequested", "pick-ups", "put-downs",
           "deliveries")


def _rware_env(env):
    """The RWARE env under ``env``'s transforms (after a reset), or a clear exit for another family."""
    base = getattr(env, "base_env", env)
    if not hasattr(base, "get_state") or "agent_carrying" not in base.get_state().keys():
        raise SystemExit(f"shelf_handling: {type(base).__name__} is not an RWARE environment; this diagnostic "
                         "reads the warehouse state (agent_carrying, request_queue)")
    return base


@torch.no_grad()
def shelf_handling(policy, env, steps: int, exploration: ExplorationType) -> dict[str, float]:
    """Play one episode of ``steps`` in each of the env's warehouses; shares of agent-steps and per-agent counts."""
    td = env.reset()
    base = _rware_env(env)
    shares = torch.zeros(3)  # empty, carrying requested, carrying unrequested
    pick_ups = put_downs = deliveries = 0.0
    state = base.get_state()
    with set_exploration_type(exploration):
        for _ in range(steps):
            carrying, queue = state["agent_carrying"], state["request_queue"]  # [B, n], [B, R]
            requested = (carrying.unsqueeze(-1) == queue.unsqueeze(1)).any(-1)
            empty = carrying < 0
            shares += torch.stack([empty.sum(), (~empty & requested).sum(), (~empty & ~requested).sum()]).float()
            td = env.step(policy(td))
            state = base.get_state()  # the next step's state too: read once per step
            after = state["agent_carrying"]
            pick_ups += float(((carrying < 0) & (after >= 0)).sum())
            put_downs += float(((carrying >= 0) & (after < 0)).sum())
            deliveries += float(td.get(("next", "stats", "deliveries")).sum())
            td = step_mdp(td)
    agents = carrying.numel()  # warehouses x agents
    total = shares.sum()
    return {"empty": float(shares[0] / total), "carrying requested": float(shares[1] / total),
            "carrying unrequested": float(shares[2] / total), "pick-ups": pick_ups / agents,
            "put-downs": put_downs / agents, "deliveries": deliveries / agents}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run directories or checkpoint files")
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--threads", type=int, default=1)
    arguments = parser.parse_args()
    torch.set_num_threads(arguments.threads)
    print(f"machine: {platform.processor() or platform.machine()}, torch {torch.__version__}, "
          f"{arguments.episodes} episodes per row; shares of agent-steps, counts per episode and agent\n")
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for run in arguments.runs:
        config, assembly, env = restore_run(run, arguments.episodes, seed=arguments.seed)
        parts = assembly.parts
        modes = [("greedy", ExplorationType.DETERMINISTIC, parts.greedy_policy)]
        if parts.stochastic_policy:
            modes.append(("sampled", ExplorationType.RANDOM, parts.collection_policy))
        for name, exploration, policy in modes:
            row = shelf_handling(policy, env, assembly.family.episode_length(), exploration)
            cells = [run, name] + [f"{row[key]:.2f}" for key in COLUMNS[2:]]
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
