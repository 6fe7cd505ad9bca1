"""MAPPO on our RWARE from TorchRL parts alone: the env constructor is all this script takes from the project.

The actor is TorchRL's ``MultiAgentMLP`` (one MLP shared by the agents, each reading its own
observation) under a ``ProbabilisticActor`` with ``MaskedCategorical`` (only the actions the env's
action mask allows); the centralised critic is TorchRL's ``MLP`` on the global ``"state"`` with one
value per agent; the loss is TorchRL's ``MAPPOLoss`` with ``MultiAgentGAE``; the ``Collector`` runs
the env. What the script reads from the env, besides its specs, is what TorchRL's own multi-agent
wrappers offer too: ``env.group_map`` (the group key and its agents), ``env.max_steps`` (a batch
is one whole episode of every warehouse) and ``state_format="flat"`` (the state as one float32
vector ``[B, 6HW]``, which the critic's linear layers take as it is).

    python examples/torchrl_mappo_external.py                  # the corridor warehouse, 256k frames
    python examples/torchrl_mappo_external.py --frames 51200   # a one-minute look

The problem is the corridor of the learning tests: three shelves, one goal, two agents, 50-step
episodes, where random play delivers about once in twenty episodes.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, MaskedCategorical, MultiAgentMLP, ProbabilisticActor
from torchrl.objectives.multiagent import MAPPOLoss
from torchrl.objectives.value import MultiAgentGAE

from warehouse_marl.envs import RwareEnv

CORRIDOR = "x.x.x\n.....\n..g.."  # x shelf, . highway, g goal


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=256_000, help="environment steps to train on (default 256k)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-steps", type=int, default=50, help="episode length (default 50)")
    parser.add_argument("--num-envs", type=int, default=256, help="warehouses stepped at once")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--epochs", type=int, default=4, help="passes over each collected batch")
    parser.add_argument("--minibatch-size", type=int, default=3200)
    parser.add_argument("--eval-episodes", type=int, default=64)
    return parser.parse_args(argv)


def make_env(args: argparse.Namespace, num_envs: int, seed: int) -> RwareEnv:
    return RwareEnv("tiny-2ag", layout=CORRIDOR, request_queue_size=2, max_steps=args.max_steps, num_envs=num_envs,
                    seed=seed, action_mask=True, state_format="flat")


def greedy_team_return(env: RwareEnv, actor: ProbabilisticActor, group: str) -> float:
    """Mean team return of one whole episode (``env.max_steps`` steps) in each of ``env``'s warehouses,
    every agent taking its most likely allowed action."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = env.rollout(env.max_steps, actor, break_when_any_done=False)
    return rollout["next", group, "reward"].sum((1, 2, 3)).mean().item()


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    logging.getLogger("torchrl").setLevel(logging.WARNING)

    # 1. The env and the sizes read from it.
    env = make_env(args, args.num_envs, seed=args.seed)
    (group,) = env.group_map
    n_agents = len(env.group_map[group])
    obs_size = env.observation_spec[group, "observation"].shape[-1]
    n_actions = env.full_action_spec[group, "action"].space.n
    state_size = env.observation_spec["state"].shape[-1]
    key = lambda name: (group, name)  # noqa: E731  (the group's entries: ("agents", "observation"), ...)
    print(f"{group}: {env.group_map[group]} | observation {obs_size}, {n_actions} actions, state {state_size}, "
          f"{env.max_steps}-step episodes")

    # 2. The actor: observation [B, n, D] -> logits [B, n, A] -> an allowed action per agent, with its log-prob.
    actor = ProbabilisticActor(
        TensorDictModule(MultiAgentMLP(n_agent_inputs=obs_size, n_agent_outputs=n_actions, n_agents=n_agents,
                                       centralized=False, share_params=True, depth=2, num_cells=64,
                                       activation_class=torch.nn.ReLU),
                         in_keys=[key("observation")], out_keys=[key("logits")]),
        in_keys={"logits": key("logits"), "mask": key("action_mask")}, out_keys=[key("action")],
        distribution_class=MaskedCategorical, return_log_prob=True, log_prob_key=key("action_log_prob"))
    # 3. The centralised critic: the flat state [B, 6HW] -> one value per agent [B, n, 1].
    critic = TensorDictModule(
        torch.nn.Sequential(MLP(in_features=state_size, out_features=n_agents, depth=2, num_cells=128,
                                activation_class=torch.nn.ReLU), torch.nn.Unflatten(-1, (n_agents, 1))),
        in_keys=["state"], out_keys=[key("state_value")])

    # 4. The loss and the advantages (per agent, over each agent's own rewards).
    loss = MAPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.03, normalize_advantage=False)
    loss.set_keys(reward=key("reward"), action=key("action"), sample_log_prob=key("action_log_prob"),
                  value=key("state_value"), done="done", terminated="terminated")
    gae = MultiAgentGAE(gamma=0.99, lmbda=0.95, value_network=critic)
    gae.set_keys(reward=key("reward"), value=key("state_value"), done="done", terminated="terminated")
    optimiser = torch.optim.Adam(loss.parameters(), lr=args.lr)

    evaluation_env = make_env(args, args.eval_episodes, seed=10_000 + args.seed)
    untrained = greedy_team_return(evaluation_env, actor, group)
    print(f"before training: greedy team return {untrained:.2f} per episode")

    # 5. Collect one episode of every warehouse, then a few epochs of minibatch updates on it.
    frames_per_batch = args.num_envs * env.max_steps
    total_frames = math.ceil(args.frames / frames_per_batch) * frames_per_batch
    collector = Collector(env, actor, frames_per_batch=frames_per_batch, total_frames=total_frames,
                          auto_register_policy_transforms=False)
    frames, start = 0, time.perf_counter()
    for iteration, batch in enumerate(collector):
        with torch.no_grad():
            gae(batch)  # "advantage" and "value_target" [B, T, n, 1]
            if batch["next", group, "reward"].ne(0).any():  # (all zero until the first delivery)
                advantage = batch["advantage"]
                batch["advantage"] = (advantage - advantage.mean()) / advantage.std().clamp_min(1e-8)
        flat = batch.reshape(-1)
        for _ in range(args.epochs):
            for index in torch.randperm(flat.numel()).split(args.minibatch_size):
                terms = loss(flat[index])
                total = terms["loss_objective"] + terms["loss_critic"] + terms["loss_entropy"]
                optimiser.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
                optimiser.step()
        collector.update_policy_weights_()
        frames += batch.numel()
        if iteration % 5 == 0 or frames >= total_frames:
            collected = batch["next", group, "reward"].sum().item() * env.max_steps / batch.numel()
            print(f"frames {frames:>9,} | {frames / (time.perf_counter() - start):7,.0f} frames/s | "
                  f"team return {collected:5.2f} per episode (sampled actions)")
    collector.shutdown()
    minutes = (time.perf_counter() - start) / 60

    # 6. Greedy evaluation on fresh warehouses.
    final = greedy_team_return(evaluation_env, actor, group)
    print(f"after {frames:,} frames ({minutes:.1f} min): greedy team return {final:.2f} per episode "
          f"(untrained: {untrained:.2f})")
    return {"frames": frames, "minutes": minutes, "untrained_return": untrained, "greedy_return": final}


if __name__ == "__main__":
    main()
