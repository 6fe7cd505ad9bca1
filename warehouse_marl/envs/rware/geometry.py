"""Static index tables of a layout on a device: the padded grid every step works in.

The grid is padded by ``pad = max(sensor_range, 1)`` cells on each side, so that an agent's
observation window and its forward cell are always inside the tensor; out-of-map cells hold no
agent and no shelf, which is exactly how the reference reads them. Flat cell index::

    cell = (y + pad) * padded_width + (x + pad)

One extra slot, ``trash = padded_height * padded_width``, absorbs masked scatter writes.
"""

from __future__ import annotations

import numpy as np
import torch

from warehouse_marl.envs.rware.layout import Layout
from warehouse_marl.envs.rware.types import Action, Direction


class Geometry:
    """Index tables for ``layout`` with observation radius ``sensor_range``.

    Attributes (tensors on ``device``; ``C = padded_height * padded_width``):
        in_map, highway, goal: ``[C + 1]`` bool cell masks (False outside the map and at trash).
        cell_x, cell_y: ``[C + 1]`` int64 map coordinates of each cell.
        goal_cells: ``[G]`` goal cells, reference order. shelf_home: ``[S]`` initial shelf cells.
        map_cells: ``[H * W]`` the in-map cells in row-major order.
        move_delta: ``[4]`` cell offset of one step in each :class:`Direction`.
        window: ``[K]`` offsets of the ``(2s+1)^2`` window, row-major (dy outer, dx inner).
        rotated_window: ``[4, K]`` the window as seen facing each direction (reference rot90).
        turn: ``[5, 4]`` heading after ``(action, heading)``.
    """

    def __init__(self, layout: Layout, sensor_range: int, device: torch.device | str = "cpu"):
        self.layout = layout
        self.sensor_range = sensor_range
        self.pad = pad = max(sensor_range, 1)
        self.height, self.width = layout.height, layout.width
        self.padded_height, self.padded_width = layout.height + 2 * pad, layout.width + 2 * pad
        self.n_cells = self.padded_height * self.padded_width
        self.trash = self.n_cells
        self.device = torch.device(device)

        ys, xs = np.indices((self.padded_height, self.padded_width))
        xs, ys = (xs - pad).reshape(-1), (ys - pad).reshape(-1)
        in_map = (xs >= 0) & (xs < self.width) & (ys >= 0) & (ys < self.height)
        highway = np.zeros(self.n_cells, dtype=bool)
        highway[in_map] = layout.highways[ys[in_map], xs[in_map]]
        goal_cells = [self.cell(x, y) for x, y in layout.goals]
        goal = np.zeros(self.n_cells, dtype=bool)
        goal[goal_cells] = True
        shelf_home = [self.cell(int(x), int(y)) for x, y in layout.shelf_cells]
        map_y, map_x = np.indices((self.height, self.width))
        map_cells = (map_y.reshape(-1) + pad) * self.padded_width + map_x.reshape(-1) + pad

        s, side = sensor_range, 2 * sensor_range + 1
        dy, dx = np.meshgrid(np.arange(-s, s + 1), np.arange(-s, s + 1), indexing="ij")
        window = (dy * self.padded_width + dx).reshape(side, side)
        # The reference rotates the (rows, cols) window with np.rot90 so that the agent faces up.
        quarter_turns = {Direction.UP: 0, Direction.DOWN: 2, Direction.LEFT: 3, Direction.RIGHT: 1}
        rotated = np.stack([np.rot90(window, k=quarter_turns[d]).reshape(-1) for d in Direction])

        turn = np.tile(np.arange(4), (len(Action), 1))
        right_of = {Direction.UP: Direction.RIGHT, Direction.RIGHT: Direction.DOWN,
                    Direction.DOWN: Direction.LEFT, Direction.LEFT: Direction.UP}
        for d, r in right_of.items():
            turn[Action.RIGHT, d] = r
            turn[Action.LEFT, r] = d

        def t(array, dtype=torch.int64):
            return torch.as_tensor(np.asarray(array), dtype=dtype, device=self.device)

        def with_trash(mask):
            return t(np.append(mask, False), torch.bool)

        self.in_map = with_trash(in_map)
        self.highway = with_trash(highway)
        self.goal = with_trash(goal)
        self.cell_x = t(np.append(xs, 0))
        self.cell_y = t(np.append(ys, 0))
        self.goal_cells = t(goal_cells)
        self.goal_cell_list = tuple(goal_cells)  # python ints: static indices under torch.compile
        self.shelf_home = t(shelf_home)
        self.map_cells = t(map_cells)
        self.move_delta = t([-self.padded_width, self.padded_width, -1, 1])
        self.window = t(window.reshape(-1))
        self.rotated_window = t(rotated)
        self.turn = t(turn)

    def cell(self, x: int, y: int) -> int:
        return (y + self.pad) * self.padded_width + (x + self.pad)

    def cells_of(self, xy: torch.Tensor) -> torch.Tensor:
        """``[..., 2]`` (x, y) -> ``[...]`` flat padded cell indices."""
        return (xy[..., 1] + self.pad) * self.padded_width + xy[..., 0] + self.pad

    def xy_of(self, cells: torch.Tensor) -> torch.Tensor:
        """``[...]`` flat padded cells -> ``[..., 2]`` (x, y)."""
        return torch.stack([self.cell_x[cells], self.cell_y[cells]], dim=-1)
