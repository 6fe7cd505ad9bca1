"""The continuous warehouse behind the environment seam: ``conf/env/continuous_warehouse.yaml``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torchrl.envs import EnvBase

from warehouse_marl.envs.continuous.config import ContinuousWarehouseConfig, make_config
from warehouse_marl.envs.continuous.env import STAT_KEYS, ContinuousWarehouseEnv
from warehouse_marl.envs.seam import EnvFamily, EnvSettings, register_family, unwrapped


@dataclass
class ContinuousOverrides:
    """The :class:`~warehouse_marl.envs.continuous.config.ContinuousWarehouseConfig` fields; None keeps
    the task's value (``env.overrides.n_robots=16`` on the command line)."""

    width: float | None = None
    height: float | None = None
    n_robots: int | None = None
    robot_radius: float | None = None
    shelf_columns: int | None = None
    shelf_rows: int | None = None
    shelf_length: float | None = None
    shelf_depth: float | None = None
    shelf_region: Any = None  # [low, high]
    n_packages: int | None = None
    request_queue_size: int | None = None
    n_zones: int | None = None
    zone_radius: float | None = None
    zone_y: float | None = None
    pickup_range: float | None = None
    move_speed: float | None = None
    turn_speed_deg: float | None = None
    physics_dt: float | None = None
    substeps: int | None = None
    max_steps: int | None = None
    n_rays: int | None = None
    lidar_range: float | None = None
    lidar_hit_types: bool | None = None
    observation_layout: str | None = None  # lidar, paper
    reward_type: str | None = None  # individual, team
    shaping: float | None = None
    shaping_potential: str | None = None  # target, path
    collision_penalty: float | None = None


@dataclass
class ContinuousSettings(EnvSettings):
    family: str = "continuous"
    task: str = "default"
    overrides: ContinuousOverrides = field(default_factory=ContinuousOverrides)
    compile: bool = False  # torch.compile the pure step (faster at large batch sizes)


def task_config(task: str, parameters: dict) -> ContinuousWarehouseConfig:
    """The config of ``task`` with the user's set ``parameters`` (``env.overrides``), as the family builds
    its envs; ``parameters["shelf_region"]`` (a list from YAML) becomes the config's tuple, in place."""
    if "shelf_region" in parameters:
        parameters["shelf_region"] = tuple(parameters["shelf_region"])
    return make_config(task, **parameters)


@register_family
class ContinuousFamily(EnvFamily):
    """:class:`~warehouse_marl.envs.continuous.ContinuousWarehouseEnv`: float observations, native state,
    deliveries and collisions as stats."""

    name = "continuous"
    settings_class = ContinuousSettings
    stats = STAT_KEYS
    native_state = True
    supports_action_mask = True
    can_render = True

    def __init__(self, settings: ContinuousSettings):
        super().__init__(settings)
        self.config = task_config(settings.task, self.parameters)  # bad tasks / parameters fail here

    def make(self, num_envs: int, *, seed: int, device: torch.device | str, state: bool) -> EnvBase:
        settings = self.settings
        return ContinuousWarehouseEnv(settings.task, num_envs=num_envs, device=device, seed=seed,
                                      include_state=state and settings.state == "native",
                                      action_mask=settings.action_mask, compile_dynamics=settings.compile,
                                      state_format=settings.state_format, **self.parameters)

    def episode_limit(self) -> int:
        return self.config.max_steps

    def shared_reward(self) -> bool:
        return self.config.reward_type == "team"  # a team reward pays every robot for each delivery

    def render(self, env: EnvBase, env_index: int = 0) -> np.ndarray:
        return unwrapped(env).render(env_index)

    def describe(self) -> str:
        config = self.config
        return (f"{self.settings.name} (continuous {self.settings.task}, {config.n_robots} robots, "
                f"{config.n_rays} LIDAR rays, {config.max_steps}-step episodes)")
