"""PettingZoo's Multi-agent Particle Environments (the ``mpe2`` package) as batched TorchRL envs.

Two ways to batch ``num_envs`` copies, with the same keys and specs (TorchRL's
``PettingZooWrapper`` conventions, one group ``"agents"``):

* :func:`make_torchrl_mpe` — TorchRL's own ``PettingZooWrapper`` around each copy, batched by
  ``SerialEnv``. The reference path: nothing of ours between mpe2 and TorchRL.
* :class:`MpeEnv` — one ``EnvBase`` that steps the copies and converts their outputs to tensors
  in one go. Its specs are read from a ``PettingZooWrapper`` of the same task, and a test checks
  that both produce identical rollouts. Why it exists: ``PettingZooWrapper`` spends ~3 ms of
  per-agent Python conversion per step on top of mpe2's ~0.7 ms, so ``SerialEnv`` of it runs
  ~330 env-steps/s on this project's 2-core machine; this one ~4x more
  (``benchmarks/mpe_throughput.py``). The simulator itself is mpe2's per-env Python, so the copies
  are stepped one after the other.

Keys (``B = num_envs``, ``n`` agents): ``("agents", "observation")`` ``[B, n, D]`` float32,
``("agents", "action")`` ``[B, n]`` int64 (discrete actions: 0 no-op, 1 left, 2 right, 3 down,
4 up for simple_spread), ``("agents", "reward")`` ``[B, n, 1]``, ``("agents", "done" |
"terminated" | "truncated")`` ``[B, n, 1]`` and their root ``[B, 1]`` versions (any agent),
``"state"`` ``[B, n * D]`` (mpe2's ``state()``: the observations concatenated) when
``return_state``. The time limit ``max_cycles`` is a truncation.
"""

from __future__ import annotations

import importlib
import inspect
import os
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from warehouse_marl.envs.arguments import batch_size
from warehouse_marl.envs.interop import StateFormat, all_in_one_group, check_render_mode, check_state_format, read_only

COOPERATIVE_TASKS = ("simple_spread", "simple_reference", "simple")  # one team, agents of one kind


def mpe_module(task: str):
    """The mpe2 module of ``task`` (``simple_spread`` -> ``mpe2.simple_spread_v3``), newest version."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # mpe2 imports pygame: never open a display
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import mpe2
    except ImportError as error:
        raise ImportError("MPE environments need the mpe2 package: pip install 'warehouse-marl[mpe]'") from error
    from pathlib import Path

    versions = sorted((p.stem for p in Path(mpe2.__file__).parent.glob(f"{task}_v*.py")),
                      key=lambda name: int(name.rsplit("_v", 1)[1]))
    if not versions:
        available = sorted({p.stem.rsplit("_v", 1)[0] for p in Path(mpe2.__file__).parent.glob("simple*_v*.py")})
        raise ValueError(f"unknown MPE task {task!r}; mpe2 has {available} (cooperative, one agent kind: "
                         f"{list(COOPERATIVE_TASKS)})")
    return importlib.import_module(f"mpe2.{versions[-1]}")


def make_parallel_env(task: str, render_mode: str | None = None, **parameters: Any):
    """``mpe2.<task>.parallel_env(continuous_actions=False, **parameters)``; bad parameters name the valid ones."""
    module = mpe_module(task)
    valid = [name for name in inspect.signature(module.raw_env).parameters
             if name not in ("continuous_actions", "render_mode")]
    unknown = sorted(set(parameters) - set(valid))
    if unknown:
        raise ValueError(f"MPE task {task!r} has no parameter(s) {unknown}; valid parameters: {valid}")
    return module.parallel_env(continuous_actions=False, render_mode=render_mode, **parameters)


def wrap_with_torchrl(parallel_env, seed: int | None = None, return_state: bool = True):
    """TorchRL's ``PettingZooWrapper`` with the conventions used here: one group, categorical actions."""
    from torchrl.envs import PettingZooWrapper
    from torchrl.envs.libs.pettingzoo import MarlGroupMapType

    return PettingZooWrapper(env=parallel_env, group_map=MarlGroupMapType.ALL_IN_ONE_GROUP, categorical_actions=True,
                             return_state=return_state, use_mask=False, seed=seed)


def make_torchrl_mpe(task: str, num_envs: int, seed: int, return_state: bool = True, **parameters: Any) -> EnvBase:
    """``SerialEnv`` of ``num_envs`` ``PettingZooWrapper`` (the reference path, slower)."""
    from torchrl.envs import SerialEnv

    def make_one():
        return wrap_with_torchrl(make_parallel_env(task, render_mode="rgb_array", **parameters),
                                 return_state=return_state)

    env = SerialEnv(num_envs, make_one)
    env.set_seed(seed)
    return env


class MpeEnv(EnvBase):
    """``num_envs`` copies of an mpe2 task stepped together (see the module docstring for keys).

    Args:
        task: ``simple_spread``, ``simple_reference``, ... (agents must share observation and action spaces).
        num_envs: batch size ``B``.
        seed: copy ``i`` is seeded with ``seed + i`` at its first reset (as ``SerialEnv`` does).
        return_state: emit ``"state"``.
        state_format: ``"flat"``, the only one: mpe2's state is one float32 vector already (accepted so
            that code written for RWARE's ``state_format="flat"`` runs here too).
        **parameters: the task's keyword arguments (``N``, ``local_ratio``, ``max_cycles``, ...).

    Besides the specs (:mod:`~warehouse_marl.envs.interop`): :attr:`group_map` (mpe2's agent names, as
    ``PettingZooWrapper`` with ``MarlGroupMapType.ALL_IN_ONE_GROUP`` gives them), :attr:`max_steps`
    (``max_cycles``), :attr:`info_keys` (none) and ``render(mode="rgb_array")``.
    """

    state_formats = (StateFormat.flat,)
    info_keys: tuple = ()  # no per-step counters

    def __init__(self, task: str = "simple_spread", *, num_envs: int = 1, seed: int = 0, device: str = "cpu",
                 return_state: bool = True, state_format: StateFormat | str = StateFormat.flat, **parameters: Any):
        state_format = check_state_format(state_format, self.state_formats, "MPE")
        super().__init__(device=device, batch_size=batch_size(num_envs))
        self.state_format = state_format
        self.task, self.num_envs, self.return_state = task, num_envs, return_state
        self.envs = [make_parallel_env(task, render_mode="rgb_array", **parameters) for _ in range(num_envs)]
        self.agent_names = list(self.envs[0].possible_agents)
        self.n_agents = len(self.agent_names)
        self._check_homogeneous(self.envs[0])
        reference = wrap_with_torchrl(make_parallel_env(task, **parameters), return_state=return_state)
        self._specs_from(reference)
        reference.close()
        self._seed = seed
        self._seeded = [False] * num_envs
        self._last_obs = np.zeros((num_envs, self.n_agents, self.obs_size), dtype=np.float32)

    @property
    def group_map(self) -> dict[str, list[str]]:
        """``{"agents": mpe2's agent names}`` (``["agent_0", ...]`` for simple_spread), in the order of the
        group's ``n`` dimension: TorchRL's ``MarlGroupMapType.ALL_IN_ONE_GROUP`` map (a new dict each call)."""
        return all_in_one_group("agents", self.agent_names)

    @property
    def max_steps(self) -> int:
        """The episode's step limit, mpe2's ``max_cycles`` (read-only)."""
        return int(self.envs[0].unwrapped.max_cycles)

    @max_steps.setter
    def max_steps(self, value: object) -> None:
        raise read_only("max_steps", f"build a new env with max_cycles={value!r}")

    def _check_homogeneous(self, parallel_env) -> None:
        obs = {parallel_env.observation_space(a).shape for a in self.agent_names}
        actions = {getattr(parallel_env.action_space(a), "n", None) for a in self.agent_names}
        if len(obs) != 1 or len(actions) != 1 or None in actions:
            raise ValueError(f"MPE task {self.task!r} has agents of different kinds (observation shapes {sorted(obs)}, "
                             f"action counts {sorted(actions, key=str)}); training uses one group of alike agents: "
                             f"choose one of {list(COOPERATIVE_TASKS)}")
        self.obs_size = int(np.prod(next(iter(obs))))

    def _specs_from(self, reference: EnvBase) -> None:
        """TorchRL's specs for one copy, expanded to the batch."""
        B = self.num_envs

        def batched(spec):
            return spec.expand(B, *spec.shape).to(self.device)

        observation = reference.full_observation_spec.clone()
        for key in list(observation.keys()):
            if key not in ("agents", "state"):
                del observation[key]
        if "agents" in observation.keys():
            for key in list(observation["agents"].keys()):
                if key != "observation":
                    del observation["agents", key]
        self.full_observation_spec = batched(observation)
        self.full_action_spec = batched(reference.full_action_spec.clone())
        self.full_reward_spec = batched(reference.full_reward_spec.clone())
        self.full_done_spec = batched(reference.full_done_spec.clone())

    # ------------------------------------------------------------------ TorchRL API
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        which = range(self.num_envs) if reset is None else reset.view(-1).nonzero().view(-1).tolist()
        for index in which:
            seed = None if self._seeded[index] else self._seed + index
            observations, _ = self.envs[index].reset(seed=seed)
            self._seeded[index] = True
            self._last_obs[index] = np.stack([observations[a] for a in self.agent_names])
        zeros = torch.zeros(self.num_envs, 1, dtype=torch.bool, device=self.device)
        per_agent = zeros.unsqueeze(1).expand(-1, self.n_agents, 1)
        return self._output(torch.from_numpy(self._last_obs.copy()), None, per_agent, per_agent)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get(("agents", "action"))
        if tuple(actions.shape) != (self.num_envs, self.n_agents) or actions.is_floating_point():
            raise ValueError(f"('agents', 'action') must be integer indices of shape [{self.num_envs}, "
                             f"{self.n_agents}], got {tuple(actions.shape)} {actions.dtype}")
        actions = actions.cpu().numpy()
        rewards = np.zeros((self.num_envs, self.n_agents), dtype=np.float32)
        terminated = np.zeros((self.num_envs, self.n_agents), dtype=bool)
        truncated = np.zeros((self.num_envs, self.n_agents), dtype=bool)
        names = self.agent_names
        for index, env in enumerate(self.envs):  # mpe2 simulates one copy per call
            observations, reward, term, trunc, _ = env.step({a: int(actions[index, j]) for j, a in enumerate(names)})
            for j, agent in enumerate(names):
                if agent in observations:
                    self._last_obs[index, j] = observations[agent]
                    rewards[index, j] = reward[agent]
                    terminated[index, j] = term[agent]
                    truncated[index, j] = trunc[agent]
        as_tensor = lambda array: torch.from_numpy(array).to(self.device)  # noqa: E731
        return self._output(as_tensor(self._last_obs.copy()), as_tensor(rewards).unsqueeze(-1),
                            as_tensor(terminated).unsqueeze(-1), as_tensor(truncated).unsqueeze(-1))

    def _output(self, observation, reward, terminated, truncated) -> TensorDict:
        B, n = self.num_envs, self.n_agents
        agents = {"observation": observation.to(self.device), "terminated": terminated, "truncated": truncated,
                  "done": terminated | truncated}
        if reward is not None:
            agents["reward"] = reward
        out = {"agents": TensorDict(agents, batch_size=(B, n), device=self.device),
               "terminated": terminated.any(1), "truncated": truncated.any(1),
               "done": (terminated | truncated).any(1)}
        if self.return_state:
            out["state"] = observation.reshape(B, -1).to(self.device)
        return TensorDict(out, batch_size=(B,), device=self.device)

    def _set_seed(self, seed: int | None) -> None:
        self._seed = 0 if seed is None else int(seed)
        self._seeded = [False] * self.num_envs

    def render(self, env_index: int = 0, *, mode: str = "rgb_array") -> np.ndarray:
        """An RGB frame of copy ``env_index`` (mpe2's ``rgb_array`` render: pygame, no display); ``mode`` is
        for gym/VMAS-style callers: ``"rgb_array"`` only."""
        check_render_mode(mode)
        return np.ascontiguousarray(self.envs[env_index].render()).astype(np.uint8)

    def close(self, *, raise_if_closed: bool = True) -> None:
        for env in getattr(self, "envs", []):
            env.close()
        super().close(raise_if_closed=raise_if_closed)
