"""LIDAR ray casting, vectorised over environments x robots x rays.

Rays start at a robot's centre; ray ``k`` points at ``heading + 2 pi k / n_rays`` (ray 0 straight
ahead, counter-clockwise). Each ray returns the distance to the first wall, shelf rectangle or
other robot's disc it meets, capped at ``lidar_range``, and what it hit.
"""

from __future__ import annotations

import math

import torch

from warehouse_marl.envs.continuous.layout import Layout
from warehouse_marl.envs.continuous.types import HIT_NOTHING, HIT_ROBOT, HIT_SHELF, HIT_WALL


def ray_offsets(n_rays: int, device: torch.device | str = "cpu") -> torch.Tensor:
    """``[K]`` ray angles relative to the heading (radians)."""
    return torch.arange(n_rays, device=device, dtype=torch.float32) * (2 * math.pi / n_rays)


def cast(layout: Layout, robot_pos: torch.Tensor, robot_heading: torch.Tensor, offsets: torch.Tensor,
         radius: float, max_range: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Cast every robot's rays.

    Args:
        robot_pos: ``[B, n, 2]``; robot_heading: ``[B, n]``; offsets: ``[K]`` (:func:`ray_offsets`).
        radius: the robots' radius (other robots are discs of it; a robot does not see itself).
        max_range: rays end here.

    Returns:
        ``(distance [B, n, K] in metres, at most max_range; hit [B, n, K] int64, HIT_* codes)``.
    """
    angle = robot_heading.unsqueeze(-1) + offsets  # [B, n, K]
    dx, dy = angle.cos(), angle.sin()
    # Keep every division finite: a ray exactly parallel to an axis gets a negligible component.
    tiny = 1e-9
    dx = torch.where(dx.abs() < tiny, torch.full_like(dx, tiny), dx)
    dy = torch.where(dy.abs() < tiny, torch.full_like(dy, tiny), dy)
    inv_x, inv_y = 1.0 / dx, 1.0 / dy
    px, py = robot_pos[..., 0:1], robot_pos[..., 1:2]  # [B, n, 1]
    width, height = layout.size[0], layout.size[1]

    # Walls: the robot is inside the floor, so the exit distance along each axis is positive.
    wall_x = torch.where(dx > 0, (width - px) * inv_x, -px * inv_x)
    wall_y = torch.where(dy > 0, (height - py) * inv_y, -py * inv_y)
    distance = torch.minimum(wall_x, wall_y)
    hit = torch.full_like(distance, HIT_WALL, dtype=torch.int64)

    # Shelves: the slab method against each rectangle ([B, n, K, S]).
    if layout.n_shelves:
        ix, iy = inv_x.unsqueeze(-1), inv_y.unsqueeze(-1)
        t1x = (layout.shelf_low[:, 0] - px.unsqueeze(-1)) * ix
        t2x = (layout.shelf_high[:, 0] - px.unsqueeze(-1)) * ix
        t1y = (layout.shelf_low[:, 1] - py.unsqueeze(-1)) * iy
        t2y = (layout.shelf_high[:, 1] - py.unsqueeze(-1)) * iy
        near = torch.maximum(torch.minimum(t1x, t2x), torch.minimum(t1y, t2y))
        far = torch.minimum(torch.maximum(t1x, t2x), torch.maximum(t1y, t2y))
        shelf = torch.where((near <= far) & (far > 0), near.clamp(min=0), torch.full_like(near, math.inf)).amin(-1)
        hit = torch.where(shelf < distance, HIT_SHELF, hit)
        distance = torch.minimum(distance, shelf)

    # Other robots: ray-disc intersection ([B, n, n, K]).
    n = robot_pos.shape[1]
    if n > 1:
        relative = robot_pos.unsqueeze(1) - robot_pos.unsqueeze(2)  # [B, i, j, 2]: j seen from i
        along = relative[..., 0:1] * dx.unsqueeze(2) + relative[..., 1:2] * dy.unsqueeze(2)  # [B, i, j, K]
        squared = relative.square().sum(-1, keepdim=True)
        chord_sq = radius * radius - (squared - along.square())
        self_pair = torch.eye(n, dtype=torch.bool, device=robot_pos.device).view(1, n, n, 1)
        visible = (chord_sq >= 0) & (along > 0) & ~self_pair
        robots = torch.where(visible, along - chord_sq.clamp(min=0).sqrt(), torch.full_like(along, math.inf))
        robots = robots.amin(2)
        hit = torch.where(robots < distance, HIT_ROBOT, hit)
        distance = torch.minimum(distance, robots)

    hit = torch.where(distance > max_range, HIT_NOTHING, hit)
    return distance.clamp(max=max_range), hit
