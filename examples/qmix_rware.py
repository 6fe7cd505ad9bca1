"""QMIX on RWARE in one file: our batched warehouse, agent network and mixer, TorchRL's QMixerLoss.

Read it top to bottom: the environment, the agents' Q-network and ε-greedy exploration, the
monotonic mixer over the global state, the loss with its target network, the loop (collect ->
store -> sample -> update), and a greedy evaluation at the end. No trainer of this project is
used; what comes from us is

- ``warehouse_marl.envs.RwareEnv``: B warehouses stepped as tensors, with the global ``"state"``
  grid ``[B, 6, H, W]`` the mixer reads, and ``EnvInfo``, which reads shapes and keys from its specs;
- ``warehouse_marl.modules.make_agent_network``: one MLP shared by the agents (with a one-hot id);
- ``warehouse_marl.modules.MonotonicMixer``: QMIX's mixer with 2-layer hypernetworks (TorchRL's
  ``QMixer`` has 1-layer ones), a TorchRL ``Mixer``, so ``QMixerLoss`` takes it as it is.

Everything else is TorchRL: ``QValueModule`` and ``EGreedyModule`` (both choosing among the actions
the env's action mask allows), ``QMixerLoss``, ``HardUpdate``, the replay buffer and the ``Collector``.

    python examples/qmix_rware.py                       # the corridor warehouse, 300k frames (~2-4 min)
    python examples/qmix_rware.py --frames 600000 --seed 1

The default problem is the corridor of the learning tests: three shelves, one goal, two agents,
50-step episodes, where random play delivers about once in twenty episodes. The project's own
QMIX (``warehouse-marl-train algo=qmix``) adds double Q-learning, n-step targets and GRU agents
trained on sequences (``model=gru``).
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import EGreedyModule, QValueModule
from torchrl.objectives import HardUpdate, ValueEstimators
from torchrl.objectives.multiagent import QMixerLoss

from warehouse_marl.envs import EnvInfo, RwareEnv
from warehouse_marl.modules import MonotonicMixer, make_agent_network

CORRIDOR = "x.x.x\n.....\n..g.."  # x shelf, . highway, g goal


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=300_000, help="environment steps to train on (default 300k)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--task", default="corridor", help="'corridor' or any RWARE task id (tiny-2ag, ...)")
    parser.add_argument("--max-steps", type=int, default=50, help="episode length (default 50)")
    parser.add_argument("--num-envs", type=int, default=128, help="warehouses stepped at once")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--eps-anneal-frames", type=int, default=150_000, help="frames over which ε goes 1 -> 0.05")
    parser.add_argument("--batch-size", type=int, default=1024, help="transitions per update")
    parser.add_argument("--updates-per-batch", type=int, default=4, help="updates per collected batch (10 steps of every warehouse)")
    parser.add_argument("--eval-episodes", type=int, default=64)
    return parser.parse_args(argv)


def make_env(args: argparse.Namespace, num_envs: int, seed: int) -> RwareEnv:
    """B warehouses with the action mask on (a toggle only where it picks up or puts down a shelf, a forward
    move only where one is possible); ``include_state`` (the default) adds the ``"state"`` grid for the mixer."""
    task = {"task": "tiny-2ag", "layout": CORRIDOR, "request_queue_size": 2} if args.task == "corridor" else \
        {"task": args.task}
    return RwareEnv(**task, num_envs=num_envs, seed=seed, max_steps=args.max_steps, action_mask=True)


def with_team_reward(batch: TensorDictBase) -> TensorDictBase:
    """QMixerLoss regresses Q_tot onto one team reward at ("next", "reward") [*B, 1]: the agents' sum."""
    batch["next", "reward"] = batch["next", "agents", "reward"].sum(-2)
    return batch


def greedy_team_return(env: RwareEnv, policy: TensorDictSequential, episode_steps: int) -> float:
    """Mean team return of one full episode in each of ``env``'s warehouses, every agent taking its
    highest-valued action."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = env.rollout(episode_steps, policy, break_when_any_done=False)
    return rollout["next", "agents", "reward"].sum((1, 2, 3)).mean().item()


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # no storage notices between the progress lines

    # 1. The environment and what the networks need to know about it.
    env = make_env(args, args.num_envs, seed=args.seed)
    info = EnvInfo.from_env(env)
    keys = info.keys
    print(f"{env} | {info.n_agents} agents, observation {info.obs_shape}, state {info.state_shape}")

    # 2. The agents' Q-network, shared by the agents: observation [B, n, 71] -> Q-values [B, n, 5];
    #    QValueModule takes the greedy allowed action [B, n] and its value [B, n, 1] ("chosen_action_value").
    q_network = TensorDictSequential(
        TensorDictModule(make_agent_network(info.obs_shape, info.n_actions, info.n_agents),
                         in_keys=[keys.observation], out_keys=[keys.action_value]),
        QValueModule(action_space="categorical", action_value_key=keys.action_value, action_mask_key=keys.action_mask,
                     out_keys=[keys.action, keys.action_value, keys.chosen_action_value]))
    #    ε-greedy on top for collection (random actions among the allowed ones); ε falls linearly with the
    #    frames it is stepped by.
    exploration = EGreedyModule(env.full_action_spec[keys.action], eps_init=1.0, eps_end=0.05,
                                annealing_num_steps=args.eps_anneal_frames, action_key=keys.action,
                                action_mask_key=keys.action_mask)

    # 3. The mixer: the agents' chosen values [B, n, 1] and the state [B, 6, H, W] -> Q_tot [B, 1], monotonic
    #    in every agent's value (hypernetworks of the state give it non-negative weights).
    mixer = TensorDictModule(MonotonicMixer(info.state_shape, info.n_agents, hypernet_layers=2),
                             in_keys=[keys.chosen_action_value, "state"], out_keys=["chosen_action_value"])

    # 4. The loss: TD(0) on Q_tot, with target copies of the Q-network and mixer (delay_value=True)
    #    refreshed every 50 updates.
    loss = QMixerLoss(q_network, mixer, delay_value=True, action_space="categorical")
    loss.set_keys(action_value=keys.action_value, local_value=keys.chosen_action_value,
                  global_value="chosen_action_value", action=keys.action)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
    target_update = HardUpdate(loss, value_network_update_interval=50)
    optimiser = torch.optim.Adam(loss.parameters(), lr=args.lr)
    replay = TensorDictReplayBuffer(storage=LazyTensorStorage(100_000), batch_size=args.batch_size)

    random_return = greedy_team_return(make_env(args, args.eval_episodes, seed=10_000 + args.seed), q_network,
                                       args.max_steps)
    print(f"before training: greedy team return {random_return:.2f} per episode")

    # 5. The loop: collect 10 steps of every warehouse with ε-greedy actions, store the transitions
    #    (flattened to [B * 10]), then a few updates on batches sampled from everything stored.
    frames_per_batch = args.num_envs * 10
    total_frames = math.ceil(args.frames / frames_per_batch) * frames_per_batch  # whole batches
    collector = Collector(env, TensorDictSequential(q_network, exploration), frames_per_batch=frames_per_batch,
                          total_frames=total_frames, auto_register_policy_transforms=False)
    frames, start = 0, time.perf_counter()
    for iteration, batch in enumerate(collector):
        batch = with_team_reward(batch.reshape(-1))
        replay.extend(batch)
        exploration.step(batch.numel())
        for _ in range(args.updates_per_batch):
            td_loss = loss(replay.sample())["loss"]
            optimiser.zero_grad()
            td_loss.backward()
            torch.nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
            optimiser.step()
            target_update.step()
        collector.update_policy_weights_()
        frames += batch.numel()
        if iteration % 25 == 0 or frames >= total_frames:
            collected = batch["next", "reward"].sum().item() * args.max_steps / args.num_envs / 10
            print(f"frames {frames:>9,} | {frames / (time.perf_counter() - start):7,.0f} frames/s | "
                  f"ε {exploration.eps.item():.2f} | TD loss {td_loss.item():.4f} | "
                  f"team return {collected:5.2f} per episode (ε-greedy)")
    collector.shutdown()
    minutes = (time.perf_counter() - start) / 60

    # 6. Greedy evaluation on fresh warehouses: the Q-network alone, no exploration.
    final = greedy_team_return(make_env(args, args.eval_episodes, seed=10_000 + args.seed), q_network,
                               args.max_steps)
    print(f"after {frames:,} frames ({minutes:.1f} min): greedy team return {final:.2f} per episode "
          f"(untrained: {random_return:.2f})")
    return {"frames": frames, "minutes": minutes, "untrained_return": random_return, "greedy_return": final}


if __name__ == "__main__":
    main()
