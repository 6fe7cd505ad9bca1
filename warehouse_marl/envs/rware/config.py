"""Validated environment parameters, named as the reference's ``Warehouse`` constructor."""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any

from warehouse_marl.envs.rware.layout import Layout
from warehouse_marl.envs.rware.tasks import DEFAULT_MAX_STEPS, task_parameters
from warehouse_marl.envs.rware.types import DEFAULT_IMAGE_LAYERS, ImageLayer, ObservationType, RewardType


@dataclass(frozen=True)
class WarehouseConfig:
    """The reference's parameters, checked. Build one with :func:`make_config`."""

    shelf_columns: int = 3
    column_height: int = 8
    shelf_rows: int = 1
    n_agents: int = 2
    msg_bits: int = 0
    sensor_range: int = 1
    request_queue_size: int = 2
    max_inactivity_steps: int | None = None
    max_steps: int | None = DEFAULT_MAX_STEPS
    reward_type: RewardType = RewardType.INDIVIDUAL
    layout: str | None = None
    observation_type: ObservationType = ObservationType.FLATTENED
    image_observation_layers: tuple[ImageLayer, ...] = DEFAULT_IMAGE_LAYERS
    image_observation_directional: bool = True
    normalised_coordinates: bool = False
    floor_plan: Layout = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("shelf_columns", "column_height", "shelf_rows", "n_agents"):
            set_(self, name, _check_int(name, getattr(self, name), minimum=1))
        for name in ("msg_bits", "sensor_range", "request_queue_size"):
            set_(self, name, _check_int(name, getattr(self, name), minimum=0))
        for name in ("max_inactivity_steps", "max_steps"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, _check_int(name, value, minimum=0, extra="or None (no limit)"))
        set_(self, "reward_type", coerce_enum("reward_type", self.reward_type, RewardType))
        set_(self, "observation_type", coerce_enum("observation_type", self.observation_type, ObservationType))
        layers = self.image_observation_layers
        if isinstance(layers, (str, Enum)) or not isinstance(layers, Sequence) or len(layers) == 0:
            raise ValueError(
                "image_observation_layers must be a non-empty list of ImageLayer; valid choices: "
                f"{[m.name.lower() for m in ImageLayer]}"
            )
        set_(self, "image_observation_layers",
             tuple(coerce_enum("image_observation_layers", v, ImageLayer) for v in layers))
        for name in ("image_observation_directional", "normalised_coordinates"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")

        if self.layout:
            plan = Layout.from_string(self.layout)
        else:
            plan = Layout.from_params(self.shelf_columns, self.shelf_rows, self.column_height)
        set_(self, "floor_plan", plan)
        if self.n_agents > plan.n_cells:
            raise ValueError(
                f"n_agents={self.n_agents} is more than the {plan.n_cells} cells of the "
                f"{plan.height}x{plan.width} warehouse; valid choices: 1..{plan.n_cells}"
            )
        if self.request_queue_size > 0 and self.request_queue_size >= plan.n_shelves:
            raise ValueError(
                f"request_queue_size={self.request_queue_size} must be smaller than the number of "
                f"shelves ({plan.n_shelves}) so that a delivered request can be replaced; valid "
                f"choices: 0..{max(plan.n_shelves - 1, 0)}"
            )

    @property
    def n_actions(self) -> int:
        return 5


PARAMETER_NAMES = tuple(f.name for f in fields(WarehouseConfig) if f.init)


def make_config(task: str | None = None, **overrides: Any) -> WarehouseConfig:
    """Parameters of ``task`` (see :mod:`~warehouse_marl.envs.rware.tasks`) with ``overrides`` applied.

    Raises:
        ValueError: for an unknown task, an unknown parameter name or an invalid value.
    """
    unknown = sorted(set(overrides) - set(PARAMETER_NAMES))
    if unknown:
        raise ValueError(f"Unknown environment parameter(s) {unknown}; valid parameters: {list(PARAMETER_NAMES)}")
    params = task_parameters(task) if task is not None else {}
    params.update(overrides)
    return WarehouseConfig(**params)


def coerce_enum(name: str, value: Any, enum_cls: type[Enum]) -> Enum:
    """Accept our enum, the reference's enum of the same name, a lowercase name or the value."""
    if isinstance(value, enum_cls):
        return value
    choices = [m.name.lower() for m in enum_cls]
    candidate = None
    if isinstance(value, Enum):  # e.g. rware.warehouse.RewardType.GLOBAL
        candidate = value.name
    elif isinstance(value, str):
        candidate = value.strip().upper().replace("-", "_")
        if candidate == "TWOSTAGE":
            candidate = "TWO_STAGE"
    elif isinstance(value, int) and not isinstance(value, bool):
        for member in enum_cls:
            if member.value == value:
                return member
    if candidate is not None and candidate in enum_cls.__members__:
        return enum_cls[candidate]
    raise ValueError(f"Invalid {name}={value!r}; valid choices: {choices}")


def _check_int(name: str, value: Any, minimum: int, extra: str = "") -> int:
    """``value`` as a Python int (numpy integers accepted), or a ValueError naming ``name``."""
    try:
        if isinstance(value, bool):
            raise TypeError
        number = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer >= {minimum} {extra}, got {value!r}".replace("  ", " ")) from None
    if number < minimum:
        raise ValueError(f"{name} must be >= {minimum} {extra}, got {number}".replace("  ", " "))
    return number
