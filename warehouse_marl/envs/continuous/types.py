"""Actions, the typed simulator state and per-step results of the continuous warehouse."""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import torch


class Action(IntEnum):
    """The paper's Unity scene's six discrete actions, with its indices."""

    NOOP = 0
    FORWARD = 1
    BACKWARD = 2
    TURN_LEFT = 3  # counter-clockwise (heading increases)
    TURN_RIGHT = 4
    PICKUP_DROP = 5


N_ACTIONS = len(Action)

# What a LIDAR ray hit (the optional second channel holds ``code / 3``).
HIT_NOTHING, HIT_WALL, HIT_SHELF, HIT_ROBOT = 0, 1, 2, 3


class ContinuousState(NamedTuple):
    """Batched simulator state; every field has the batch dimension ``B`` first.

    Coordinates are metres on the floor ``[0, width] x [0, height]``; headings are radians,
    counter-clockwise from the +x axis, kept in ``[-pi, pi)``.

    Fields:
        robot_pos: ``[B, n, 2]`` float32, disc centres.
        robot_heading: ``[B, n]`` float32.
        robot_velocity: ``[B, n, 2]`` float32, the last decision's displacement / decision time (m/s).
        robot_carrying: ``[B, n]`` int64, carried package index, ``-1`` if none.
        package_pos: ``[B, P, 2]`` float32 (a carried package is at its robot's centre).
        request_queue: ``[B, R]`` int64, distinct requested package indices.
        step_count: ``[B]`` int64, decisions since reset.
    """

    robot_pos: torch.Tensor
    robot_heading: torch.Tensor
    robot_velocity: torch.Tensor
    robot_carrying: torch.Tensor
    package_pos: torch.Tensor
    request_queue: torch.Tensor
    step_count: torch.Tensor


class StepInfo(NamedTuple):
    """What one decision produced besides the new state (all ``[B, ...]``).

    Fields:
        reward: ``[B, n]`` float32 per-robot reward.
        deliveries: ``[B]`` int64, requested packages delivered this decision.
        collisions: ``[B]`` int64, robots whose move was blocked in at least one physics substep.
        delivered_by: ``[B, n]`` bool, which robots delivered.
        truncated: ``[B]`` bool, the episode's decision limit reached.
    """

    reward: torch.Tensor
    deliveries: torch.Tensor
    collisions: torch.Tensor
    delivered_by: torch.Tensor
    truncated: torch.Tensor
