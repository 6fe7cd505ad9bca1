"""The settings every algorithm has (:class:`AlgoSettings`) and those of the off-policy learners
(:class:`OffPolicySettings`), as plain dataclasses with value checks in ``__post_init__``.

An algorithm's own settings class extends one of them in the algorithm's module and is named when
it registers (:func:`~warehouse_marl.algorithms.base.register`); ``algo.name`` is checked against
the registry, so a settings class accepts exactly the algorithms registered with it (or with one of
its bases). The Hydra app stores every registered class as the schema ``<name>_schema``.

A field with a fixed set of values is typed with a :class:`Choice` (a ``StrEnum``): OmegaConf
checks a composed value against it (naming the valid ones) before any run starts, YAML files,
``config.yaml`` and checkpoints hold the plain string, and settings built in Python from a string
get it converted by :func:`to_choice` (a ValueError names the valid choices).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, TypeVar

from warehouse_marl.algorithms.base import ALGORITHMS, Choice, Reward, check_reward, default_reward


def check_positive(owner: str, **values: float) -> None:
    """Raise a ValueError naming ``owner.<name>`` for every value that is None or not > 0."""
    for name, value in values.items():
        if value is None or value <= 0:
            raise ValueError(f"{owner}.{name} must be > 0, got {value}")


def check_choice(owner: str, name: str, value: Any, choices: Iterable) -> None:
    """Raise a ValueError naming ``owner.name`` and the valid choices unless ``value`` is one of ``choices``."""
    choices = set(choices)
    if value not in choices:
        raise ValueError(f"{owner}.{name}={value!r} is not valid; valid choices: {sorted(choices)}")


C = TypeVar("C", bound=Choice)


def to_choice(owner: str, name: str, value: Any, choices: type[C]) -> C:
    """``value`` (a member or its string) as a member of ``choices``; a ValueError names ``owner.name`` and the
    valid choices otherwise."""
    try:
        return choices(value)
    except ValueError:
        raise ValueError(f"{owner}.{name}={value!r} is not valid; valid choices: "
                         f"{sorted(choice.value for choice in choices)}") from None


class Optimizer(Choice):
    """``algo.optimizer``."""

    adam = "adam"
    rmsprop = "rmsprop"


class TargetUpdate(Choice):
    """``algo.target_update``: copy the online network every ``target_update_interval`` updates, or
    Polyak-average it with ``target_tau`` after every update."""

    hard = "hard"
    soft = "soft"


class LossFunction(Choice):
    """``algo.loss_function``: the TD-error distance (TorchRL's ``distance_loss``)."""

    l1 = "l1"
    l2 = "l2"
    smooth_l1 = "smooth_l1"


def check_algorithm_name(settings: AlgoSettings) -> None:
    """Raise a ValueError unless ``settings.name`` is an algorithm registered with ``type(settings)``
    (or one of its bases): the settings must hold every field the algorithm's builder reads."""
    valid = sorted(name for name, algorithm in ALGORITHMS.items() if isinstance(settings, algorithm.settings_class))
    if settings.name in valid:
        return
    owner = type(settings).__name__
    known = ALGORITHMS.get(settings.name)
    why = f" ({settings.name}'s settings are {known.settings_class.__name__})" if known else ""
    raise ValueError(f"algo.name={settings.name!r} is not valid for {owner}{why}; valid choices: {valid}")


@dataclass
class AlgoSettings:
    """Fields every algorithm has."""

    name: str = "ippo"
    lr: float = 5e-4
    optimizer: Optimizer = Optimizer.adam
    max_grad_norm: float = 10.0
    gamma: float = 0.99
    num_envs: int = 64  # warehouses stepped together by the collector
    frames_per_batch: int = 6400  # collected per iteration: num_envs x steps
    # What the agents are trained on: "team" (the env family's team reward; every agent gets it
    # unless a mixer regresses one team value) or "individual" (each agent's own reward).
    # None: the algorithm's default (the first of its registered rewards): team for qmix / vdn,
    # individual for the others.
    reward: Reward | None = None

    def __post_init__(self) -> None:
        check_algorithm_name(self)
        self.reward = to_choice("algo", "reward", default_reward(self.name) if self.reward is None else self.reward,
                                Reward)
        check_reward(self.name, self.reward)
        check_positive("algo", lr=self.lr, max_grad_norm=self.max_grad_norm, frames_per_batch=self.frames_per_batch,
                       num_envs=self.num_envs)
        if self.frames_per_batch % self.num_envs:
            raise ValueError(f"algo.frames_per_batch={self.frames_per_batch} must be a multiple of "
                             f"algo.num_envs={self.num_envs} (every warehouse takes the same number of steps)")
        self.optimizer = to_choice("algo", "optimizer", self.optimizer, Optimizer)
        if not 0 < self.gamma <= 1:
            raise ValueError(f"algo.gamma must be in (0, 1], got {self.gamma}")


@dataclass
class OffPolicySettings(AlgoSettings):
    """Fields of the algorithms that learn from a replay buffer (value decomposition, MASAC)."""

    buffer_size: int = 200_000  # transitions
    batch_size: int = 4096  # transitions per update
    updates_per_batch: int = 1
    warmup_frames: int = 0
    standardise_rewards: bool = False  # the paper: it "kills the sparse reward signal"
    loss_function: LossFunction = LossFunction.l2
    target_update: TargetUpdate = TargetUpdate.hard
    target_update_interval: int = 200  # updates, for hard updates
    target_tau: float = 0.005  # for soft updates
    # TD(0) targets over n steps (TorchRL's MultiStepTransform): r_t + ... + γ^(n-1) r_(t+n-1) + γ^n V(s_(t+n)).
    # Recurrent agents use algo.td_lambda along their replayed sequences instead.
    n_steps: int = 1
    # Transform every replayed transition by a random symmetry of the environment (rotations and
    # mirrors of MPE's planar tasks: EnvFamily.symmetry), which maps it onto an equally likely one;
    # environments without symmetries refuse it.
    symmetry_augmentation: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("algo", buffer_size=self.buffer_size, batch_size=self.batch_size,
                       updates_per_batch=self.updates_per_batch, target_update_interval=self.target_update_interval,
                       target_tau=self.target_tau, n_steps=self.n_steps)
        self.target_update = to_choice("algo", "target_update", self.target_update, TargetUpdate)
        self.loss_function = to_choice("algo", "loss_function", self.loss_function, LossFunction)
