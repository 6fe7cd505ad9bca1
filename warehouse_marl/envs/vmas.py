"""VMAS scenarios (natively batched torch simulators) behind the environment seam; an optional extra.

``env=vmas_navigation`` trains on VMAS's ``navigation`` (agents with LIDAR reach their goals);
any scenario name works with ``env.task=<scenario>``. Built with TorchRL's ``VmasEnv``:
discrete categorical actions, one group ``"agents"``. VMAS has no global state, so centralised
algorithms get the agents' observations concatenated (``env.state=concat``, the default here).
VMAS reports its time limit as ``terminated`` (no separate truncation flag).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torchrl.envs import EnvBase

from warehouse_marl.envs.seam import EnvFamily, EnvSettings, register_family


@dataclass
class VmasOverrides:
    """Scenario keyword arguments (None keeps the scenario's default)."""

    n_agents: int | None = None
    max_steps: int | None = None  # steps per episode (default 100 here)


@dataclass
class VmasSettings(EnvSettings):
    family: str = "vmas"
    task: str = "navigation"
    state: str = "concat"
    overrides: VmasOverrides = field(default_factory=VmasOverrides)


@register_family
class VmasFamily(EnvFamily):
    name = "vmas"
    settings_class = VmasSettings
    default_episode_length = 100  # VMAS scenarios run forever; this is their max_steps unless set

    def __init__(self, settings: VmasSettings):
        super().__init__(settings)
        try:
            import vmas
        except ImportError as error:
            raise ImportError("VMAS environments need the vmas package: pip install 'warehouse-marl[vmas]'") from error
        if settings.task not in vmas.scenarios:
            raise ValueError(f"unknown VMAS scenario {settings.task!r}; valid choices: {sorted(vmas.scenarios)}")
        self._max_steps = self.parameters.pop("max_steps", None) or None

    def make(self, num_envs: int, *, seed: int, device: torch.device | str, state: bool) -> EnvBase:
        from torchrl.envs import VmasEnv
        from torchrl.envs.libs.pettingzoo import MarlGroupMapType

        return VmasEnv(self.settings.task, num_envs=num_envs, continuous_actions=False, categorical_actions=True,
                       max_steps=self.episode_length(), seed=seed, device=device,
                       group_map=MarlGroupMapType.ALL_IN_ONE_GROUP, **self.parameters)

    def episode_limit(self) -> int | None:
        return self._max_steps
