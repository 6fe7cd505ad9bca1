"""The PettingZoo :class:`~pettingzoo.ParallelEnv` side shared by the adapters over our batched envs.

An adapter wraps one copy (``num_envs=1``) of a batched warehouse env
(:class:`~warehouse_marl.envs.batched.BatchedWarehouseEnv`) whose agents sit in one group
``"agents"``: it names the agents, checks agent names and action dicts, steps the env with
``[1, n, ...]`` actions and turns what it observes into PettingZoo's per-agent dicts. A family's
adapter (``envs/<family>/pettingzoo_env.py``) supplies only its spaces and how one agent's action is
checked (:meth:`BatchedParallelEnv._checked_action`).

The adapter drives the env's TensorDict-free :meth:`~warehouse_marl.envs.batched.BatchedWarehouseEnv.advance`
and :meth:`~warehouse_marl.envs.batched.BatchedWarehouseEnv.restart` (the same rules and generator
as ``step`` / ``reset``): at one warehouse, building the step's TensorDicts and TorchRL's step
bookkeeping took about a third of a PettingZoo step (``benchmarks/README.md``). Actions are checked
here, per agent, so the env's own batch-level check is skipped.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
import torch
from pettingzoo import ParallelEnv

from warehouse_marl.envs.batched import BatchedWarehouseEnv

RENDER_MODES = ("rgb_array",)


def check_single_copy(render_mode: str | None, overrides: dict, adapter: str, batched: str) -> None:
    """Refuse a render mode other than None / ``"rgb_array"`` and ``num_envs`` other than 1 (popped)."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"Unsupported render_mode {render_mode!r}; valid choices: None, {list(RENDER_MODES)}")
    if overrides.pop("num_envs", 1) != 1:
        raise ValueError(f"{adapter} wraps exactly one warehouse (num_envs=1); use {batched} for batches")


class BatchedParallelEnv(ParallelEnv):
    """PettingZoo ParallelEnv over copy 0 of a batched TorchRL env (``num_envs=1``).

    Subclasses set ``observation_spaces`` / ``action_spaces`` (dicts keyed by agent) and implement
    :meth:`_checked_action`; they may override :meth:`_observations` and :meth:`_infos`.

    Args:
        env: the batched env, ``num_envs=1``, agents in the ``"agents"`` group.
        agent_prefix: agents are named ``f"{agent_prefix}_{i}"``.
        render_mode: None or ``"rgb_array"`` (``render()`` returns ``env.render(0)``).
    """

    def __init__(self, env: BatchedWarehouseEnv, agent_prefix: str, render_mode: str | None):
        self.render_mode = render_mode
        self._env = env
        self.possible_agents = [f"{agent_prefix}_{index}" for index in range(env.n_agents)]
        self.agents: list[str] = []
        self._agent_index = {agent: index for index, agent in enumerate(self.possible_agents)}
        self.observation_spaces: dict[str, gymnasium.Space] = {}
        self.action_spaces: dict[str, gymnasium.Space] = {}
        self._last: dict | None = None  # the latest observed dict ({"observation", "action_mask"?, "state"?})

    @property
    def torchrl_env(self) -> BatchedWarehouseEnv:
        """The wrapped single-copy TorchRL env."""
        return self._env

    def observation_space(self, agent: str) -> gymnasium.Space:
        return self.observation_spaces[self._checked_agent(agent)]

    def action_space(self, agent: str) -> gymnasium.Space:
        return self.action_spaces[self._checked_agent(agent)]

    def _checked_agent(self, agent: str) -> str:
        if agent not in self._agent_index:
            raise ValueError(f"Unknown agent {agent!r}; valid agents: {self.possible_agents}")
        return agent

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict[str, Any], dict[str, dict]]:
        """Start an episode. ``seed`` reseeds the env's generator; ``options`` is accepted and ignored.

        Returns:
            ``(observations, infos)``, each keyed by every agent.
        """
        if seed is not None:
            self._env.set_seed(seed)
        self._last = self._env.restart()
        self.agents = list(self.possible_agents)
        return self._observations(self._last), self._infos(self._last)

    def step(self, actions: dict[str, Any]):
        """Act for every live agent at once.

        Args:
            actions: ``{agent: action}`` for exactly the agents in ``self.agents``.

        Returns:
            ``(observations, rewards, terminations, truncations, infos)`` keyed by agent; rewards
            are Python floats, flags Python bools. At the end of the episode ``self.agents``
            becomes ``[]``.

        Raises:
            ValueError: missing or unknown agents, or invalid actions.
            RuntimeError: no live agents (call ``reset()``).
        """
        action_tensor = self._action_tensor(actions)
        observed, info = self._env.advance(action_tensor, global_state=False)  # state(): on demand
        self._last = observed
        rewards = info.reward[0].tolist()
        terminated, truncated = False, bool(info.truncated[0])  # every limit is a truncation
        observations, infos = self._observations(observed), self._infos(observed)
        agents = self.agents
        if terminated or truncated:
            self.agents = []
        return (observations, {agent: float(rewards[self._agent_index[agent]]) for agent in agents},
                dict.fromkeys(agents, terminated), dict.fromkeys(agents, truncated), infos)

    def _action_tensor(self, actions: Mapping[str, Any]) -> torch.Tensor:
        """``[1, n, ...]`` int64 from ``{agent: action}``, checked."""
        if not self.agents:
            raise RuntimeError("step() needs live agents: call reset() to start an episode")
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict {{agent: action}} for agents {self.agents}, "
                             f"got {type(actions).__name__}")
        unknown = [agent for agent in actions if agent not in self.agents]
        missing = [agent for agent in self.agents if agent not in actions]
        if unknown or missing:
            raise ValueError(f"actions must have exactly one entry per live agent: unknown {unknown}, missing "
                             f"{missing}; valid agents: {self.agents}")
        rows = [self._checked_action(agent, actions[agent]) for agent in self.possible_agents]
        return torch.from_numpy(np.array(rows, dtype=np.int64))[None]

    def _checked_action(self, agent: str, action: Any) -> int | np.ndarray:
        """One agent's action as an int (or an int64 array for a vector action), or a ValueError
        naming the valid actions."""
        raise NotImplementedError

    # ------------------------------------------------------------------ outputs
    def _observations(self, observed: dict) -> dict[str, Any]:
        """Per-agent numpy copies of ``observed["observation"]`` ``[1, n, ...]``."""
        rows = observed["observation"][0].cpu().numpy().copy()
        return {agent: rows[index] for agent, index in self._agent_index.items()}

    def _infos(self, observed: dict) -> dict[str, dict]:
        """``{"action_mask": [A] int8}`` per agent where the env has masks, else empty dicts."""
        mask = observed.get("action_mask")
        if mask is None:
            return {agent: {} for agent in self.possible_agents}
        mask = mask[0].cpu().numpy().astype(np.int8)
        return {agent: {"action_mask": mask[index].copy()} for agent, index in self._agent_index.items()}

    def render(self) -> np.ndarray | None:
        """``[h, w, 3]`` uint8 with ``render_mode="rgb_array"``; else None (with a warning)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() was called without a render_mode: pass render_mode='rgb_array'")
            return None
        return self._env.render(0)

    def state(self) -> np.ndarray:
        """The env's global ``"state"`` of the latest step (a numpy copy)."""
        if not self._env.include_state:
            raise NotImplementedError("state() needs include_state=True (the default)")
        if self._last is None:
            raise RuntimeError("state() needs an episode: call reset() first")
        if "state" not in self._last:  # the step skipped it (most callers never ask)
            self._last["state"] = self._env.observer.global_state(self._env._current_state("state()"))
        return self._last["state"][0].cpu().numpy().copy()

    def close(self) -> None:
        self._env.close()
