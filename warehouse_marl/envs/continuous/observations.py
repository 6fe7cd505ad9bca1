"""Per-robot observations, the global state and action masks of the continuous warehouse.

``observation_layout='lidar'`` (the default), for ``K = n_rays`` (36 by default); all float32:

==========================  =====  ==========================================================
offset                      size   meaning
==========================  =====  ==========================================================
0                           K      LIDAR distance / ``lidar_range`` (1 = nothing in range);
                                   ray k at ``heading + 360 k / K`` degrees (counter-clockwise)
K                           K      only with ``lidar_hit_types``: what ray k hit, code / 3
                                   (0 nothing, 1/3 wall, 2/3 shelf, 1 robot)
K' (= K or 2K)              2      own position x / width, y / height
K' + 2                      2      own heading: sin, cos
K' + 4                      2      own velocity x, y / move_speed (world frame)
K' + 6                      1      carrying a package (0/1)
K' + 7                      1      the carried package is requested (0/1)
K' + 8                      2      target in the robot's frame: ahead, to the left / floor diagonal
K' + 10                     1      distance to the target / floor diagonal
K' + 11                     1      has a target (0/1)
==========================  =====  ==========================================================

Size ``K' + 12`` (48 by default). The target is the nearest delivery zone while the robot carries a
requested package, else the nearest requested package nobody carries (no target, all zeros, when
other robots carry every requested package).

``observation_layout='paper'``: the 36 values the paper's Unity agents actually read (its scene
declared 36 and ML-Agents truncated what it wrote to that size): own x / width, y / height,
heading in degrees / 360 (in ``[0, 1)``), velocity x, y (m/s), carrying (6); then 10 slots of 3 for
the other robots in index order (relative x, y in metres, carrying), zero where a robot is more
than 10 m away or the slot is unused. The packages and zones the scene wrote after those fall
beyond the 36 values, as they did there.

The global ``"state"`` (``[B, 8 n + 4 P]`` float32): per robot x / width, y / height, sin, cos,
velocity x, y / move_speed, carrying, carrying a requested package; then per package
x / width, y / height, requested, carried.
"""

from __future__ import annotations

import math

import torch

from warehouse_marl.envs.continuous import dynamics, lidar
from warehouse_marl.envs.continuous.config import ContinuousWarehouseConfig
from warehouse_marl.envs.continuous.layout import Layout
from warehouse_marl.envs.continuous.types import N_ACTIONS, Action, ContinuousState

PAPER_SIZE = 36
PAPER_ROBOT_SLOTS = 10
PAPER_NEIGHBOUR_RANGE = 10.0


class Observer:
    """Builds observations, the state and action masks from a :class:`ContinuousState`."""

    def __init__(self, config: ContinuousWarehouseConfig, layout: Layout, rules: dynamics.Rules):
        self.config, self.layout, self.rules = config, layout, rules
        self.offsets = lidar.ray_offsets(config.n_rays, layout.size.device)
        self.fan = lidar.ray_fan(config.n_rays, layout.size.device)
        self.diagonal = math.hypot(config.width, config.height)
        self.lidar_size = config.n_rays * (2 if config.lidar_hit_types else 1)
        if config.observation_layout == "paper":
            self.size = PAPER_SIZE
        else:
            self.size = self.lidar_size + 12
        self.state_size = 8 * config.n_robots + 4 * config.n_packages
        # Robot i's neighbour slots list the other robots in index order, skipping itself: [n, n - 1].
        n = config.n_robots
        everyone = torch.arange(n).expand(n, n)
        self.paper_order = everyone[~torch.eye(n, dtype=torch.bool)].view(n, n - 1).to(layout.size.device)

    # ------------------------------------------------------------------ bounds (for the specs)
    def observation_bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``([D], [D])`` low and high of one robot's observation."""
        if self.config.observation_layout == "paper":
            low = torch.zeros(PAPER_SIZE)
            high = torch.ones(PAPER_SIZE)
            speed = self.config.move_speed
            low[3:5], high[3:5] = -speed, speed
            slots = torch.arange(6, PAPER_SIZE)
            relative = (slots - 6) % 3 < 2
            low[slots[relative]], high[slots[relative]] = -self.diagonal, self.diagonal
            return low, high
        low, high = torch.zeros(self.size), torch.ones(self.size)
        own = self.lidar_size
        low[own + 2:own + 6] = -1.0  # sin, cos, velocity
        low[own + 8:own + 10] = -1.0  # target ahead / left
        return low, high

    # ------------------------------------------------------------------ outputs
    def observe(self, state: ContinuousState) -> torch.Tensor:
        """``[B, n, D]`` float32."""
        if self.config.observation_layout == "paper":
            return self.paper(state)
        config, size = self.config, self.layout.size
        distance, hit = lidar.cast(self.layout, state.robot_pos, state.robot_heading, self.fan,
                                   config.robot_radius, config.lidar_range, hits=config.lidar_hit_types)
        parts = [distance / config.lidar_range]
        if config.lidar_hit_types:
            parts.append(hit.to(distance.dtype) / 3)
        target, has_target, carrying_requested, _ = dynamics.targets(self.layout, self.rules, state)
        heading = state.robot_heading
        cos, sin = heading.cos(), heading.sin()
        relative = torch.where(has_target.unsqueeze(-1), target - state.robot_pos, torch.zeros_like(target))
        ahead = relative[..., 0] * cos + relative[..., 1] * sin
        left = relative[..., 1] * cos - relative[..., 0] * sin
        parts += [
            state.robot_pos / size,
            torch.stack([sin, cos], -1),
            (state.robot_velocity / config.move_speed).clamp(-1, 1),
            (state.robot_carrying >= 0).to(distance.dtype).unsqueeze(-1),
            carrying_requested.to(distance.dtype).unsqueeze(-1),
            torch.stack([ahead, left, relative.norm(dim=-1)], -1) / self.diagonal,
            has_target.to(distance.dtype).unsqueeze(-1),
        ]
        return torch.cat(parts, -1)

    def paper(self, state: ContinuousState) -> torch.Tensor:
        """The paper's 36-value layout (see the module docstring), ``[B, n, 36]``."""
        pos, n = state.robot_pos, self.config.n_robots
        carrying = (state.robot_carrying >= 0).to(pos.dtype)
        degrees = torch.remainder(torch.rad2deg(state.robot_heading), 360.0) / 360.0
        own = torch.cat([pos / self.layout.size, degrees.unsqueeze(-1), state.robot_velocity,
                         carrying.unsqueeze(-1)], -1)  # [B, n, 6]
        relative = pos.unsqueeze(1) - pos.unsqueeze(2)  # [B, i, j, 2]
        near = relative.norm(dim=-1) <= PAPER_NEIGHBOUR_RANGE
        others = torch.cat([relative, carrying.unsqueeze(1).expand(-1, n, -1).unsqueeze(-1)], -1)  # [B, i, j, 3]
        others = torch.where(near.unsqueeze(-1), others, torch.zeros_like(others))
        order = self.paper_order
        slots = others.gather(2, order.view(1, n, n - 1, 1).expand(pos.shape[0], n, n - 1, 3))
        slots = slots.flatten(-2)[..., :3 * PAPER_ROBOT_SLOTS]
        values = torch.cat([own, slots], -1)
        pad = PAPER_SIZE - values.shape[-1]
        if pad > 0:
            values = torch.cat([values, values.new_zeros(*values.shape[:-1], pad)], -1)
        return values

    def global_state(self, state: ContinuousState) -> torch.Tensor:
        """``[B, 8 n + 4 P]`` float32 (see the module docstring)."""
        config, size = self.config, self.layout.size
        _, _, carrying_requested, requested = dynamics.targets(self.layout, self.rules, state)
        dtype = state.robot_pos.dtype
        robots = torch.cat([
            state.robot_pos / size, state.robot_heading.sin().unsqueeze(-1), state.robot_heading.cos().unsqueeze(-1),
            (state.robot_velocity / config.move_speed).clamp(-1, 1),
            (state.robot_carrying >= 0).to(dtype).unsqueeze(-1), carrying_requested.to(dtype).unsqueeze(-1),
        ], -1)
        carried = dynamics.holder_matrix(state.robot_carrying, config.n_packages).any(1)
        packages = torch.cat([state.package_pos / size, requested.to(dtype).unsqueeze(-1),
                              carried.to(dtype).unsqueeze(-1)], -1)
        return torch.cat([robots.flatten(1), packages.flatten(1)], -1)

    def action_mask(self, state: ContinuousState) -> torch.Tensor:
        """``[B, n, 6]`` bool: moves and turns always; PICKUP_DROP while carrying (a drop) or with a free
        package within ``pickup_range``."""
        carried = dynamics.holder_matrix(state.robot_carrying, self.config.n_packages).any(1)
        distance = (state.robot_pos.unsqueeze(2) - state.package_pos.unsqueeze(1)).norm(dim=-1)
        reachable = ((distance <= self.config.pickup_range) & ~carried.unsqueeze(1)).any(-1)
        toggle = (state.robot_carrying >= 0) | reachable
        mask = torch.ones(*toggle.shape, N_ACTIONS, dtype=torch.bool, device=toggle.device)
        mask[..., int(Action.PICKUP_DROP)] = toggle
        return mask
