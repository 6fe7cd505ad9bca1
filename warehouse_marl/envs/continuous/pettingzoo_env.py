"""A PettingZoo :class:`~pettingzoo.ParallelEnv` over one continuous warehouse.

Agents are ``"robot_0" ... "robot_{n-1}"``, all alive until the decision limit (a truncation).
Observations are numpy copies of the TorchRL env's ``("agents", "observation")`` row of each robot,
``Box(low, high, (D,), float32)``; actions are ``Discrete(6)`` (NOOP, FORWARD, BACKWARD, TURN_LEFT,
TURN_RIGHT, PICKUP_DROP). With ``action_mask=True`` each robot's info holds ``"action_mask"``
(``[6]`` int8, usable as ``space.sample(mask=...)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv
from tensordict import TensorDict, TensorDictBase

from warehouse_marl.envs.continuous.env import ContinuousWarehouseEnv
from warehouse_marl.envs.continuous.types import N_ACTIONS, Action

RENDER_MODES = ("rgb_array",)


class ContinuousWarehouseParallelEnv(ParallelEnv):
    """PettingZoo ParallelEnv of one continuous warehouse.

    Args:
        task: a :data:`~warehouse_marl.envs.continuous.config.TASKS` name or None (``default``).
        seed: seed of the warehouse's generator (``reset(seed=...)`` reseeds it).
        render_mode: None or ``"rgb_array"``.
        **overrides: forwarded to :class:`ContinuousWarehouseEnv` (``n_robots``, ``action_mask``,
            ``include_state``, ...).
    """

    metadata = {"render_modes": list(RENDER_MODES), "name": "continuous_warehouse_v0", "is_parallelizable": True}

    def __init__(self, task: str | None = "default", seed: int | None = None, render_mode: str | None = None,
                 **overrides: Any):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"Unsupported render_mode {render_mode!r}; valid choices: None, {list(RENDER_MODES)}")
        if overrides.pop("num_envs", 1) != 1:
            raise ValueError("ContinuousWarehouseParallelEnv wraps exactly one warehouse (num_envs=1); use "
                             "ContinuousWarehouseEnv for batches")
        self.render_mode = render_mode
        self._env = ContinuousWarehouseEnv(task, num_envs=1, seed=seed, **overrides)
        self.possible_agents = [f"robot_{index}" for index in range(self._env.n_agents)]
        self.agents: list[str] = []
        self._agent_index = {agent: index for index, agent in enumerate(self.possible_agents)}
        spec = self._env.observation_spec["agents", "observation"]
        low, high = spec.space.low[0, 0].cpu().numpy(), spec.space.high[0, 0].cpu().numpy()
        self.observation_spaces = {agent: spaces.Box(low, high, dtype=np.float32) for agent in self.possible_agents}
        self.action_spaces = {agent: spaces.Discrete(N_ACTIONS) for agent in self.possible_agents}
        if self._env.include_state:
            self.state_space = spaces.Box(-1.0, 1.0, shape=(self._env.observer.state_size,), dtype=np.float32)
        self._last: TensorDictBase | None = None

    @property
    def torchrl_env(self) -> ContinuousWarehouseEnv:
        return self._env

    def observation_space(self, agent: str) -> gymnasium.Space:
        return self.observation_spaces[self._checked_agent(agent)]

    def action_space(self, agent: str) -> gymnasium.Space:
        return self.action_spaces[self._checked_agent(agent)]

    def _checked_agent(self, agent: str) -> str:
        if agent not in self._agent_index:
            raise ValueError(f"Unknown agent {agent!r}; valid agents: {self.possible_agents}")
        return agent

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode (``seed`` reseeds the warehouse; ``options`` is ignored): ``(observations, infos)``."""
        if seed is not None:
            self._env.set_seed(seed)
        self._last = self._env.reset()
        self.agents = list(self.possible_agents)
        return self._observations(self._last), self._infos(self._last)

    def step(self, actions: dict[str, Any]):
        """``{agent: action}`` for exactly the live agents → ``(observations, rewards, terminations,
        truncations, infos)``; ``self.agents`` becomes ``[]`` at the end of the episode."""
        action_tensor = self._action_tensor(actions)
        inputs = TensorDict({"agents": TensorDict({"action": action_tensor}, batch_size=(1, len(self.possible_agents)))},
                            batch_size=(1,))
        outputs = self._last = self._env.step(inputs).get("next")
        rewards = outputs.get(("agents", "reward"))[0, :, 0].tolist()
        terminated, truncated = bool(outputs.get("terminated")[0, 0]), bool(outputs.get("truncated")[0, 0])
        observations, infos = self._observations(outputs), self._infos(outputs)
        agents = self.agents
        if terminated or truncated:
            self.agents = []
        return (observations, {agent: float(rewards[self._agent_index[agent]]) for agent in agents},
                dict.fromkeys(agents, terminated), dict.fromkeys(agents, truncated), infos)

    def _action_tensor(self, actions: Mapping[str, Any]) -> torch.Tensor:
        if not self.agents:
            raise RuntimeError("step() needs live agents: call reset() to start an episode")
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict {{agent: action}} for agents {self.agents}, got "
                             f"{type(actions).__name__}")
        unknown = [agent for agent in actions if agent not in self.agents]
        missing = [agent for agent in self.agents if agent not in actions]
        if unknown or missing:
            raise ValueError(f"actions must have exactly one entry per live agent: unknown {unknown}, missing "
                             f"{missing}; valid agents: {self.agents}")
        values = []
        for agent in self.possible_agents:
            value = np.asarray(actions[agent])
            if value.dtype.kind not in "iu" or value.shape != () or not 0 <= int(value) < N_ACTIONS:
                names = ", ".join(f"{action.value}={action.name}" for action in Action)
                raise ValueError(f"Invalid action {actions[agent]!r} for {agent}: valid actions are an integer in "
                                 f"0..{N_ACTIONS - 1} ({names})")
            values.append(int(value))
        return torch.tensor(values, dtype=torch.int64)[None]

    def _observations(self, outputs: TensorDictBase) -> dict[str, np.ndarray]:
        rows = outputs.get(("agents", "observation"))[0].cpu().numpy().copy()
        return {agent: rows[index] for agent, index in self._agent_index.items()}

    def _infos(self, outputs: TensorDictBase) -> dict[str, dict]:
        mask = outputs.get(("agents", "action_mask"), None)
        if mask is None:
            return {agent: {} for agent in self.possible_agents}
        mask = mask[0].cpu().numpy().astype(np.int8)
        return {agent: {"action_mask": mask[index].copy()} for agent, index in self._agent_index.items()}

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() was called without a render_mode: pass render_mode='rgb_array'")
            return None
        return self._env.render(0)

    def state(self) -> np.ndarray:
        if not self._env.include_state:
            raise NotImplementedError("state() needs include_state=True (the default)")
        if self._last is None:
            raise RuntimeError("state() needs an episode: call reset() first")
        return self._last.get("state")[0].cpu().numpy().copy()

    def close(self) -> None:
        self._env.close()
