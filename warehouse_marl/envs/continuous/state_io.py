"""The documented public state of the continuous warehouse, and its validation on ``set_state``."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from warehouse_marl.envs.continuous import dynamics
from warehouse_marl.envs.continuous.layout import Layout
from warehouse_marl.envs.continuous.types import ContinuousState

REQUIRED_FIELDS = ("robot_pos", "robot_heading", "robot_carrying", "package_pos", "request_queue", "step_count")
OPTIONAL_FIELDS = ("robot_velocity",)
# Slack for float round-off when checking a state the simulator itself produced.
TOLERANCE = 1e-4


def state_to_tensordict(state: ContinuousState) -> TensorDict:
    """Copies of every field, as a TensorDict of batch ``[B]``."""
    return TensorDict({name: value.clone() for name, value in state._asdict().items()},
                      batch_size=state.step_count.shape, device=state.step_count.device)


def state_from_tensordict(layout: Layout, rules: dynamics.Rules, td: TensorDictBase, num_envs: int,
                          device: torch.device) -> ContinuousState:
    """Validate a public state of ``num_envs`` warehouses and build the internal one.

    Raises:
        ValueError: a missing or unknown field, a wrong shape or dtype, a non-finite value, robots
            off the floor, inside a shelf or overlapping, a bad carried index, a package carried twice
            or away from its carrier, a repeated or invalid request, a negative step count.
    """
    if not isinstance(td, TensorDictBase):
        raise ValueError(f"set_state expects a TensorDict (as get_state() returns), got {type(td).__name__}")
    keys = set(td.keys())
    missing = [key for key in REQUIRED_FIELDS if key not in keys]
    if missing:
        raise ValueError(f"set_state: missing field(s) {missing}; required: {list(REQUIRED_FIELDS)}, "
                         f"optional: {list(OPTIONAL_FIELDS)}")
    unknown = sorted(keys - set(REQUIRED_FIELDS) - set(OPTIONAL_FIELDS))
    if unknown:
        raise ValueError(f"set_state: unknown field(s) {unknown}; valid fields: {list(REQUIRED_FIELDS + OPTIONAL_FIELDS)}")
    B, n, P, R = num_envs, rules.n_robots, rules.n_packages, rules.request_queue_size

    def field(name: str, shape: tuple[int, ...], integer: bool) -> torch.Tensor:
        value = torch.as_tensor(td.get(name)).to(device)
        if tuple(value.shape) != shape:
            raise ValueError(f"set_state: {name} must have shape {list(shape)}, got {list(value.shape)}")
        if integer:
            if value.is_floating_point() or value.is_complex() or value.dtype == torch.bool:
                raise ValueError(f"set_state: {name} must hold integers, got dtype {value.dtype}")
            return value.to(torch.int64)
        if not value.is_floating_point():
            value = value.to(torch.float32)
        if not bool(torch.isfinite(value).all()):
            raise ValueError(f"set_state: {name} holds non-finite values")
        return value.to(torch.float32)

    pos = field("robot_pos", (B, n, 2), False)
    heading = field("robot_heading", (B, n), False)
    carrying = field("robot_carrying", (B, n), True)
    package_pos = field("package_pos", (B, P, 2), False)
    queue = field("request_queue", (B, R), True)
    step_count = field("step_count", (B,), True)
    velocity = field("robot_velocity", (B, n, 2), False) if "robot_velocity" in keys else torch.zeros_like(pos)

    def check(bad: torch.Tensor, message: str) -> None:
        if bool(bad.any()):
            env = int(bad.reshape(B, -1).any(1).nonzero()[0])
            raise ValueError(f"set_state: {message} (first in environment {env})")

    radius, size = rules.radius, layout.size
    check(((pos < radius - TOLERANCE) | (pos > size - radius + TOLERANCE)).any(-1),
          f"robot_pos puts a robot (radius {radius}) off the floor: x must be in [{radius}, "
          f"{float(size[0]) - radius}], y in [{radius}, {float(size[1]) - radius}]")
    if layout.n_shelves:
        gap = torch.maximum(layout.shelf_low - pos.unsqueeze(2), pos.unsqueeze(2) - layout.shelf_high).clamp(min=0)
        check(gap.norm(dim=-1) < radius - TOLERANCE, "robot_pos puts a robot's disc into a shelf")
    if n > 1:
        apart = (pos.unsqueeze(1) - pos.unsqueeze(2)).norm(dim=-1)
        apart = apart + torch.eye(n, device=device) * 1e9
        check(apart < 2 * radius - TOLERANCE, f"two robots overlap (centres closer than {2 * radius})")
    check(((package_pos < 0) | (package_pos > size)).any(-1), "package_pos puts a package off the floor")
    check((carrying < -1) | (carrying >= P), f"robot_carrying must be -1 (nothing) or a package index 0..{P - 1}")
    held = torch.where(carrying >= 0, carrying, -1 - torch.arange(n, device=device))
    check(_has_repeats(held), "two robots carry the same package")
    carried_at = package_pos.gather(1, carrying.clamp(min=0).unsqueeze(-1).expand(-1, -1, 2))
    check((carrying >= 0) & ((carried_at - pos).norm(dim=-1) > TOLERANCE),
          "a carried package is not at its carrier's position")
    check((queue < 0) | (queue >= P), f"request_queue must hold package indices 0..{P - 1}")
    check(_has_repeats(queue), "request_queue requests a package twice")
    check(step_count < 0, "step_count must be >= 0")
    # Within the tolerance a carried package sits exactly at its carrier's centre.
    holder = dynamics.holder_matrix(carrying, P)
    package_pos = torch.where(holder.any(1).unsqueeze(-1), torch.einsum("bnp,bnd->bpd", holder.float(), pos),
                              package_pos)
    return ContinuousState(robot_pos=pos, robot_heading=dynamics.wrap_angle(heading), robot_velocity=velocity,
                           robot_carrying=carrying, package_pos=package_pos, request_queue=queue,
                           step_count=step_count)


def _has_repeats(values: torch.Tensor) -> torch.Tensor:
    """``[B]`` True where a row of ``[B, k]`` repeats a value."""
    if values.shape[1] < 2:
        return torch.zeros(values.shape[0], dtype=torch.bool, device=values.device)
    ordered = values.sort(1).values
    return (ordered[:, 1:] == ordered[:, :-1]).any(1)
