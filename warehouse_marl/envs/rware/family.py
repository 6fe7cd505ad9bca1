"""RWARE behind the environment seam: settings (``conf/env/tiny_2ag.yaml`` & co.) and capabilities."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torchrl.envs import EnvBase, TransformedEnv

from warehouse_marl.envs.interop import StateFormat
from warehouse_marl.envs.rware.allocation import TaskAllocation
from warehouse_marl.envs.rware.config import DEFAULT_MAX_STEPS, make_config
from warehouse_marl.envs.rware.rware_env import STAT_KEYS, RwareEnv
from warehouse_marl.envs.rware.types import ObservationType, RewardType
from warehouse_marl.envs.seam import EnvFamily, EnvSettings, register_family, unwrapped
from warehouse_marl.envs.spec_info import ObservedPosition


@dataclass
class RwareOverrides:
    """Every parameter of the reference's ``Warehouse`` constructor; None keeps the task's value.

    ``env.overrides.max_steps=100`` sets one from the command line (the paper's protocol); a name
    that is not listed here is refused with the list of valid ones.
    """

    shelf_columns: int | None = None
    column_height: int | None = None
    shelf_rows: int | None = None
    n_agents: int | None = None
    msg_bits: int | None = None
    sensor_range: int | None = None
    request_queue_size: int | None = None
    max_inactivity_steps: int | None = None
    max_steps: int | None = None
    reward_type: str | None = None  # individual, global, two_stage
    layout: str | None = None  # rows of x (shelf), . (highway), g (goal)
    observation_type: str | None = None  # flattened, image, image_dict, dict
    image_observation_layers: Any = None
    image_observation_directional: bool | None = None
    normalised_coordinates: bool | None = None


@dataclass
class RwareSettings(EnvSettings):
    family: str = "rware"
    task: str = "tiny-2ag"
    overrides: RwareOverrides = field(default_factory=RwareOverrides)
    compile: bool = False  # torch.compile the pure dynamics (faster at large batch sizes)
    state_format: StateFormat = StateFormat.grid  # grid: [6, H, W] uint8; flat: [6HW] float32


@register_family
class RwareFamily(EnvFamily):
    """:class:`~warehouse_marl.envs.rware.RwareEnv`: native ``"state"`` grid, deliveries & co. as stats."""

    name = "rware"
    settings_class = RwareSettings
    stats = STAT_KEYS
    native_state = True
    supports_action_mask = True
    supports_task_allocation = True
    can_render = True
    default_episode_length = DEFAULT_MAX_STEPS  # evaluation's length when neither limit is set
    state_formats = RwareEnv.state_formats

    def __init__(self, settings: RwareSettings):
        super().__init__(settings)
        self.config = make_config(settings.task, **self.parameters)  # bad tasks / parameters fail here
        if settings.task_allocation and self.config.observation_type != ObservationType.FLATTENED:
            raise ValueError(f"env.task_allocation=true appends each robot's task to RWARE's FLATTENED observation; "
                             f"this env's observation_type is {self.config.observation_type.name.lower()}: set "
                             f"env.overrides.observation_type=flattened or env.task_allocation=false")

    def make(self, num_envs: int, *, seed: int, device: torch.device | str, state: bool) -> EnvBase:
        settings = self.settings
        env = RwareEnv(settings.task, num_envs=num_envs, device=device, seed=seed,
                       include_state=state and settings.state == "native", action_mask=settings.action_mask,
                       compile_dynamics=settings.compile, state_format=settings.state_format,
                       **self.parameters)
        # the allocation is part of the env: every algorithm, evaluation and the specs' EnvInfo see it
        return TransformedEnv(env, TaskAllocation(env)) if settings.task_allocation else env

    def episode_limit(self) -> int | None:
        return self.config.max_steps or self.config.max_inactivity_steps

    def integer_observations(self) -> bool:
        return (not self.config.normalised_coordinates
                and self.config.observation_type in (ObservationType.FLATTENED, ObservationType.IMAGE))

    def shared_reward(self) -> bool:
        return self.config.reward_type == RewardType.GLOBAL  # GLOBAL pays every agent for each delivery

    def observed_position(self) -> ObservedPosition | None:
        """The flattened observation starts with the agent's ``(x, y)`` cell (envs/rware/observations.py),
        divided by ``(width - 1, height - 1)`` with ``normalised_coordinates``; the image ones hold none."""
        if self.config.observation_type != ObservationType.FLATTENED:
            return None
        plan = self.config.floor_plan
        scale = (max(plan.width - 1, 1), max(plan.height - 1, 1)) if self.config.normalised_coordinates else (1, 1)
        return ObservedPosition(start=0, scale=tuple(float(value) for value in scale))

    def render(self, env: EnvBase, env_index: int = 0) -> np.ndarray:
        return unwrapped(env).render(env_index)

    def describe(self) -> str:
        return f"{self.settings.name} (rware {self.settings.task}, {self.config.n_agents} agents, " \
               f"{self.episode_length()}-step episodes)"
