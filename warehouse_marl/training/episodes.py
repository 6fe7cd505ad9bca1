"""Per-episode statistics from collected batches, greedy evaluation and episode videos, for any env.

What is counted comes from the seam: the team reward is the env family's reduction of the agents'
rewards (``EnvInfo.team_reward``), and the family's declared statistics (``("stats", name)``,
``[*B, 1]`` per step) are summed per episode next to it. ``agent_return`` is the team return
divided by the number of agents (the unit of papers that report the mean over agents).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from warehouse_marl.envs.keys import STATS
from warehouse_marl.envs.spec_info import EnvInfo
from warehouse_marl.envs.video import record_episode  # noqa: F401  (one episode video: envs.video)


def _per_step(batch: TensorDictBase, env: EnvInfo, stats: Sequence[str]) -> dict[str, torch.Tensor]:
    """Team reward and statistics of every step, ``[*B]`` each."""
    values = {"team_return": env.team_reward(batch.get(("next",) + env.keys.reward))[..., 0]}
    for name in stats:
        values[name] = batch.get(("next", STATS, name))[..., 0].float()
    return values


class EpisodeTracker:
    """Accumulates the team return and statistics of the episodes running in each environment.

    Collector batches are ``[num_envs, T]`` and episodes span batches, so running totals are
    carried over; :meth:`update` returns the totals of the episodes that ended in the batch. A new
    collector resets every env, so a new tracker goes with it (a resumed run starts from zeros).

    Why not TorchRL's ``RewardSum`` transform: it sums only entries of the env's reward spec and
    raises a ValueError for the families' statistics (``("stats", "deliveries")`` …), which need the
    same per-episode sums, so it would take RewardSum for the return plus this class for the
    statistics. Cost measured on the default run's batches (512 envs x 50 steps, 2 cores, load 5-8):
    ``update`` took 11-18 ms per batch, about 1 % of the 1.2-1.4 s collection; a RewardSum on the
    agents' reward changed collection time by less than that load's noise (-12 % .. +17 %).
    """

    def __init__(self, num_envs: int, env: EnvInfo, stats: Sequence[str] = ()):
        self.env, self.stats = env, tuple(stats)
        self.totals = {name: torch.zeros(num_envs) for name in ("team_return", *self.stats)}

    def update(self, batch: TensorDictBase) -> dict[str, list[float]]:
        """Add ``batch`` (``[num_envs, T]``, ``("next", "done")`` marking episode ends) to the running
        totals; returns ``{"team_return": [...], <stat>: [...]}``, one value per episode that ended."""
        steps = {name: value.cpu() for name, value in _per_step(batch, self.env, self.stats).items()}  # [B, T]
        done = batch.get(("next", "done"))[..., 0].cpu()
        finished: dict[str, list[float]] = {name: [] for name in self.totals}
        for t in range(done.shape[1]):  # a loop over time in the statistics, not in the env step
            ended = done[:, t]
            for name, total in self.totals.items():
                total += steps[name][:, t]
                if ended.any():
                    finished[name] += total[ended].tolist()
                    total[ended] = 0.0
        return finished


class PolicyTimer:
    """Wall time spent inside ``policy``'s calls while the context is open (``seconds``), measured by a
    forward pre-hook and a forward hook on the module, so the policy object the env calls is the caller's
    own (a wrapper would hide the module's attributes from TorchRL's rollout)."""

    def __init__(self, policy: torch.nn.Module):
        self.policy, self.seconds, self._started, self._handles = policy, 0.0, None, []

    def __enter__(self) -> PolicyTimer:
        if isinstance(self.policy, torch.nn.Module):
            self._handles = [self.policy.register_forward_pre_hook(self._start),
                             self.policy.register_forward_hook(self._stop)]
        return self

    def __exit__(self, *exc) -> None:
        for handle in self._handles:
            handle.remove()
        self._handles = []

    def _start(self, *args) -> None:
        self._started = time.perf_counter()

    def _stop(self, *args) -> None:
        if self._started is not None:
            self.seconds += time.perf_counter() - self._started
            self._started = None


@torch.no_grad()
def run_episodes(policy, env: EnvBase, info: EnvInfo, max_steps: int, stats: Sequence[str] = (),
                 prefix: str = "eval", exploration: ExplorationType = ExplorationType.DETERMINISTIC) -> dict[str, float]:
    """Run ``env.batch_size[0]`` episodes of at most ``max_steps`` with ``policy`` acting under
    ``exploration`` (``DETERMINISTIC``: greedy / distribution mode; ``RANDOM``: sampled actions).

    Returns ``<prefix>/team_return`` (mean over episodes; ``_std`` its spread), ``agent_return``
    (team / n_agents) and the mean of every statistic per episode. Only each environment's first
    episode counts (an early end must not start a second one that is cut short). ``<prefix>/ms_per_step``
    is the policy's inference time per env-step of one environment: wall time inside the policy's calls
    (the whole batch of environments at once) over the environments' steps, ``env.batch_size[0]`` per
    call (the unit of the planner's ``planner/ms_per_step``); env stepping is not in it. Only for a
    policy that is a ``torch.nn.Module`` (every algorithm's is).
    """
    with set_exploration_type(exploration), PolicyTimer(policy) as timer:
        rollout = env.rollout(max_steps, policy, break_when_any_done=False)
    done = rollout.get(("next", "done"))[..., 0]
    first_episode = ((done.long().cumsum(1) - done.long()) == 0).float()  # [B, T]
    totals = {name: (value * first_episode).sum(1) for name, value in _per_step(rollout, info, stats).items()}
    team = totals.pop("team_return")
    results = {f"{prefix}/team_return": float(team.mean()), f"{prefix}/team_return_std": float(team.std()),
               f"{prefix}/agent_return": float(team.mean()) / info.n_agents}
    results.update({f"{prefix}/{name}": float(total.mean()) for name, total in totals.items()})
    if isinstance(policy, torch.nn.Module):
        results[f"{prefix}/ms_per_step"] = 1000 * timer.seconds / max(done.numel(), 1)
    return results


def evaluate_policy(parts, env: EnvBase, info: EnvInfo, max_steps: int, stats: Sequence[str] = (),
                    sampled: bool = True) -> dict[str, float]:
    """:func:`run_episodes` of ``parts.greedy_policy`` acting greedily (``eval/…``) and, when ``parts`` says the
    policy is stochastic (``AlgorithmParts.stochastic_policy``) and ``sampled``, the same policy with
    sampled actions (``eval_sampled/…``) on the same env (reset again, so the same start states)."""
    results = run_episodes(parts.greedy_policy, env, info, max_steps, stats)
    if sampled and parts.stochastic_policy:
        results.update(run_episodes(parts.greedy_policy, env, info, max_steps, stats, prefix="eval_sampled",
                                    exploration=ExplorationType.RANDOM))
    return results
