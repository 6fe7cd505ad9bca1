"""Per-episode statistics from collected batches, and greedy evaluation."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.render import record_episode


class EpisodeTracker:
    """Accumulates team return and deliveries of the episodes running in each environment.

    Collector batches are ``[num_envs, T]`` and episodes span batches, so running totals are
    carried over; :meth:`update` returns the totals of the episodes that ended in the batch.
    """

    def __init__(self, num_envs: int):
        self.team_return = torch.zeros(num_envs)
        self.deliveries = torch.zeros(num_envs)

    def update(self, batch: TensorDictBase) -> dict[str, list[float]]:
        rewards = batch.get(("next", "agents", "reward")).sum((-2, -1)).cpu()  # [B, T]
        deliveries = batch.get(("next", "stats", "deliveries"))[..., 0].float().cpu()
        done = batch.get(("next", "done"))[..., 0].cpu()
        finished: dict[str, list[float]] = {"team_return": [], "deliveries": []}
        for t in range(rewards.shape[1]):  # a loop over time in the statistics, not in the env step
            self.team_return += rewards[:, t]
            self.deliveries += deliveries[:, t]
            ended = done[:, t]
            if ended.any():
                finished["team_return"] += self.team_return[ended].tolist()
                finished["deliveries"] += self.deliveries[ended].tolist()
                self.team_return[ended] = 0.0
                self.deliveries[ended] = 0.0
        return finished

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"team_return": self.team_return.clone(), "deliveries": self.deliveries.clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.team_return.copy_(state["team_return"])
        self.deliveries.copy_(state["deliveries"])


@torch.no_grad()
def evaluate_greedy(policy, env: RwareEnv, max_steps: int) -> dict[str, float]:
    """Run ``env.num_envs`` episodes of at most ``max_steps`` with the deterministic policy.

    Returns the mean team return (summed over agents and steps) and deliveries per episode.
    """
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = env.rollout(max_steps, policy, break_when_any_done=False)
    # Count each environment's first episode only (an inactivity limit may end it early).
    done = rollout.get(("next", "done"))[..., 0]
    first_episode = (done.long().cumsum(1) - done.long()) == 0  # [B, T]
    rewards = rollout.get(("next", "agents", "reward")).sum((-2, -1))
    team_return = (rewards * first_episode).sum(1)
    deliveries = (rollout.get(("next", "stats", "deliveries"))[..., 0] * first_episode).sum(1).float()
    return {"eval/team_return": float(team_return.mean()), "eval/team_return_std": float(team_return.std()),
            "eval/deliveries": float(deliveries.mean())}


@torch.no_grad()
def record_greedy_episode(policy, env: RwareEnv, path, max_steps: int):
    """Write one episode of the deterministic policy in ``env`` (one warehouse) to ``path`` (GIF/MP4)."""
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        return record_episode(env, path, policy=policy, max_steps=max_steps)
