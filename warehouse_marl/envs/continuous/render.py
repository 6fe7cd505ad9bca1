"""Top-down RGB pictures of one continuous warehouse (pure numpy: no display, no OpenGL).

Floor light grey, shelves dark grey, delivery zones green, packages orange (requested: red,
carried ones drawn on their robot), robots blue discs with a white heading tick (darker when
carrying), LIDAR rays thin yellow lines ending where they hit.
"""

from __future__ import annotations

import numpy as np

from warehouse_marl.envs.arguments import integer_at_least
from warehouse_marl.envs.continuous import dynamics, lidar
from warehouse_marl.envs.continuous.config import ContinuousWarehouseConfig
from warehouse_marl.envs.continuous.layout import Layout
from warehouse_marl.envs.continuous.observations import Observer
from warehouse_marl.envs.continuous.types import ContinuousState

FLOOR = (235, 235, 230)
SHELF = (110, 110, 115)
ZONE = (150, 215, 150)
PACKAGE = (240, 170, 60)
REQUESTED = (215, 50, 50)
ROBOT = (60, 110, 200)
ROBOT_LOADED = (25, 55, 130)
RAY = (225, 200, 40)
HEADING = (255, 255, 255)


def render_state(config: ContinuousWarehouseConfig, layout: Layout, observer: Observer, state: ContinuousState,
                 pixels_per_metre: int = 32, lidar_rays: bool = True) -> np.ndarray:
    """``[round(height * ppm), round(width * ppm), 3]`` uint8 of the first environment of ``state``
    (north = +y is up)."""
    scale = integer_at_least("pixels_per_metre", pixels_per_metre, 4)
    height_px, width_px = round(config.height * scale), round(config.width * scale)
    image = np.empty((height_px, width_px, 3), dtype=np.uint8)
    image[:] = FLOOR
    # Pixel centres in metres; row 0 is the top of the floor (y = height).
    xs = (np.arange(width_px) + 0.5) / scale
    ys = config.height - (np.arange(height_px) + 0.5) / scale
    grid_x, grid_y = np.meshgrid(xs, ys)

    def disc(center, radius, colour):
        image[(grid_x - center[0]) ** 2 + (grid_y - center[1]) ** 2 <= radius ** 2] = colour

    for center in layout.zone_center.cpu().numpy():
        disc(center, config.zone_radius, ZONE)
    for low, high in zip(layout.shelf_low.cpu().numpy(), layout.shelf_high.cpu().numpy()):
        image[(grid_x >= low[0]) & (grid_x <= high[0]) & (grid_y >= low[1]) & (grid_y <= high[1])] = SHELF

    pos = state.robot_pos[0].cpu().numpy()
    heading = state.robot_heading[0].cpu().numpy()
    carrying = state.robot_carrying[0].cpu().numpy()
    requested = dynamics.requested_mask(state.request_queue, config.n_packages)[0].cpu().numpy()
    packages = state.package_pos[0].cpu().numpy()

    if lidar_rays:
        distance, _ = lidar.cast(layout, state.robot_pos, state.robot_heading, observer.fan,
                                 config.robot_radius, config.lidar_range, hits=False)
        angles = (state.robot_heading.unsqueeze(-1) + observer.offsets)[0].cpu().numpy()
        distance = distance[0].cpu().numpy()
        steps = np.linspace(0.0, 1.0, max(8, int(config.lidar_range * scale)))
        px = pos[:, None, None, 0] + np.cos(angles)[..., None] * distance[..., None] * steps
        py = pos[:, None, None, 1] + np.sin(angles)[..., None] * distance[..., None] * steps
        columns = np.clip((px * scale).astype(int), 0, width_px - 1)
        rows = np.clip(((config.height - py) * scale).astype(int), 0, height_px - 1)
        image[rows.ravel(), columns.ravel()] = RAY

    carried = set(int(index) for index in carrying if index >= 0)
    half = max(0.12, config.robot_radius * 0.45)
    for index, (x, y) in enumerate(packages):
        if index in carried:
            continue
        box = (np.abs(grid_x - x) <= half) & (np.abs(grid_y - y) <= half)
        image[box] = REQUESTED if requested[index] else PACKAGE
    for robot, (x, y) in enumerate(pos):
        disc((x, y), config.robot_radius, ROBOT_LOADED if carrying[robot] >= 0 else ROBOT)
        if carrying[robot] >= 0:
            box = (np.abs(grid_x - x) <= half * 0.7) & (np.abs(grid_y - y) <= half * 0.7)
            image[box] = REQUESTED if requested[carrying[robot]] else PACKAGE
        tick = np.linspace(0.0, config.robot_radius, max(4, int(config.robot_radius * scale)))
        columns = np.clip(((x + np.cos(heading[robot]) * tick) * scale).astype(int), 0, width_px - 1)
        rows = np.clip(((config.height - (y + np.sin(heading[robot]) * tick)) * scale).astype(int), 0, height_px - 1)
        image[rows, columns] = HEADING
    return image
