"""Headless rendering of warehouse states to RGB frames (numpy only; videos: :mod:`warehouse_marl.envs.video`).

A frame of a ``H x W`` warehouse drawn with ``cell_size = c`` is ``[H * c + 1, W * c + 1, 3]``
uint8: every cell is a ``c x c`` tile whose first pixel row and column are the black grid line,
plus one closing line at the bottom and right. Row 0 of the image is ``y = 0``, so ``UP``
(``y - 1``) points up on screen, as in the reference's viewer.

The colours follow the reference (``rware/rendering.py``): white highways, dark grey goals,
dark slate blue shelves, teal requested shelves, dark orange agents, red agents carrying a
shelf, black heading marks. Storage cells (where shelves may stand) are a light grey so that
empty ones stay visible.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
from tensordict import TensorDictBase

from warehouse_marl.envs.arguments import integer_at_least
from warehouse_marl.envs.rware.layout import Layout

GRID_COLOUR = (0, 0, 0)
HIGHWAY_COLOUR = (255, 255, 255)
STORAGE_COLOUR = (228, 228, 236)
GOAL_COLOUR = (60, 60, 60)
SHELF_COLOUR = (72, 61, 139)
REQUESTED_SHELF_COLOUR = (0, 128, 128)
AGENT_COLOUR = (255, 140, 0)
LOADED_AGENT_COLOUR = (255, 0, 0)
HEADING_COLOUR = (0, 0, 0)

MIN_CELL_SIZE = 4
STATE_FIELDS = ("agent_pos", "agent_dir", "agent_carrying", "shelf_pos", "request_queue")


# ---------------------------------------------------------------------------- frames
class TileMasks(NamedTuple):
    """Boolean ``[c, c]`` stencils of one cell tile (row 0 and column 0 are the grid line)."""

    interior: np.ndarray
    shelf: np.ndarray
    agent_body: np.ndarray
    heading: np.ndarray  # [4, c, c], indexed by Direction (UP, DOWN, LEFT, RIGHT)


@lru_cache(maxsize=16)
def tile_masks(cell_size: int) -> TileMasks:
    """The stencils for ``cell_size``; cached because every frame of a video reuses them."""
    rows, cols = np.indices((cell_size, cell_size))
    interior = (rows > 0) & (cols > 0)
    padding = max(1, cell_size // 12)
    shelf = (rows > padding) & (cols > padding) & (rows < cell_size - padding) & (cols < cell_size - padding)
    # Continuous coordinates of pixel centres; the interior spans [1, cell_size].
    y, x = rows + 0.5, cols + 0.5
    centre = (1 + cell_size) / 2
    radius = (cell_size - 1) * 0.4
    agent_body = (y - centre) ** 2 + (x - centre) ** 2 <= radius**2
    half_width = max(0.5, cell_size / 16)
    # (distance along the heading, distance across it) for UP, DOWN, LEFT, RIGHT
    axes = ((centre - y, x - centre), (y - centre, x - centre), (centre - x, y - centre), (x - centre, y - centre))
    heading = np.stack([(along >= 0) & (along <= radius) & (np.abs(across) <= half_width) for along, across in axes])
    return TileMasks(interior, shelf, agent_body, heading)


def render_state(layout: Layout, state: TensorDictBase, cell_size: int = 24) -> np.ndarray:
    """Draw one warehouse state as an RGB image.

    Args:
        layout: the floor plan (``env.layout``).
        state: ONE environment's state, batch size ``[]``: an entry of ``env.get_state()``, e.g.
            ``env.get_state()[0]``. Uses ``agent_pos`` [n, 2] (x, y), ``agent_dir`` [n],
            ``agent_carrying`` [n] (-1 = none), ``shelf_pos`` [S, 2] (x, y), ``request_queue`` [R].
        cell_size: pixels per cell side, grid line included (>= 4).

    Returns:
        ``[H * cell_size + 1, W * cell_size + 1, 3]`` uint8.
    """
    cell_size = _checked_cell_size(cell_size)
    fields = _state_arrays(layout, state)
    masks = tile_masks(cell_size)
    tiles = _floor_tiles(layout, cell_size)
    requested = np.isin(np.arange(len(fields["shelf_pos"])), fields["request_queue"])
    shelf_colours = np.where(requested[:, None], REQUESTED_SHELF_COLOUR, SHELF_COLOUR)
    _paint(tiles, fields["shelf_pos"], shelf_colours, masks.shelf)
    loaded = fields["agent_carrying"] >= 0
    agent_colours = np.where(loaded[:, None], LOADED_AGENT_COLOUR, AGENT_COLOUR)
    _paint(tiles, fields["agent_pos"], agent_colours, masks.agent_body)
    _paint(tiles, fields["agent_pos"], np.asarray(HEADING_COLOUR), masks.heading[fields["agent_dir"]])
    return _close_grid(tiles)


def _checked_cell_size(cell_size: int) -> int:
    return integer_at_least("cell_size", cell_size, MIN_CELL_SIZE)


def _state_arrays(layout: Layout, state: TensorDictBase) -> dict[str, np.ndarray]:
    """The fields :func:`render_state` draws, as int64 numpy arrays, checked against ``layout``."""
    if not isinstance(state, TensorDictBase):
        raise ValueError(f"state must be a TensorDict from env.get_state()[env_index], got {type(state).__name__}")
    if state.batch_size != ():
        raise ValueError(f"render_state draws one environment: index the batched state first, e.g. "
                         f"env.get_state()[0] (got batch size {list(state.batch_size)})")
    missing = [key for key in STATE_FIELDS if key not in state.keys()]
    if missing:
        raise ValueError(f"state lacks field(s) {missing}; render_state needs {list(STATE_FIELDS)}")
    arrays = {key: state.get(key).detach().cpu().numpy().astype(np.int64) for key in STATE_FIELDS}
    for key in ("agent_pos", "shelf_pos"):
        xy = arrays[key]
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ValueError(f"state[{key!r}] must be [count, 2] (x, y), got shape {list(xy.shape)}")
        outside = (xy[:, 0] < 0) | (xy[:, 0] >= layout.width) | (xy[:, 1] < 0) | (xy[:, 1] >= layout.height)
        if outside.any():
            raise ValueError(f"state[{key!r}] has positions outside the {layout.width}x{layout.height} map: "
                             f"{xy[outside][:3].tolist()}")
    n_agents = len(arrays["agent_pos"])
    if arrays["agent_dir"].shape != (n_agents,) or arrays["agent_carrying"].shape != (n_agents,):
        raise ValueError(f"state['agent_dir'] and state['agent_carrying'] must be [{n_agents}], got "
                         f"{list(arrays['agent_dir'].shape)} and {list(arrays['agent_carrying'].shape)}")
    if ((arrays["agent_dir"] < 0) | (arrays["agent_dir"] > 3)).any():
        raise ValueError(f"state['agent_dir'] must be 0..3 (UP, DOWN, LEFT, RIGHT), got {arrays['agent_dir'].tolist()}")
    return arrays


def _floor_tiles(layout: Layout, cell_size: int) -> np.ndarray:
    """``[H, c, W, c, 3]`` uint8 canvas (a view per cell tile) with floor colours and grid lines."""
    floor = np.where(layout.highways[..., None], HIGHWAY_COLOUR, STORAGE_COLOUR).astype(np.uint8)
    if layout.goals:
        goal_x, goal_y = np.asarray(layout.goals).T
        floor[goal_y, goal_x] = GOAL_COLOUR
    tiles = np.broadcast_to(floor[:, None, :, None, :],
                            (layout.height, cell_size, layout.width, cell_size, 3)).copy()
    tiles[:, 0] = GRID_COLOUR
    tiles[:, :, :, 0] = GRID_COLOUR
    return tiles


def _paint(tiles: np.ndarray, xy: np.ndarray, colours: np.ndarray, masks: np.ndarray) -> None:
    """Colour the ``masks`` pixels of the tiles at ``xy`` ([k, 2] x, y) in place.

    ``colours`` is [k, 3] or [3]; ``masks`` is [c, c] or [k, c, c]. Positions must be distinct
    (they are: agents never share a cell, nor do shelves).
    """
    if len(xy) == 0:
        return
    xs, ys = xy[:, 0], xy[:, 1]
    # Advanced indices on axes 0 and 2 around a slice: the result is [k, c, c, 3].
    patches = tiles[ys, :, xs]
    colours = np.asarray(colours, dtype=np.uint8).reshape(-1, 1, 1, 3)
    masks = np.broadcast_to(masks, patches.shape[:3])
    tiles[ys, :, xs] = np.where(masks[..., None], colours, patches)


def _close_grid(tiles: np.ndarray) -> np.ndarray:
    """``[H * c + 1, W * c + 1, 3]``: the tiles as one image plus the closing bottom/right lines."""
    height, cell_size, width = tiles.shape[:3]
    image = np.empty((height * cell_size + 1, width * cell_size + 1, 3), dtype=np.uint8)
    image[:-1, :-1] = tiles.reshape(height * cell_size, width * cell_size, 3)
    image[-1] = GRID_COLOUR
    image[:, -1] = GRID_COLOUR
    return image
