"""Independent PPO on RWARE in one file: our batched warehouse and networks, TorchRL's IPPOLoss.

Read it top to bottom: the environment, the actor and critic, the loss and its advantage
estimator, the loop (collect -> advantages -> epochs of minibatch updates), and a greedy
evaluation at the end. No trainer of this project is used; what comes from us is

- ``warehouse_marl.envs.RwareEnv``: B warehouses stepped as tensors (a TorchRL ``EnvBase``), and
  ``EnvInfo``, which reads the agent group, shapes and action count from its specs;
- ``warehouse_marl.modules.make_agent_network``: one MLP shared by the agents (TorchRL's
  ``MultiAgentMLP`` after a one-hot agent id).

Everything else is TorchRL: ``ProbabilisticActor`` with ``MaskedCategorical``, ``IPPOLoss``,
``MultiAgentGAE`` and the ``Collector``.

    python examples/ippo_rware.py                       # the corridor warehouse, 256k frames (~1 min)
    python examples/ippo_rware.py --frames 2000000 --seed 1
    python examples/ippo_rware.py --task tiny-2ag --max-steps 500 --frames 10000000   # the main job's task

The default problem is the corridor of the learning tests: three shelves, one goal, two agents,
50-step episodes, where random play delivers about once in twenty episodes.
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
from torchrl.modules import MaskedCategorical, ProbabilisticActor
from torchrl.objectives.multiagent import IPPOLoss
from torchrl.objectives.value import MultiAgentGAE

from warehouse_marl.envs import EnvInfo, RwareEnv
from warehouse_marl.modules import make_agent_network

CORRIDOR = "x.x.x\n.....\n..g.."  # x shelf, . highway, g goal


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=256_000, help="environment steps to train on (default 256k)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--task", default="corridor", help="'corridor' or any RWARE task id (tiny-2ag, ...)")
    parser.add_argument("--max-steps", type=int, default=50, help="episode length (default 50)")
    parser.add_argument("--num-envs", type=int, default=256, help="warehouses stepped at once")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--epochs", type=int, default=4, help="passes over each collected batch")
    parser.add_argument("--minibatch-size", type=int, default=3200)
    parser.add_argument("--eval-episodes", type=int, default=64)
    return parser.parse_args(argv)


def make_env(args: argparse.Namespace, num_envs: int, seed: int) -> RwareEnv:
    """B warehouses with the action mask on: a toggle only where it picks up or puts down a shelf,
    a forward move only where one is possible (the project's default for PPO on tiny-2ag)."""
    task = {"task": "tiny-2ag", "layout": CORRIDOR, "request_queue_size": 2} if args.task == "corridor" else \
        {"task": args.task}
    return RwareEnv(**task, num_envs=num_envs, seed=seed, max_steps=args.max_steps, action_mask=True)


def greedy_team_return(env: RwareEnv, actor: ProbabilisticActor, episode_steps: int) -> float:
    """Mean team return (the agents' rewards summed) of one full episode in each of ``env``'s warehouses,
    taking each agent's most likely action."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = env.rollout(episode_steps, actor, break_when_any_done=False)
    return rollout["next", "agents", "reward"].sum((1, 2, 3)).mean().item()


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # no storage notices between the progress lines

    # 1. The environment: B warehouses in one TorchRL env. EnvInfo reads what the networks need.
    env = make_env(args, args.num_envs, seed=args.seed)
    info = EnvInfo.from_env(env)
    keys = info.keys  # keys.observation == ("agents", "observation"), and so on
    print(f"{env} | {info.n_agents} agents, observation {info.obs_shape}, {info.n_actions} actions")

    # 2. Actor and critic: one network shared by the agents, with a one-hot agent id.
    #    observation [B, n, 71] -> logits [B, n, 5] -> masked categorical -> action [B, n]
    actor = ProbabilisticActor(
        TensorDictModule(make_agent_network(info.obs_shape, info.n_actions, info.n_agents),
                         in_keys=[keys.observation], out_keys=[keys.logits]),
        in_keys={"logits": keys.logits, "mask": keys.action_mask}, out_keys=[keys.action],
        distribution_class=MaskedCategorical, return_log_prob=True, log_prob_key=keys.log_prob)
    #    observation [B, n, 71] -> value [B, n, 1]: each agent values its own observation (IPPO)
    critic = TensorDictModule(make_agent_network(info.obs_shape, 1, info.n_agents),
                              in_keys=[keys.observation], out_keys=[keys.state_value])

    # 3. The loss: clipped PPO per agent. Advantages come from MultiAgentGAE, which broadcasts the
    #    team-level done flags [B, 1] to the agents' rewards and values [B, n, 1]; a truncated episode
    #    (RWARE's time limit) bootstraps from the value of its last observation.
    loss = IPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.03, normalize_advantage=False)
    loss.set_keys(reward=keys.reward, action=keys.action, sample_log_prob=keys.log_prob, value=keys.state_value,
                  done="done", terminated="terminated")
    gae = MultiAgentGAE(gamma=0.99, lmbda=0.95, value_network=critic)
    gae.set_keys(reward=keys.reward, value=keys.state_value, done="done", terminated="terminated")
    optimiser = torch.optim.Adam(loss.parameters(), lr=args.lr)

    random_return = greedy_team_return(make_env(args, args.eval_episodes, seed=10_000 + args.seed), actor, args.max_steps)
    print(f"before training: greedy team return {random_return:.2f} per episode")

    # 4. The loop: collect one episode of every warehouse, compute advantages, then a few epochs of
    #    minibatch updates on the flattened batch [B * T] (the agent dimension stays inside each sample).
    frames_per_batch = args.num_envs * args.max_steps
    total_frames = math.ceil(args.frames / frames_per_batch) * frames_per_batch  # whole batches
    collector = Collector(env, actor, frames_per_batch=frames_per_batch, total_frames=total_frames,
                          auto_register_policy_transforms=False)
    frames, start = 0, time.perf_counter()
    for iteration, batch in enumerate(collector):
        with torch.no_grad():
            gae(batch)  # writes "advantage" and "value_target", per agent: [B, T, n, 1]
            # Standardise the advantages over the whole batch, but only when it holds a reward: a batch
            # without one carries no signal, and standardising it would blow the critic's noise up to
            # unit size (the project's algo.advantage_scaling=batch, see the benchmarks page).
            if batch["next", "agents", "reward"].ne(0).any():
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
            episodes = batch.numel() / args.max_steps
            collected = batch["next", "agents", "reward"].sum().item() / episodes
            print(f"frames {frames:>9,} | {frames / (time.perf_counter() - start):7,.0f} frames/s | "
                  f"team return {collected:5.2f} per episode (sampled actions)")
    collector.shutdown()
    minutes = (time.perf_counter() - start) / 60

    # 5. Greedy evaluation on fresh warehouses (another seed than training's).
    final = greedy_team_return(make_env(args, args.eval_episodes, seed=10_000 + args.seed), actor, args.max_steps)
    print(f"after {frames:,} frames ({minutes:.1f} min): greedy team return {final:.2f} per episode "
          f"(untrained: {random_return:.2f})")
    return {"frames": frames, "minutes": minutes, "untrained_return": random_return, "greedy_return": final}


if __name__ == "__main__":
    main()
