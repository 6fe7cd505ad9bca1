"""MPE behind the environment seam: ``conf/env/mpe_simple_spread.yaml`` & co."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torchrl.envs import EnvBase

from warehouse_marl.envs.arguments import one_of
from warehouse_marl.envs.keys import STATE, MultiAgentKeys
from warehouse_marl.envs.seam import EnvFamily, EnvSettings, register_family
from warehouse_marl.envs.symmetry import PlanarSymmetry

BACKENDS = ("batched", "torchrl")
# Tasks whose observations are 2-D vectors throughout (velocity, position, relative positions,
# silent 2-D communication) in a wall-free world placed uniformly in a square: every rotation or
# mirror of the square maps a transition onto an equally likely one (tests/test_symmetry.py).
PLANAR_TASKS = ("simple_spread", "simple")
# mpe2's discrete actions push along one axis each: no-op, -x, +x, -y, +y.
ACTION_DIRECTIONS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))


@dataclass
class MpeOverrides:
    """Keyword arguments of the mpe2 task (None keeps mpe2's default); tasks refuse ones they lack."""

    N: int | None = None  # agents (and landmarks) in simple_spread
    local_ratio: float | None = None  # weight of each agent's own reward against the shared one
    max_cycles: int | None = None  # steps per episode (a truncation)
    dynamic_rescaling: bool | None = None


@dataclass
class MpeSettings(EnvSettings):
    family: str = "mpe"
    task: str = "simple_spread"
    overrides: MpeOverrides = field(default_factory=MpeOverrides)
    backend: str = "batched"  # batched: MpeEnv; torchrl: SerialEnv of TorchRL's PettingZooWrapper

    def __post_init__(self) -> None:
        super().__post_init__()
        one_of("env.backend", self.backend, BACKENDS)


@register_family
class MpeFamily(EnvFamily):
    """mpe2's cooperative tasks with discrete actions, one group ``"agents"``; ``"state"`` from mpe2."""

    name = "mpe"
    settings_class = MpeSettings
    native_state = True
    can_render = True

    def __init__(self, settings: MpeSettings):
        super().__init__(settings)
        from warehouse_marl.envs.mpe.env import make_parallel_env

        probe = make_parallel_env(settings.task, **self.parameters)  # bad tasks / parameters fail here
        self._max_cycles = int(probe.unwrapped.max_cycles)
        probe.close()

    def make(self, num_envs: int, *, seed: int, device: torch.device | str, state: bool) -> EnvBase:
        from warehouse_marl.envs.mpe.env import MpeEnv, make_torchrl_mpe

        return_state = state and self.settings.state == "native"
        if self.settings.backend == "torchrl":
            return make_torchrl_mpe(self.settings.task, num_envs, seed, return_state=return_state, **self.parameters)
        return MpeEnv(self.settings.task, num_envs=num_envs, seed=seed, device=str(device),
                      return_state=return_state, state_format=self.settings.state_format, **self.parameters)

    def episode_limit(self) -> int:
        return self._max_cycles

    def render(self, env: EnvBase, env_index: int = 0) -> np.ndarray:
        from torchrl.envs import SerialEnv, TransformedEnv

        base = env.base_env if isinstance(env, TransformedEnv) else env
        if isinstance(base, SerialEnv):  # the torchrl backend: each copy is a PettingZooWrapper
            return np.ascontiguousarray(base._envs[env_index]._env.render()).astype(np.uint8)
        return base.render(env_index)

    def symmetry(self, keys: MultiAgentKeys) -> PlanarSymmetry | None:
        if self.settings.task not in PLANAR_TASKS:
            return None
        return PlanarSymmetry(vector_keys=(keys.observation, STATE), action_key=keys.action,
                              action_directions=ACTION_DIRECTIONS)

    def describe(self) -> str:
        return f"{self.settings.name} (mpe {self.settings.task}, {self._max_cycles}-step episodes)"
