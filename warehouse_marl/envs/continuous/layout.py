"""The static floor plan: shelf rectangles, package homes, delivery zones and spawn points.

Shelf blocks are laid out as RWARE's are: a grid of ``shelf_columns x shelf_rows`` blocks in the
upper part of the floor with aisles between them, and the delivery zones along the bottom wall.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from warehouse_marl.envs.continuous.config import ContinuousWarehouseConfig


@dataclass(frozen=True, repr=False)
class Layout:
    """Tensors describing one floor (shared by every environment of a batch).

    Attributes:
        size: ``[2]`` (width, height).
        shelf_low, shelf_high: ``[S, 2]`` the rectangles' lower-left and upper-right corners.
        package_home: ``[P, 2]`` each package's home position (on a shelf's centre line).
        zone_center: ``[Z, 2]`` delivery zone centres (discs of ``config.zone_radius``).
        spawn_points: ``[C, 2]`` candidate robot positions at reset: a lattice of free points
            at least one robot diameter apart, so any ``n_robots`` of them never overlap.
        shelf_boxes: the shelves as Python floats ``(low_x, low_y, high_x, high_y)`` (constants that
            compiled code folds in).
    """

    config: ContinuousWarehouseConfig
    size: torch.Tensor
    shelf_low: torch.Tensor
    shelf_high: torch.Tensor
    package_home: torch.Tensor
    zone_center: torch.Tensor
    spawn_points: torch.Tensor
    shelf_boxes: tuple[tuple[float, float, float, float], ...] = ()

    @property
    def n_shelves(self) -> int:
        return self.shelf_low.shape[0]


    def __repr__(self) -> str:
        width, height = self.size.tolist()
        return (f"Layout({width} x {height} m, {self.n_shelves} shelves, {self.package_home.shape[0]} packages, "
                f"{self.zone_center.shape[0]} zones, {self.spawn_points.shape[0]} spawn points)")


def make_layout(config: ContinuousWarehouseConfig, device: torch.device | str = "cpu") -> Layout:
    """Build the floor plan of ``config``; ValueError when robots could not pass or not all fit."""
    width, height, radius = config.width, config.height, config.robot_radius
    columns, rows = config.shelf_columns, config.shelf_rows
    low, high = config.shelf_region
    pitch_x, pitch_y = width / columns, (high - low) / rows
    aisle_x, aisle_y = pitch_x - config.shelf_length, pitch_y - config.shelf_depth
    if aisle_x / 2 < 2 * radius or aisle_y / 2 < 2 * radius:
        raise ValueError(f"the aisles between shelf blocks ({aisle_x:.2f} m across, {aisle_y:.2f} m along) are too "
                         f"narrow for robots of radius {radius}: each half-aisle must be at least a robot diameter "
                         f"({2 * radius:.2f} m); use shorter/shallower shelves or fewer blocks")
    center_x = torch.tensor([pitch_x * (c + 0.5) for c in range(columns)], dtype=torch.float64)
    center_y = torch.tensor([low + pitch_y * (r + 0.5) for r in range(rows)], dtype=torch.float64)
    centers = torch.stack(torch.meshgrid(center_x, center_y, indexing="xy"), -1).reshape(-1, 2)  # row-major
    half = torch.tensor([config.shelf_length / 2, config.shelf_depth / 2], dtype=torch.float64)
    shelf_low, shelf_high = centers - half, centers + half

    n_shelves, n_packages = centers.shape[0], config.n_packages
    package = torch.arange(n_packages)
    block, slot = package % n_shelves, package // n_shelves
    per_block = torch.bincount(block, minlength=n_shelves)
    along = (slot.double() + 0.5) / per_block[block].double()
    package_home = torch.stack([shelf_low[block, 0] + along * config.shelf_length, centers[block, 1]], -1)

    zone_center = torch.tensor([[width * (z + 0.5) / config.n_zones, config.zone_y] for z in range(config.n_zones)],
                               dtype=torch.float64)

    margin = 0.05
    spacing = 2 * radius + margin
    xs = torch.arange(radius + margin, width - radius - margin + 1e-9, spacing, dtype=torch.float64)
    ys = torch.arange(radius + margin, height - radius - margin + 1e-9, spacing, dtype=torch.float64)
    points = torch.stack(torch.meshgrid(xs, ys, indexing="xy"), -1).reshape(-1, 2)
    gap = disc_rectangle_gap(points[:, None], shelf_low, shelf_high)  # [C, S]
    spawn_points = points[(gap > radius + margin).all(1)] if n_shelves else points
    if spawn_points.shape[0] < config.n_robots:
        raise ValueError(f"{config.n_robots} robots of radius {radius} do not fit on the free floor "
                         f"({spawn_points.shape[0]} spawn points): use fewer robots or a larger floor")

    def put(value: torch.Tensor) -> torch.Tensor:
        return value.to(device=device, dtype=torch.float32)

    return Layout(config=config, size=put(torch.tensor([width, height])), shelf_low=put(shelf_low),
                  shelf_high=put(shelf_high), package_home=put(package_home), zone_center=put(zone_center),
                  spawn_points=put(spawn_points),
                  shelf_boxes=tuple(tuple(box) for box in torch.cat([shelf_low, shelf_high], 1).float().tolist()))


def disc_rectangle_gap(points: torch.Tensor, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
    """Distance from ``points`` ``[..., 1, 2]`` to axis-aligned rectangles ``[S, 2]`` (0 inside): ``[..., S]``."""
    outside = torch.maximum(low - points, points - high).clamp(min=0)
    return outside.norm(dim=-1)
