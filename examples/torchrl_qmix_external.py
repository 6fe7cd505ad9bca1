"""QMIX on our RWARE from TorchRL parts alone, as a user of another TorchRL-based library would write it.

The only thing imported from this project is the env constructor, ``RwareEnv``; every other piece is
TorchRL's: ``MultiAgentMLP`` (one MLP shared by the agents), ``QValueModule`` and ``EGreedyModule``,
TorchRL's own ``QMixer`` (one-layer hypernetworks), ``QMixerLoss``, ``HardUpdate``, a replay buffer
and the ``Collector``. What the script reads from the env is what TorchRL's multi-agent wrappers
(``VmasEnv``, ``PettingZooWrapper``) offer too:

- ``env.group_map``: ``{"agents": ["agent_0", "agent_1"]}``, the group key and its agents;
- ``env.max_steps``: the episode length (the evaluation runs one whole episode);
- ``state_format="flat"``: the global ``"state"`` as one float32 vector ``[B, 6HW]``, which
  ``QMixer``'s linear hypernetworks take as they are (the default grid is ``[B, 6, H, W]`` uint8);
- the specs, for the sizes of the networks. The ``("stats", ...)`` counters in the observation
  spec (``env.info_keys``) are never fed to a network: every module names its ``in_keys``.

    python examples/torchrl_qmix_external.py                  # the corridor warehouse, 250k frames (~2-6 min)
    python examples/torchrl_qmix_external.py --frames 20000   # a one-minute look

The problem is the corridor of the learning tests: three shelves, one goal, two agents, 50-step
episodes, where random play delivers about once in twenty episodes. TorchRL's ``QMixer`` (one-layer
hypernetworks) and agents without an id learn it slowly: greedy team return 0.28 after 250k frames
(seed 1), where ``examples/qmix_rware.py`` with this project's two-layer mixer reaches 4.72 after 300k
(docs/examples.md).
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import EGreedyModule, MultiAgentMLP, QMixer, QValueModule
from torchrl.objectives import HardUpdate, ValueEstimators
from torchrl.objectives.multiagent import QMixerLoss

from warehouse_marl.envs import RwareEnv

CORRIDOR = "x.x.x\n.....\n..g.."  # x shelf, . highway, g goal


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=250_000, help="environment steps to train on (default 250k)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-steps", type=int, default=50, help="episode length (default 50)")
    parser.add_argument("--num-envs", type=int, default=128, help="warehouses stepped at once")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--eps-anneal-frames", type=int, default=120_000, help="frames over which ε goes 1 -> 0.05")
    parser.add_argument("--batch-size", type=int, default=1024, help="transitions per update")
    parser.add_argument("--eval-episodes", type=int, default=64)
    return parser.parse_args(argv)


def make_env(args: argparse.Namespace, num_envs: int, seed: int) -> RwareEnv:
    return RwareEnv("tiny-2ag", layout=CORRIDOR, request_queue_size=2, max_steps=args.max_steps, num_envs=num_envs,
                    seed=seed, action_mask=True, state_format="flat")


def greedy_team_return(env: RwareEnv, policy: TensorDictSequential, group: str) -> float:
    """Mean team return of one whole episode (``env.max_steps`` steps) in each of ``env``'s warehouses."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = env.rollout(env.max_steps, policy, break_when_any_done=False)
    return rollout["next", group, "reward"].sum((1, 2, 3)).mean().item()


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    logging.getLogger("torchrl").setLevel(logging.WARNING)

    # 1. The env and the sizes read from it: the group and its agents, an agent's observation and
    #    actions, the flat state.
    env = make_env(args, args.num_envs, seed=args.seed)
    (group,) = env.group_map
    n_agents = len(env.group_map[group])
    obs_size = env.observation_spec[group, "observation"].shape[-1]
    n_actions = env.full_action_spec[group, "action"].space.n
    state_shape = env.observation_spec["state"].shape[1:]
    key = lambda name: (group, name)  # noqa: E731  (the group's entries: ("agents", "observation"), ...)
    print(f"{group}: {env.group_map[group]} | observation {obs_size}, {n_actions} actions, state {list(state_shape)}, "
          f"{env.max_steps}-step episodes")

    # 2. Agents: one MLP shared by all, observation [B, n, D] -> Q-values [B, n, A]; the greedy allowed
    #    action and its value; ε-greedy among the allowed actions for collection.
    agents = MultiAgentMLP(n_agent_inputs=obs_size, n_agent_outputs=n_actions, n_agents=n_agents, centralized=False,
                           share_params=True, depth=2, num_cells=64, activation_class=torch.nn.ReLU)
    q_network = TensorDictSequential(
        TensorDictModule(agents, in_keys=[key("observation")], out_keys=[key("action_value")]),
        QValueModule(action_space="categorical", action_value_key=key("action_value"),
                     action_mask_key=key("action_mask"),
                     out_keys=[key("action"), key("action_value"), key("chosen_action_value")]))
    exploration = EGreedyModule(env.full_action_spec[key("action")], eps_init=1.0, eps_end=0.05,
                                annealing_num_steps=args.eps_anneal_frames, action_key=key("action"),
                                action_mask_key=key("action_mask"))

    # 3. TorchRL's QMixer: chosen values [B, n, 1] and the flat state [B, 6HW] -> Q_tot [B, 1].
    mixer = TensorDictModule(QMixer(state_shape=state_shape, mixing_embed_dim=32, n_agents=n_agents, device="cpu"),
                             in_keys=[key("chosen_action_value"), "state"], out_keys=["chosen_action_value"])

    # 4. The loss (TD(0) on Q_tot against target copies refreshed every 50 updates) and the replay.
    loss = QMixerLoss(q_network, mixer, delay_value=True, action_space="categorical")
    loss.set_keys(action_value=key("action_value"), local_value=key("chosen_action_value"),
                  global_value="chosen_action_value", action=key("action"))
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
    target_update = HardUpdate(loss, value_network_update_interval=50)
    optimiser = torch.optim.Adam(loss.parameters(), lr=args.lr)
    replay = TensorDictReplayBuffer(storage=LazyTensorStorage(100_000), batch_size=args.batch_size)

    evaluation_env = make_env(args, args.eval_episodes, seed=10_000 + args.seed)
    untrained = greedy_team_return(evaluation_env, q_network, group)
    print(f"before training: greedy team return {untrained:.2f} per episode")

    # 5. Collect 10 steps of every warehouse, store them with the team's reward at ("next", "reward")
    #    (QMixerLoss regresses Q_tot onto one reward), update 4 times.
    frames_per_batch = args.num_envs * 10
    total_frames = math.ceil(args.frames / frames_per_batch) * frames_per_batch
    collector = Collector(env, TensorDictSequential(q_network, exploration), frames_per_batch=frames_per_batch,
                          total_frames=total_frames, auto_register_policy_transforms=False)
    frames, start = 0, time.perf_counter()
    for iteration, batch in enumerate(collector):
        batch = batch.reshape(-1)
        batch["next", "reward"] = batch["next", group, "reward"].sum(-2)
        replay.extend(batch)
        exploration.step(batch.numel())
        for _ in range(4):
            td_loss = loss(replay.sample())["loss"]
            optimiser.zero_grad()
            td_loss.backward()
            torch.nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
            optimiser.step()
            target_update.step()
        collector.update_policy_weights_()
        frames += batch.numel()
        if iteration % 25 == 0 or frames >= total_frames:
            collected = batch["next", "reward"].sum().item() * env.max_steps / batch.numel()
            print(f"frames {frames:>9,} | {frames / (time.perf_counter() - start):7,.0f} frames/s | "
                  f"ε {exploration.eps.item():.2f} | TD loss {td_loss.item():.4f} | "
                  f"team return {collected:5.2f} per episode (ε-greedy)")
    collector.shutdown()
    minutes = (time.perf_counter() - start) / 60

    # 6. Greedy evaluation on fresh warehouses.
    final = greedy_team_return(evaluation_env, q_network, group)
    print(f"after {frames:,} frames ({minutes:.1f} min): greedy team return {final:.2f} per episode "
          f"(untrained: {untrained:.2f})")
    return {"frames": frames, "minutes": minutes, "untrained_return": untrained, "greedy_return": final}


if __name__ == "__main__":
    main()
