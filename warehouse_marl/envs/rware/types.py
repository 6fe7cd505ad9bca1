"""Enumerations and the typed simulator state of the warehouse.

The enum values are the reference package's (``rware==2.0.0``), so a value read from
``rware.warehouse.Direction`` or ``rware.warehouse.Action`` means the same thing here.
"""

from __future__ import annotations

from enum import Enum, IntEnum
from typing import NamedTuple

import torch


class Action(IntEnum):
    NOOP = 0
    FORWARD = 1
    LEFT = 2
    RIGHT = 3
    TOGGLE_LOAD = 4


class Direction(IntEnum):
    UP = 0  # y - 1
    DOWN = 1  # y + 1
    LEFT = 2  # x - 1
    RIGHT = 3  # x + 1


class RewardType(Enum):
    GLOBAL = 0
    INDIVIDUAL = 1
    TWO_STAGE = 2


class ObservationType(Enum):
    DICT = 0
    FLATTENED = 1
    IMAGE = 2
    IMAGE_DICT = 3


class ImageLayer(Enum):
    SHELVES = 0
    REQUESTS = 1
    AGENTS = 2
    AGENT_DIRECTION = 3
    AGENT_LOAD = 4
    GOALS = 5
    ACCESSIBLE = 6


DEFAULT_IMAGE_LAYERS = (
    ImageLayer.SHELVES,
    ImageLayer.REQUESTS,
    ImageLayer.AGENTS,
    ImageLayer.GOALS,
    ImageLayer.ACCESSIBLE,
)

# Channels of the global ``"state"`` grid, in order.
STATE_CHANNELS = ("shelves", "requests", "agents", "agent_direction", "agent_load", "goals")

N_ACTIONS = len(Action)


class WarehouseState(NamedTuple):
    """Batched simulator state; every field has the batch dimension ``B`` first.

    Cells are flat indices into the *padded* grid of :class:`~warehouse_marl.envs.rware.layout.Geometry`
    (``cell = (y + pad) * padded_width + (x + pad)``), so that observation windows never leave
    the tensor. "No agent" is encoded as ``n_agents`` and "no shelf" as ``n_shelves``, so those
    values can index per-agent / per-shelf tables extended by one neutral entry.

    Fields:
        agent_cell: ``[B, n]`` int64, cell of each agent.
        agent_dir: ``[B, n]`` int64, :class:`Direction` value.
        carried_shelf: ``[B, n]`` int64, shelf index carried by each agent, ``n_shelves`` if none.
        shelf_cell: ``[B, S + 1]`` int64, cell of each shelf (shelves numbered in the reference's
            row-major order); the last entry is a write-only trash slot.
        request_queue: ``[B, R]`` int64, requested shelf indices (distinct).
        requested: ``[B, S + 1]`` bool, ``requested[shelf]``; the last entry is always False.
        has_delivered: ``[B, n]`` bool, TWO_STAGE bookkeeping: delivered and not yet dropped.
        message: ``[B, n, msg_bits]`` float32, last communicated bits.
        step_count: ``[B]`` int64, steps since reset.
        inactive_steps: ``[B]`` int64, steps since the last delivery.
        agent_grid: ``[B, cells + 1]`` int16 (int32 beyond 32k agents), agent index per cell (``n_agents`` = none); a cache
            derived from ``agent_cell``. The last entry is a write-only trash slot.
        shelf_grid: ``[B, cells + 1]`` int16 (int32 beyond 32k shelves), shelf index per cell (``n_shelves`` = none), with a
            trash slot like ``agent_grid``; a cache derived from ``shelf_cell``.
    """

    agent_cell: torch.Tensor
    agent_dir: torch.Tensor
    carried_shelf: torch.Tensor
    shelf_cell: torch.Tensor
    request_queue: torch.Tensor
    requested: torch.Tensor
    has_delivered: torch.Tensor
    message: torch.Tensor
    step_count: torch.Tensor
    inactive_steps: torch.Tensor
    agent_grid: torch.Tensor
    shelf_grid: torch.Tensor


class StepInfo(NamedTuple):
    """What one step produced besides the new state (all ``[B, ...]``).

    Fields:
        reward: ``[B, n]`` float32 per-agent reward.
        deliveries: ``[B]`` int64, requested shelves delivered this step.
        blocked_moves: ``[B]`` int64, agents that tried to move to another cell and stayed.
        idle_agents: ``[B]`` int64, agents whose position, heading and load did not change.
        chain_ties: ``[B]`` int64, agents that lost an equal-length longest-chain tie (the one
            place where the reference's choice is arbitrary; see ``movement.py``).
        truncated: ``[B]`` bool, time or inactivity limit reached.
    """

    reward: torch.Tensor
    deliveries: torch.Tensor
    blocked_moves: torch.Tensor
    idle_agents: torch.Tensor
    chain_ties: torch.Tensor
    truncated: torch.Tensor
