"""Observations of the warehouse state, in the reference's layouts.

FLATTENED (per agent, float32, ``8 + K * (7 + msg_bits)`` values with ``K = (2s + 1)^2``)::

    [x, y, carrying, dir one-hot (UP, DOWN, LEFT, RIGHT), on_highway]
    then for each window cell, row-major (dy outer, dx inner), not rotated:
    [has_agent, agent dir one-hot, (agent message bits), has_shelf, shelf_requested]

Empty and out-of-map cells read ``[0, 1, 0, 0, 0, (0...), 0, 0]``, as in the reference.
IMAGE is ``[channels, 2s + 1, 2s + 1]`` rotated to the agent's heading unless
``directional=False``; IMAGE_DICT adds ``features = [dir one-hot, on_highway, carrying]``.
DICT mirrors the reference's nested dictionary as a nested TensorDict.
"""

from __future__ import annotations

import torch

from warehouse_marl.envs.rware.geometry import Geometry
from warehouse_marl.envs.rware.types import ImageLayer, WarehouseState


def _extend(values: torch.Tensor, fill) -> torch.Tensor:
    """Append one neutral entry along dim 1, so that "none" indices (n or S) can gather it."""
    pad = values.new_full((values.shape[0], 1, *values.shape[2:]), fill)
    return torch.cat([values, pad], dim=1)


def _gather_cells(grid: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
    """``grid[b, cells[b, ...]]`` for a ``[B, C + 1]`` grid and ``[B, ...]`` cells."""
    return grid.gather(1, cells.reshape(cells.shape[0], -1)).view(cells.shape)


def _gather_agents(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``values[b, index[b, ...]]`` for ``[B, n + 1]`` or ``[B, n + 1, F]`` values."""
    flat = index.reshape(index.shape[0], -1)
    if values.dim() == 3:
        features = values.shape[2]
        return values.gather(1, flat[..., None].expand(-1, -1, features)).view(*index.shape, features)
    return values.gather(1, flat).view(index.shape)


class ObservationBuilder:
    """Computes observations and the global state from a :class:`WarehouseState`."""

    def __init__(self, geometry: Geometry, n_agents: int, n_shelves: int, msg_bits: int,
                 normalised_coordinates: bool, image_layers: tuple[ImageLayer, ...], directional: bool):
        self.geometry = geometry
        self.n_agents, self.n_shelves, self.msg_bits = n_agents, n_shelves, msg_bits
        self.normalised = normalised_coordinates
        self.image_layers = image_layers
        self.directional = directional
        device = geometry.device
        # Window-cell table indexed by agent_code * 3 + shelf_code, where agent_code is 0 (none)
        # or 1 + direction and shelf_code is 0 (none), 1 (shelf) or 2 (requested shelf).
        table = torch.zeros(15, 7)
        for agent_code in range(5):
            for shelf_code in range(3):
                row = table[agent_code * 3 + shelf_code]
                row[0] = float(agent_code > 0)
                row[1 + max(agent_code - 1, 0)] = 1.0
                row[5] = float(shelf_code > 0)
                row[6] = float(shelf_code == 2)
        self.cell_table = table.to(device)
        self.eye4 = torch.eye(4, device=device)
        self.side = 2 * geometry.sensor_range + 1
        self.window_size = self.side**2
        scale = [max(geometry.width - 1, 1), max(geometry.height - 1, 1)] if normalised_coordinates else [1, 1]
        self.coordinate_scale = torch.tensor(scale, dtype=torch.float32, device=device)
        # Per-cell tables of what a step would otherwise recompute from the cell (one lookup each):
        # (x, y) as float32 (normalised if asked: the same division, done once), on_highway as float32,
        # and the goal mask of the global state.
        xy = torch.stack([geometry.cell_x, geometry.cell_y], dim=-1).float()
        self.cell_coordinates = xy / self.coordinate_scale if normalised_coordinates else xy
        self.cell_highway = geometry.highway.float()
        self.goal_layer = geometry.goal[geometry.map_cells].to(torch.uint8)
        # Row-major position on the floor (0 .. H * W - 1) of each in-map cell, for the global state.
        self.map_index = torch.zeros(geometry.n_cells + 1, dtype=torch.int64, device=device)
        self.map_index[geometry.map_cells] = torch.arange(geometry.map_cells.numel(), device=device)

    @property
    def flat_size(self) -> int:
        return 8 + self.window_size * (7 + self.msg_bits)

    # ---------------------------------------------------------------- shared pieces
    def _window_contents(self, state: WarehouseState, rotated: bool):
        """Agent and shelf indices in each agent's window: two ``[B, n, K]`` tensors."""
        offsets = self.geometry.rotated_window[state.agent_dir] if rotated else self.geometry.window
        cells = state.agent_cell[..., None] + offsets
        return cells, _gather_cells(state.agent_grid, cells).long(), _gather_cells(state.shelf_grid, cells).long()

    def _self_features(self, state: WarehouseState):
        carrying = (state.carried_shelf < self.n_shelves).float()
        on_highway = self.cell_highway[state.agent_cell]
        return carrying, self.eye4[state.agent_dir], on_highway

    def _coordinates(self, state: WarehouseState) -> torch.Tensor:
        """``[B, n, 2]`` float32 (x, y), normalised to [0, 1] with ``normalised_coordinates``."""
        return self.cell_coordinates[state.agent_cell]

    # ---------------------------------------------------------------- observation types
    def flattened(self, state: WarehouseState) -> torch.Tensor:
        """``[B, n, 8 + K * (7 + msg_bits)]`` float32."""
        _, agents, shelves = self._window_contents(state, rotated=False)
        n = self.n_agents
        heading = _extend(state.agent_dir + 1, 0)
        agent_code = _gather_agents(heading, agents)
        shelf_code = torch.where(shelves < self.n_shelves, 1 + _gather_agents(state.requested, shelves).long(), 0)
        code = agent_code * 3 + shelf_code
        # (index_select, not cell_table[code]: ~2.7x faster eagerly for [128, 128, 9] codes)
        cells = self.cell_table.index_select(0, code.view(-1)).view(*code.shape, 7)  # [B, n, K, 7]
        if self.msg_bits:
            message = _gather_agents(_extend(state.message, 0.0), agents)
            cells = torch.cat([cells[..., :5], message * (agents < n)[..., None], cells[..., 5:]], -1)
        carrying, direction, on_highway = self._self_features(state)
        own = torch.cat([self._coordinates(state), carrying[..., None], direction, on_highway[..., None]], -1)
        return torch.cat([own, cells.flatten(-2)], -1)

    def image(self, state: WarehouseState) -> torch.Tensor:
        """``[B, n, channels, 2s + 1, 2s + 1]`` float32, channels as ``image_layers``."""
        cells, agents, shelves = self._window_contents(state, rotated=self.directional)
        n, n_shelves = self.n_agents, self.n_shelves
        has_agent = agents < n
        layers = []
        for layer in self.image_layers:
            if layer == ImageLayer.SHELVES:
                value = shelves < n_shelves
            elif layer == ImageLayer.REQUESTS:
                value = _gather_agents(state.requested, shelves)
            elif layer == ImageLayer.AGENTS:
                value = has_agent
            elif layer == ImageLayer.AGENT_DIRECTION:
                value = _gather_agents(_extend(state.agent_dir + 1, 0), agents)
            elif layer == ImageLayer.AGENT_LOAD:
                value = _gather_agents(_extend(state.carried_shelf < n_shelves, False), agents)
            elif layer == ImageLayer.GOALS:
                value = self.geometry.goal[cells]
            else:  # ACCESSIBLE: inside the map and not occupied by an agent
                value = self.geometry.in_map[cells] & ~has_agent
            layers.append(value.float())
        image = torch.stack(layers, dim=2)
        return image.view(*image.shape[:3], self.side, self.side)

    def image_features(self, state: WarehouseState) -> torch.Tensor:
        """IMAGE_DICT's ``features``: ``[B, n, 6]`` = dir one-hot, on_highway, carrying."""
        carrying, direction, on_highway = self._self_features(state)
        return torch.cat([direction, on_highway[..., None], carrying[..., None]], -1)

    def dictionary(self, state: WarehouseState) -> dict:
        """DICT observation as nested dicts of ``[B, n, ...]`` tensors (see the env's spec)."""
        _, agents, shelves = self._window_contents(state, rotated=False)
        n, n_shelves = self.n_agents, self.n_shelves
        has_agent = agents < n
        location = self._coordinates(state) if self.normalised else self.geometry.xy_of(state.agent_cell)
        sensors = {
            "has_agent": has_agent.long(),
            "direction": _gather_agents(_extend(state.agent_dir, 0), agents),
            "has_shelf": (shelves < n_shelves).long(),
            "shelf_requested": _gather_agents(state.requested, shelves).long(),
        }
        if self.msg_bits:
            sensors["local_message"] = _gather_agents(_extend(state.message, 0.0), agents) * has_agent[..., None]
        own = {
            "location": location,
            "carrying_shelf": (state.carried_shelf < n_shelves).long()[..., None],
            "direction": state.agent_dir,
            "on_highway": self.geometry.highway[state.agent_cell].long()[..., None],
        }
        return {"self": own, "sensors": sensors}

    # ---------------------------------------------------------------- global views
    def global_state(self, state: WarehouseState) -> torch.Tensor:
        """``[B, 6, H, W]`` uint8 channels: shelves, requests, agents, agent_direction (heading
        + 1, 0 where no agent), agent_load, goals.

        Only the shelves channel reads every cell; requests, agents, heading and load are written at
        the ``R`` requested shelves' and the ``n`` agents' cells into zeros (scatters of ``O(R + n)``
        per env instead of a per-cell gather through the agent and shelf tables, which cost ~3x as much
        eagerly at 128 robots on a 6,500-cell floor). Under ``torch.compile`` the per-cell gather stays:
        it compiles to one fused loop, which measured faster there than the scatters (6.3 vs 9.1 ms at
        128 robots x 128 envs, one thread, loaded VM).
        """
        if torch.compiler.is_compiling():
            return self._global_state_by_cells(state)
        geometry = self.geometry
        batch, floor = state.agent_cell.shape[0], geometry.height * geometry.width
        byte = torch.uint8
        channels = torch.empty(batch, 6, floor, dtype=byte, device=state.agent_cell.device)
        torch.lt(state.shelf_grid.index_select(1, geometry.map_cells), self.n_shelves, out=channels[:, 0])
        channels[:, 1:5].zero_()
        requested_at = self.map_index[state.shelf_cell.gather(1, state.request_queue)]  # [B, R]
        channels[:, 1].scatter_(1, requested_at, 1)
        agent_at = self.map_index[state.agent_cell]  # [B, n]
        channels[:, 2].scatter_(1, agent_at, 1)
        channels[:, 3].scatter_(1, agent_at, (state.agent_dir + 1).to(byte))
        channels[:, 4].scatter_(1, agent_at, (state.carried_shelf < self.n_shelves).to(byte))
        channels[:, 5] = self.goal_layer
        return channels.view(-1, 6, geometry.height, geometry.width)

    def _global_state_by_cells(self, state: WarehouseState) -> torch.Tensor:
        """:meth:`global_state` as a gather per floor cell (what a compiled graph fuses best)."""
        cells = self.geometry.map_cells
        agents = state.agent_grid.index_select(1, cells).long()
        shelves = state.shelf_grid.index_select(1, cells).long()
        byte = torch.uint8
        channels = torch.stack([
            (shelves < self.n_shelves).to(byte),
            _gather_agents(state.requested, shelves).to(byte),
            (agents < self.n_agents).to(byte),
            _gather_agents(_extend(state.agent_dir.to(byte) + 1, 0), agents),
            _gather_agents(_extend(state.carried_shelf < self.n_shelves, False), agents).to(byte),
            # (a broadcast rather than an expand keeps this one fused kernel under torch.compile)
            (self.geometry.goal[self.geometry.map_cells] & (agents >= 0)).to(byte),
        ], dim=1)
        return channels.view(-1, 6, self.geometry.height, self.geometry.width)

    def action_mask(self, state: WarehouseState) -> torch.Tensor:
        """``[B, n, 5]`` bool: False for actions that certainly do nothing (a forward move off the
        map or, loaded, into a standing shelf; a toggle with nothing to pick up or on a highway)."""
        geometry, n_shelves = self.geometry, self.n_shelves
        cell = state.agent_cell
        ahead = cell + geometry.move_delta[state.agent_dir]
        carrying = state.carried_shelf < n_shelves
        occupant = state.agent_grid.gather(1, ahead).long()
        occupant_carrying = _gather_agents(_extend(carrying, False), occupant)
        blocked_by_shelf = carrying & (state.shelf_grid.gather(1, ahead) < n_shelves) & ~occupant_carrying
        forward = geometry.in_map[ahead] & ~blocked_by_shelf
        shelf_here = state.shelf_grid.gather(1, cell) < n_shelves
        toggle = torch.where(carrying, ~geometry.highway[cell], shelf_here)
        always = torch.ones_like(forward)
        return torch.stack([always, forward, always, always, toggle], dim=-1)


class FlatStateObservationBuilder(ObservationBuilder):
    """An :class:`ObservationBuilder` whose global state is the grid as one float32 vector ``[B, 6HW]``
    (channel-major: ``state.view(B, 6, H, W)`` gives the grid back): RWARE's ``state_format="flat"``."""

    def global_state(self, state: WarehouseState) -> torch.Tensor:
        return self.flatten_grid(super().global_state(state))

    @staticmethod
    def flatten_grid(grid: torch.Tensor) -> torch.Tensor:
        """``[B, 6, H, W]`` uint8 -> ``[B, 6HW]`` float32 (what any grid state becomes under ``"flat"``)."""
        return grid.flatten(1).to(torch.float32)
