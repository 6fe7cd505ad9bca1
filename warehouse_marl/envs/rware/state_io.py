"""Conversion between the internal :class:`WarehouseState` and the documented public state.

The public state uses map coordinates ``(x, y)`` and ``-1`` for "not carrying"; the internal one
uses padded flat cells and sentinel indices (see :mod:`~warehouse_marl.envs.rware.types`).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from warehouse_marl.envs.rware.dynamics import Rules, build_grids
from warehouse_marl.envs.rware.geometry import Geometry
from warehouse_marl.envs.rware.types import WarehouseState

REQUIRED_FIELDS = ("agent_pos", "agent_dir", "agent_carrying", "shelf_pos", "request_queue", "step_count")
OPTIONAL_FIELDS = ("inactive_steps", "agent_has_delivered", "agent_message")


def state_to_tensordict(geometry: Geometry, rules: Rules, state: WarehouseState) -> TensorDict:
    batch = state.agent_cell.shape[0]
    carrying = torch.where(state.carried_shelf < rules.n_shelves, state.carried_shelf, -1)
    return TensorDict({
        "agent_pos": geometry.xy_of(state.agent_cell),
        "agent_dir": state.agent_dir.clone(),
        "agent_carrying": carrying,
        "shelf_pos": geometry.xy_of(state.shelf_cell[:, :rules.n_shelves]),
        "request_queue": state.request_queue.clone(),
        "step_count": state.step_count.clone(),
        "inactive_steps": state.inactive_steps.clone(),
        "agent_has_delivered": state.has_delivered.clone(),
        "agent_message": state.message.clone(),
    }, batch_size=(batch,), device=state.agent_cell.device)


def state_from_tensordict(geometry: Geometry, rules: Rules, td: TensorDictBase, device: torch.device) -> WarehouseState:
    """Validate a public state and build the internal one (with fresh grid caches)."""
    missing = [key for key in REQUIRED_FIELDS if key not in td.keys()]
    if missing:
        raise ValueError(f"set_state: missing field(s) {missing}; required: {list(REQUIRED_FIELDS)}, "
                         f"optional: {list(OPTIONAL_FIELDS)}")
    unknown = sorted(set(td.keys()) - set(REQUIRED_FIELDS) - set(OPTIONAL_FIELDS))
    if unknown:
        raise ValueError(f"set_state: unknown field(s) {unknown}; valid fields: "
                         f"{list(REQUIRED_FIELDS + OPTIONAL_FIELDS)}")
    n, n_shelves, queue_size = rules.n_agents, rules.n_shelves, rules.request_queue_size
    batch = td.batch_size[0] if td.batch_size else None

    def field(name, shape, default=None, dtype=torch.int64):
        value = td.get(name, None)
        if value is None:
            return default
        value = torch.as_tensor(value).to(device)
        if tuple(value.shape) != shape:
            raise ValueError(f"set_state: {name} must have shape {list(shape)}, got {list(value.shape)}")
        if dtype != torch.bool and dtype.is_floating_point is False and value.is_floating_point():
            raise ValueError(f"set_state: {name} must hold integers, got dtype {value.dtype}")
        return value.to(dtype)

    if batch is None:
        raise ValueError("set_state: the state TensorDict needs a batch dimension [num_envs]")
    agent_pos = field("agent_pos", (batch, n, 2))
    agent_dir = field("agent_dir", (batch, n))
    carrying = field("agent_carrying", (batch, n))
    shelf_pos = field("shelf_pos", (batch, n_shelves, 2))
    queue = field("request_queue", (batch, queue_size))
    step_count = field("step_count", (batch,))
    inactive = field("inactive_steps", (batch,), torch.zeros(batch, dtype=torch.int64, device=device))
    delivered = field("agent_has_delivered", (batch, n), torch.zeros(batch, n, dtype=torch.bool, device=device),
                      dtype=torch.bool)
    message = field("agent_message", (batch, n, rules.msg_bits),
                    torch.zeros(batch, n, rules.msg_bits, device=device), dtype=torch.float32)

    def check(bad: torch.Tensor, message_: str) -> None:
        if bool(bad.any()):
            env = int(bad.reshape(batch, -1).any(1).nonzero()[0])
            raise ValueError(f"set_state: {message_} (first in environment {env})")

    for name, pos in (("agent_pos", agent_pos), ("shelf_pos", shelf_pos)):
        outside = (pos[..., 0] < 0) | (pos[..., 0] >= geometry.width) | (pos[..., 1] < 0) | (pos[..., 1] >= geometry.height)
        check(outside, f"{name} has coordinates outside the {geometry.width}x{geometry.height} map (x in "
                       f"0..{geometry.width - 1}, y in 0..{geometry.height - 1})")
    check((agent_dir < 0) | (agent_dir > 3), "agent_dir must be 0..3 (UP, DOWN, LEFT, RIGHT)")
    check((carrying < -1) | (carrying >= n_shelves), f"agent_carrying must be -1 or a shelf index 0..{n_shelves - 1}")
    check((queue < 0) | (queue >= n_shelves), f"request_queue must hold shelf indices 0..{n_shelves - 1}")
    check(step_count < 0, "step_count must be >= 0")
    check(inactive < 0, "inactive_steps must be >= 0")
    agent_cell, shelf_cell = geometry.cells_of(agent_pos), geometry.cells_of(shelf_pos)
    check(_has_repeats(agent_cell), "two agents share a cell")
    check(_has_repeats(shelf_cell), "two shelves share a cell")
    check(_has_repeats(queue), "request_queue holds a shelf twice")
    carried = carrying >= 0
    check(_has_repeats(torch.where(carried, carrying, -1 - torch.arange(n, device=device))),
          "two agents carry the same shelf")
    carried_cell = shelf_cell.gather(1, carrying.clamp(min=0))
    check(carried & (carried_cell != agent_cell), "a carried shelf is not at its carrier's position")

    requested = torch.zeros(batch, n_shelves + 1, dtype=torch.bool, device=device)
    requested.scatter_(1, queue, True)
    agent_grid, shelf_grid = build_grids(geometry, agent_cell, shelf_cell)
    return WarehouseState(
        agent_cell=agent_cell, agent_dir=agent_dir,
        carried_shelf=torch.where(carried, carrying, n_shelves),
        shelf_cell=torch.cat([shelf_cell, shelf_cell.new_full((batch, 1), geometry.trash)], 1),
        request_queue=queue, requested=requested, has_delivered=delivered, message=message,
        step_count=step_count, inactive_steps=inactive, agent_grid=agent_grid, shelf_grid=shelf_grid,
    )


def _has_repeats(values: torch.Tensor) -> torch.Tensor:
    """``[B]`` True where a row of ``[B, k]`` holds a repeated value."""
    if values.shape[1] < 2:
        return torch.zeros(values.shape[0], dtype=torch.bool, device=values.device)
    ordered = values.sort(1).values
    return (ordered[:, 1:] == ordered[:, :-1]).any(1)
