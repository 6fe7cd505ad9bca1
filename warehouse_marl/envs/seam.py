"""The one seam between the training loop and any TorchRL multi-agent environment.

An *environment family* (RWARE, MPE, VMAS, ...) is a subclass of :class:`EnvFamily` registered
with :func:`register_family`. It turns its settings (a dataclass extending :class:`EnvSettings`,
which is what a ``conf/env/*.yaml`` file fills in) into a batched TorchRL ``EnvBase`` and declares
the optional capabilities the loop may use: per-step statistics, rendering, RNG state for exact
resumes, whether observations are small integers (for compact replay), the episode length.

Everything else the algorithms need — the agent group, observation shape and dtype, the number
of discrete actions, the global ``"state"``, action masks, per-agent or shared done flags — is
read from the environment's specs by :class:`~warehouse_marl.envs.spec_info.EnvInfo`.

What families share lives here once: the team-reward rule (:meth:`EnvFamily.team_reward`, from the
family's :meth:`~EnvFamily.shared_reward`), the RNG state of an env with a ``generator``
(:meth:`~EnvFamily.rng_state`), the episode length (:meth:`~EnvFamily.episode_length`, from the
family's :meth:`~EnvFamily.episode_limit` or its :attr:`~EnvFamily.default_episode_length`), the
unwrapping of a ``TransformedEnv`` (:func:`unwrapped`); argument checks are in
:mod:`~warehouse_marl.envs.arguments`.

To add a family: subclass :class:`EnvFamily` in ``envs/<family>...``, give it a ``Settings``
dataclass, decorate it with :func:`register_family`, import its module from ``envs/families.py``
(the seam never imports a family: the envs package fills the registry), and add a
``conf/env/<name>.yaml`` whose defaults list ``<family>_schema``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import numpy as np
import torch
from torchrl.envs import EnvBase, TransformedEnv

from warehouse_marl.envs.arguments import one_of
from warehouse_marl.envs.interop import StateFormat, check_state_format
from warehouse_marl.envs.keys import STATS, MultiAgentKeys
from warehouse_marl.envs.spec_info import ObservedPosition
from warehouse_marl.envs.symmetry import PlanarSymmetry

STATE_SOURCES = ("native", "concat", "none")


@dataclass
class EnvSettings:
    """What every env config holds.

    Attributes:
        name: names the run and its directory (the config file's name in ``conf/env``).
        family: which registered :class:`EnvFamily` builds the env (``rware``, ``mpe``, ``vmas``).
        task: the family's task or scenario (``tiny-2ag``, ``simple_spread``, ``navigation``).
        overrides: the family's parameters (a typed dataclass per family: a mistyped name is refused
            naming the valid ones).
        state: where a centralised algorithm's global ``"state"`` comes from: ``native`` (the env's
            own), ``concat`` (the agents' observations concatenated, as EPyMARL does) or ``none``.
        action_mask: emit ``(group, "action_mask")`` where the family supports it.
        state_format: the layout of a ``native`` state: ``grid`` (RWARE's ``[6, H, W]`` uint8, its
            default) or ``flat`` (one float32 vector; every other family's state is one already):
            :class:`~warehouse_marl.envs.interop.StateFormat`, checked against the family's
            :attr:`EnvFamily.state_formats`. A ``concat`` state is flat whatever this says.
        task_allocation: append each agent's task from a central allocation to its observation (the
            hierarchy's upper layer; RWARE: :class:`~warehouse_marl.envs.rware.allocation.TaskAllocation`),
            where the family supports it.
    """

    name: str = ""
    family: str = ""
    task: str = ""
    overrides: Any = field(default_factory=dict)
    state: str = "native"
    action_mask: bool = False
    state_format: StateFormat = StateFormat.flat
    task_allocation: bool = False

    def __post_init__(self) -> None:
        one_of("env.state", self.state, STATE_SOURCES)
        self.state_format = check_state_format(self.state_format, tuple(StateFormat), "the env settings")


def set_parameters(overrides: Any) -> dict[str, Any]:
    """The parameters a user actually set in a family's overrides dataclass (fields left at None dropped)."""
    if isinstance(overrides, dict):
        return {key: value for key, value in overrides.items() if value is not None}
    return {f.name: getattr(overrides, f.name) for f in fields(overrides) if getattr(overrides, f.name) is not None}


class EnvFamily(ABC):
    """Builds one family's environments from its settings and declares what they can do.

    Class attributes:
        name: the family's registry name (``env.family``).
        settings_class: the settings dataclass of the family (a subclass of :class:`EnvSettings`).
        stats: names of per-step statistics the env writes under ``("stats", name)``, ``[*B, 1]``;
            the loop sums them per episode and logs them (``train/<name>``, ``eval/<name>``).
        native_state: whether the env can emit its own ``"state"`` (else ``state=native`` is an error).
        supports_action_mask: whether ``action_mask=true`` is possible.
        supports_task_allocation: whether ``task_allocation=true`` is possible.
        default_episode_length: the steps of an episode when the settings set no limit (None: the
            family always knows its limit from :meth:`episode_limit`).
        state_formats: the ``env.state_format`` values its native state can take (the env's
            ``state_formats``); another is refused at start naming these.
    """

    name: ClassVar[str]
    settings_class: ClassVar[type[EnvSettings]] = EnvSettings
    stats: ClassVar[tuple[str, ...]] = ()
    native_state: ClassVar[bool] = False
    supports_action_mask: ClassVar[bool] = False
    supports_task_allocation: ClassVar[bool] = False
    default_episode_length: ClassVar[int | None] = None
    state_formats: ClassVar[tuple[StateFormat, ...]] = (StateFormat.flat,)

    def __init__(self, settings: EnvSettings):
        check_state_format(settings.state_format, self.state_formats, f"{self.name} environments (env.state_format)")
        if settings.state == "native" and not self.native_state:
            raise ValueError(f"{self.name} environments have no native global state: use env.state=concat (the "
                             f"agents' observations concatenated) or env.state=none")
        if settings.action_mask and not self.supports_action_mask:
            raise ValueError(f"{self.name} environments have no action masks: set env.action_mask=false")
        if settings.task_allocation and not self.supports_task_allocation:
            valid = sorted(name for name, family in FAMILIES.items() if family.supports_task_allocation)
            raise ValueError(f"{self.name} environments have no task allocation (env.task_allocation=true); the "
                             f"families that have one: {valid}. Set env.task_allocation=false")
        self.settings = settings
        self.parameters = set_parameters(settings.overrides)

    @abstractmethod
    def make(self, num_envs: int, *, seed: int, device: torch.device | str, state: bool) -> EnvBase:
        """A TorchRL env of batch ``[num_envs]`` seeded with ``seed``; with ``state=True`` it must emit a
        root ``"state"`` when ``settings.state == "native"`` (``concat`` is added by the loop)."""

    def episode_limit(self) -> int | None:
        """The step limit the settings give an episode, or None when they set none (the default)."""
        return None

    def episode_length(self) -> int:
        """The longest episode (steps): evaluation runs this many steps; :meth:`episode_limit`, else the
        family's :attr:`default_episode_length`."""
        limit = self.episode_limit()
        if limit is None:
            limit = self.default_episode_length
        if limit is None:
            raise ValueError(f"{self.describe()} sets no episode limit and the {self.name} family has no default: "
                             f"set one in env.overrides")
        return int(limit)

    def present_stats(self, env: EnvBase) -> tuple[str, ...]:
        """The declared :attr:`stats` that ``env``'s observation spec actually holds."""
        keys = env.observation_spec.keys(include_nested=True)
        return tuple(name for name in self.stats if (STATS, name) in keys)

    def integer_observations(self) -> bool:
        """True when every observation value is a small non-negative integer (stored as uint8)."""
        return False

    def shared_reward(self) -> bool:
        """True when every agent is paid the same shared reward (RWARE's ``global``, the continuous
        warehouse's ``team``, Unity's ``group_reward``); False (the default) for per-agent rewards."""
        return False

    def team_reward(self, reward: torch.Tensor) -> torch.Tensor:
        """The team's reward ``[*B, 1]`` from the per-agent rewards ``[*B, n, 1]``: their sum, or their
        mean when :meth:`shared_reward` (each agent got the same payment: the team earned it once)."""
        return reward.mean(-2) if self.shared_reward() else reward.sum(-2)

    def observed_position(self) -> ObservedPosition | None:
        """Where each agent's own position lies in its observation (for communication within a radius,
        ``model.comm_radius``), or None (the default) when the observation does not hold it."""
        return None

    # ------------------------------------------------------------------ optional capabilities
    can_render: ClassVar[bool] = False

    def render(self, env: EnvBase, env_index: int = 0) -> np.ndarray:
        """An RGB frame ``[h, w, 3]`` uint8 of environment ``env_index`` (``can_render`` families)."""
        raise NotImplementedError(f"the {self.name} family cannot render")

    def symmetry(self, keys: MultiAgentKeys) -> PlanarSymmetry | None:
        """The symmetries of this env's task that map transitions onto transitions (for
        ``algo.symmetry_augmentation``), acting on the entries named by ``keys``; None when it has none."""
        return None

    def rng_state(self, env: EnvBase) -> torch.Tensor | None:
        """The env's random-number state for an exact resume: its ``generator``'s (a ``torch.Generator``,
        as :class:`~warehouse_marl.envs.batched.BatchedWarehouseEnv` has), or None when it has none."""
        generator = env_generator(env)
        return None if generator is None else generator.get_state()

    def set_rng_state(self, env: EnvBase, state: torch.Tensor) -> None:
        """Restore what :meth:`rng_state` returned."""
        generator = env_generator(env)
        if generator is None:
            raise NotImplementedError(f"{self.name} environments have no generator to restore")
        generator.set_state(state)

    def describe(self) -> str:
        return f"{self.settings.name} ({self.name}: {self.settings.task})"


def unwrapped(env: EnvBase) -> EnvBase:
    """The env under any ``TransformedEnv`` layers."""
    while isinstance(env, TransformedEnv):
        env = env.base_env
    return env


def env_generator(env: EnvBase) -> torch.Generator | None:
    """The ``torch.Generator`` an env (under its transforms) draws from, if it exposes one as ``generator``."""
    generator = getattr(unwrapped(env), "generator", None)
    return generator if isinstance(generator, torch.Generator) else None


FAMILIES: dict[str, type[EnvFamily]] = {}


def register_family(cls: type[EnvFamily]) -> type[EnvFamily]:
    """Class decorator: make ``cls`` available as ``env.family=<cls.name>``."""
    FAMILIES[cls.name] = cls
    return cls


def make_family(settings: EnvSettings) -> EnvFamily:
    """The registered family named by ``settings.family``, built from ``settings`` (the shipped families
    are registered when the envs package is imported)."""
    if settings.family not in FAMILIES:
        raise ValueError(f"env.family={settings.family!r} is not a registered environment family; valid "
                         f"choices: {sorted(FAMILIES)}")
    family = FAMILIES[settings.family]
    if not isinstance(settings, family.settings_class):
        raise ValueError(f"env settings of type {type(settings).__name__} do not fit family {family.name!r} "
                         f"(expects {family.settings_class.__name__})")
    return family(settings)
