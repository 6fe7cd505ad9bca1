"""The continuous warehouse's straight-line script as an algorithm (``algo=scripted``): a hand-written
reference row beside the learners, run and evaluated by the same loop as ``algo=random`` and
``algo=planner``. It learns nothing, and it drives only the continuous warehouse (env family
``continuous``, its ``lidar`` observation layout).

The rule, for every robot at once (:func:`straight_line_actions`): its target is the nearest zone while
it carries a requested package, else the nearest requested package nobody carries (the env's own
:func:`~warehouse_marl.envs.continuous.dynamics.targets`). It turns toward the target until the target
lies within half a decision's turn of straight ahead (so one more turn would overshoot), then drives
FORWARD; PICKUP_DROP when it is free and the target package is within ``pickup_range``, when it carries a
requested package within ``zone_radius`` of the zone's centre, or when it carries an unrequested package
(dropped where it stands); NOOP with no target (other robots carry every requested package). No path
planning: a robot pressed against a shelf or another robot stays pressed, so this is a floor, not a
ceiling, of what a policy can deliver.

What it reads: only ``(group, "observation")`` ``[*B, n, D]`` float32, the ``lidar`` layout's last 12
values (:mod:`~warehouse_marl.envs.continuous.observations`): carrying (offset ``D-6``), carrying a
requested package (``D-5``), the target in the robot's frame, ahead and to the left (``D-4``, ``D-3``),
its distance (``D-2``), both divided by the floor's diagonal, and whether there is a target (``D-1``).
The bearing is ``atan2(left, ahead)`` and needs no constant. Why not the global ``"state"``: it holds
the robots and packages (normalised by the floor's size) but not the zones, so the target while
carrying would have to be rebuilt from the layout; the observation already holds the env's own
target. What neither holds are four constants of the env's config: the floor's diagonal (to turn the
observation's distance into metres), ``pickup_range``, ``zone_radius`` and the turn per decision
(``turn_speed_deg * physics_dt * substeps``). ``conf/algo/scripted.yaml`` copies the env's family,
task and overrides into :class:`ScriptedSettings` (``${env.family}`` ...), and the builder makes the
env's config from them with :func:`~warehouse_marl.envs.continuous.family.task_config`, the function
the env family builds its envs' config with: no hook into the env, and nothing that can drift from it (the builder also
checks the config against the env's specs: robots and observation size).

``benchmarks/continuous_scripted.py`` runs the same rule outside the loop and prints its deliveries
beside random play's.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, register
from warehouse_marl.algorithms.settings import AlgoSettings
from warehouse_marl.envs.continuous.config import ContinuousWarehouseConfig
from warehouse_marl.envs.continuous.family import task_config
from warehouse_marl.envs.continuous.types import N_ACTIONS, Action

FAMILY = "continuous"  # the env family whose warehouse the rule drives
OWN_SIZE = 12  # the lidar observation's own-state tail (after the LIDAR)
CARRYING, CARRYING_REQUESTED, AHEAD, LEFT, DISTANCE, HAS_TARGET = range(6, 12)  # offsets in that tail
NOOP, FORWARD, TURN_LEFT, TURN_RIGHT, PICKUP_DROP = (int(Action.NOOP), int(Action.FORWARD), int(Action.TURN_LEFT),
                                                     int(Action.TURN_RIGHT), int(Action.PICKUP_DROP))


@dataclass
class ScriptedSettings(AlgoSettings):
    """``algo=scripted``: the straight-line rule; nothing is learned.

    Attributes:
        env_family, env_task, env_overrides: the env the rule drives, as the env config names it
            (``conf/algo/scripted.yaml`` copies ``env.family``, ``env.task`` and ``env.overrides``; set
            them yourself when building the settings in Python). The builder refuses any family but
            ``continuous``; the task and overrides give the constants the rule needs (see the module
            docstring).
    """

    name: str = "scripted"
    num_envs: int = 64
    frames_per_batch: int = 6400  # 100 steps of 64 warehouses
    env_family: str = FAMILY
    env_task: str = "default"
    env_overrides: Any = None


@dataclass(frozen=True)
class StraightLineGeometry:
    """The constants of the rule, from the env's config: the floor's ``diagonal`` (m; the observation's
    target offsets and distance are divided by it), ``pickup_range`` and ``zone_radius`` (m), and
    ``half_turn`` (rad: half of one decision's turn)."""

    diagonal: float
    pickup_range: float
    zone_radius: float
    half_turn: float

    @classmethod
    def from_config(cls, config: ContinuousWarehouseConfig) -> StraightLineGeometry:
        return cls(diagonal=math.hypot(config.width, config.height), pickup_range=config.pickup_range,
                   zone_radius=config.zone_radius,
                   half_turn=math.radians(config.turn_speed_deg) * config.decision_seconds / 2)


def straight_line_actions(observation: torch.Tensor, geometry: StraightLineGeometry) -> torch.Tensor:
    """The rule (module docstring) for every robot of every warehouse at once.

    Args:
        observation: ``[*B, n, D]`` float32, the continuous warehouse's ``lidar`` observation.
        geometry: the env's constants.

    Returns:
        ``[*B, n]`` int64 :class:`~warehouse_marl.envs.continuous.types.Action` values.
    """
    own = observation[..., -OWN_SIZE:]
    carrying, carrying_requested = own[..., CARRYING] > 0.5, own[..., CARRYING_REQUESTED] > 0.5
    has_target = own[..., HAS_TARGET] > 0.5
    bearing = torch.atan2(own[..., LEFT], own[..., AHEAD])  # counter-clockwise from straight ahead
    distance = own[..., DISTANCE] * geometry.diagonal  # metres
    steer = torch.where(bearing > geometry.half_turn, TURN_LEFT,
                        torch.where(bearing < -geometry.half_turn, TURN_RIGHT, FORWARD))
    at_package = ~carrying & (distance <= geometry.pickup_range)
    at_zone = carrying_requested & (distance <= geometry.zone_radius)
    unrequested = carrying & ~carrying_requested
    actions = torch.where(at_package | at_zone | unrequested, PICKUP_DROP, steer)
    return torch.where(has_target | carrying, actions, NOOP)


class StraightLine(nn.Module):
    """:func:`straight_line_actions` as a module: ``observation [*B, n, D] -> actions [*B, n]`` int64."""

    def __init__(self, geometry: StraightLineGeometry):
        super().__init__()
        self.geometry = geometry

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return straight_line_actions(observation, self.geometry)


def overrides_dict(overrides: Any) -> dict[str, Any]:
    """The env's set overrides (None values dropped, sequences as lists) from a dataclass, a mapping (an
    OmegaConf node too: duck-typed, so the settings need no OmegaConf) or None."""
    if overrides is None:
        return {}
    if dataclasses.is_dataclass(overrides):
        overrides = dataclasses.asdict(overrides)
    return {key: list(value) if isinstance(value, Sequence) and not isinstance(value, str) else value
            for key, value in overrides.items() if value is not None}


def scripted_geometry(env: EnvInfo, algo: ScriptedSettings) -> StraightLineGeometry:
    """The rule's constants for the env ``algo`` names; a ValueError for any env the rule cannot drive."""
    if algo.env_family != FAMILY:
        raise ValueError(f"algo=scripted is the continuous warehouse's straight-line script (env family "
                         f"{FAMILY!r}, e.g. env=continuous_warehouse or env=continuous_large_16); this env's family "
                         f"is {algo.env_family!r}: use algo=random or algo=planner (RWARE) as a reference there")
    config = task_config(algo.env_task, overrides_dict(algo.env_overrides))  # as the family builds the env
    if config.observation_layout != "lidar":
        raise ValueError(f"algo=scripted reads each robot's target from the 'lidar' observation; "
                         f"observation_layout={config.observation_layout!r} holds none: set "
                         f"env.overrides.observation_layout=lidar")
    expected = config.n_rays * (2 if config.lidar_hit_types else 1) + OWN_SIZE
    if env.n_agents != config.n_robots or env.obs_shape != (expected,) or env.n_actions != N_ACTIONS:
        raise ValueError(f"algo=scripted's env settings (task {algo.env_task!r}: {config.n_robots} robots, "
                         f"observations [{expected}]) do not describe this env ({env.n_agents} robots, observations "
                         f"{list(env.obs_shape)}, {env.n_actions} actions): set algo.env_task and algo.env_overrides "
                         f"to the env's (conf/algo/scripted.yaml copies them from env)")
    return StraightLineGeometry.from_config(config)


@register("scripted", ScriptedSettings)
def build_scripted(env: EnvInfo, algo: ScriptedSettings, model) -> AlgorithmParts:
    """The straight-line script; no loss, no parameters (``AlgorithmParts.loss`` is None). Collection and
    greedy evaluation run the same deterministic rule."""
    if str(getattr(model, "comm", "none")) != "none":
        raise ValueError(f"algo=scripted has no network to communicate through; model.comm={model.comm} needs a "
                         f"learning algorithm (e.g. algo=ippo)")
    rule = StraightLine(scripted_geometry(env, algo))
    policy = TensorDictModule(rule, in_keys=[env.keys.observation], out_keys=[env.keys.action])
    return AlgorithmParts(loss=None, collection_policy=policy, greedy_policy=policy, off_policy=False, loss_terms=())
