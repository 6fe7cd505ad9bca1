"""The RWARE step of ONE warehouse on Python ints: what ``RwareEnv(num_envs=1)`` and the PettingZoo
adapter run on the CPU instead of the batched tensor step.

Why a second form of the rules: at one env the batched step (:mod:`~warehouse_marl.envs.rware.dynamics`)
is ~140 tensor ops of ~3 µs of eager PyTorch overhead each, on tensors of two to a few dozen
elements, and a compiled graph costs ~100 µs per call on this CPU (``benchmarks/README.md``). The
same rules on a handful of Python ints are a few dozen µs. The two forms are held together by tests:
the parity suite against ``rware==2.0.0`` runs through this one at ``num_envs=1``
(``tests/test_env_parity.py``) and a randomized test steps both forms from the same states and
requires identical states, infos and observations (``tests/test_one_env.py``).

It mirrors the batched functions step for step (same names: ``plan``, ``resolve``, ``apply``,
``settle``) and reads and writes the same :class:`~warehouse_marl.envs.rware.types.WarehouseState`
(batch 1): the grid caches and ``shelf_cell`` are updated in place, as :func:`dynamics.apply_moves`
does (except its write-only trash slots), every other changed field is a new tensor. The loops below
run over the agents of one warehouse (the batched form has none); it is used only where
``n_agents <= MAX_AGENTS`` (chain walks are ``O(n^2)`` in the worst case).
"""

from __future__ import annotations

import numpy as np
import torch

from warehouse_marl.envs.rware.dynamics import Rules
from warehouse_marl.envs.rware.geometry import Geometry
from warehouse_marl.envs.rware.observations import ObservationBuilder
from warehouse_marl.envs.rware.types import Action, RewardType, StepInfo, WarehouseState

MAX_AGENTS = 32
FORWARD, TOGGLE_LOAD = int(Action.FORWARD), int(Action.TOGGLE_LOAD)


def _tensor(values: list, dtype=np.int64) -> torch.Tensor:
    """A new tensor of Python values (through numpy: ``torch.tensor(list)`` costs ~4x as much)."""
    return torch.from_numpy(np.array(values, dtype=dtype))


class OneEnvStep:
    """``step(state, actions, draws) -> (state, info)`` for a batch of one, as :func:`dynamics.step`.

    Args:
        geometry, rules: the env's (its static tables are copied to Python lists once).
    """

    def __init__(self, geometry: Geometry, rules: Rules):
        self.rules = rules
        self.n, self.n_shelves = rules.n_agents, rules.n_shelves
        self.in_map = geometry.in_map.tolist()
        self.highway = geometry.highway.tolist()
        self.move_delta = geometry.move_delta.tolist()
        self.turn = geometry.turn.tolist()
        self.goals = geometry.goal_cell_list if rules.request_queue_size > 0 else ()
        self.n_candidates = rules.n_shelves - rules.request_queue_size

    def __call__(self, state: WarehouseState, actions: torch.Tensor,
                 draws: torch.Tensor) -> tuple[WarehouseState, StepInfo]:
        """One step. ``actions``: ``[1, n]`` int64 (``[1, n, 1 + msg_bits]`` with message bits), valid;
        ``draws``: ``[1, G]`` float32 uniforms (column ``k`` replaces the ``k``-th delivery's request)."""
        n, n_shelves, rules = self.n, self.n_shelves, self.rules
        if rules.msg_bits > 0:
            message = actions[..., 1:].to(torch.float32)
            act = [row[0] for row in actions.tolist()[0]]
        else:
            message = state.message
            act = actions.tolist()[0]
        # (``t.tolist()[0]``, not ``t[0].tolist()``: the index is a tensor op of its own)
        cell, heading, carried = state.agent_cell.tolist()[0], state.agent_dir.tolist()[0], state.carried_shelf.tolist()[0]
        agent_grid, shelf_grid = state.agent_grid.numpy()[0], state.shelf_grid.numpy()[0]
        carrying = [c < n_shelves for c in carried]

        # Requested moves, load-aware cancellation (as dynamics.plan_moves).
        target, asked = list(cell), [False] * n  # asked: FORWARD with the cell ahead in the map
        for i in range(n):
            if act[i] == FORWARD:
                ahead = cell[i] + self.move_delta[heading[i]]
                if self.in_map[ahead]:
                    asked[i] = True
                    occupant = agent_grid.item(ahead)
                    if not (carrying[i] and shelf_grid.item(ahead) < n_shelves
                            and not (occupant < n and carrying[occupant])):
                        target[i] = ahead
        moves, chain_ties = self.resolve(cell, target, agent_grid)
        new_cell = [t if m else c for t, m, c in zip(target, moves, cell)]
        blocked_moves = sum(a and not m for a, m in zip(asked, moves))
        turn = self.turn
        new_heading = [turn[a][h] for a, h in zip(act, heading)]

        # Pick up and drop (only off the highways), at the agent's cell before the step.
        has_delivered = state.has_delivered.tolist()[0]
        reward = [0.0] * n
        new_carried = list(carried)
        toggled = False
        for i in range(n):
            if act[i] == TOGGLE_LOAD:
                if carrying[i]:
                    if not self.highway[cell[i]]:
                        toggled = True
                        new_carried[i] = n_shelves
                        if rules.reward_type == RewardType.TWO_STAGE and has_delivered[i]:
                            reward[i] += 0.5
                        has_delivered[i] = False
                else:
                    shelf_here = shelf_grid.item(cell[i])
                    if shelf_here < n_shelves:
                        toggled = True
                        new_carried[i] = shelf_here
        idle_agents = sum(c == d and h == g and a == b for c, d, h, g, a, b
                          in zip(new_cell, cell, new_heading, heading, new_carried, carried))

        # The grid caches, in place (as dynamics.apply_moves): clear every old cell, then write.
        if new_cell != cell:
            shelf_cell = state.shelf_cell.numpy()[0]
            for i in range(n):
                if carrying[i] and moves[i]:
                    shelf_grid[cell[i]] = n_shelves
            for i in range(n):
                if carrying[i] and moves[i]:
                    shelf_grid[new_cell[i]] = carried[i]
                    shelf_cell[carried[i]] = new_cell[i]
            for i in range(n):
                agent_grid[cell[i]] = n
            for i in range(n):
                agent_grid[new_cell[i]] = i

        queue, requested, deliveries = self.settle(state, reward, has_delivered, agent_grid, shelf_grid, draws)
        step_count = state.step_count.item() + 1
        inactive_steps = 0 if deliveries else state.inactive_steps.item() + 1
        truncated = bool((rules.max_steps and step_count >= rules.max_steps)
                         or (rules.max_inactivity_steps and inactive_steps >= rules.max_inactivity_steps))

        new_state = state._replace(
            agent_cell=_tensor([new_cell]) if new_cell != cell else state.agent_cell,
            agent_dir=_tensor([new_heading]) if new_heading != heading else state.agent_dir,
            carried_shelf=_tensor([new_carried]) if toggled else state.carried_shelf,
            has_delivered=_tensor([has_delivered], np.bool_) if toggled or deliveries else state.has_delivered,
            message=message, request_queue=queue, requested=requested,
            step_count=_tensor([step_count]), inactive_steps=_tensor([inactive_steps]))
        info = StepInfo(reward=_tensor([reward], np.float32), deliveries=_tensor([deliveries]),
                        blocked_moves=_tensor([blocked_moves]), idle_agents=_tensor([idle_agents]),
                        chain_ties=_tensor([chain_ties]), truncated=_tensor([truncated], np.bool_))
        return new_state, info

    def resolve(self, cell: list[int], target: list[int], agent_grid: np.ndarray) -> tuple[list[bool], int]:
        """``(moves, chain ties)`` as :func:`movement.resolve_moves` decides them, on the successor graph
        walked agent by agent instead of by pointer doubling (see that module for the rules)."""
        n = self.n
        moving = [t != c for t, c in zip(target, cell)]
        if not any(moving):
            return moving, 0
        successor, into_empty = list(range(n)), [False] * n
        for i in range(n):
            if moving[i]:
                occupant = agent_grid.item(target[i])
                if occupant < n:
                    successor[i] = occupant
                else:
                    into_empty[i] = True
        # Each agent's chain: to a fixed point (its sink; a tree when the sink moves into an empty
        # cell) or into a cycle (a rotation of three or more commits, a swap of two does not).
        hops, path_of, in_tree, on_rotation = [0] * n, [None] * n, [False] * n, [False] * n
        for i in range(n):
            path, seen = [i], {i: 0}
            j = i
            while successor[j] != j:
                j = successor[j]
                if j in seen:
                    cycle = path[seen[j]:]
                    if i in cycle and len(cycle) > 2:
                        on_rotation[i] = True
                    break
                seen[j] = len(path)
                path.append(j)
            else:
                if into_empty[j]:
                    in_tree[i], hops[i], path_of[i] = True, len(path) - 1, path
        # Trees: the deepest chain through each agent; per target cell the entrant with the deepest
        # chain wins (ties: the lowest index); an agent commits when all agents ahead of it won.
        deepest = [-1] * n
        for i in range(n):
            if in_tree[i]:
                for j in path_of[i]:
                    deepest[j] = max(deepest[j], hops[i])
        key = [1 + deepest[i] * (n + 1) + (n - i) if in_tree[i] else 0 for i in range(n)]
        best_key: dict[int, int] = {}
        for i in range(n):
            if moving[i] and key[i] > best_key.get(target[i], 0):
                best_key[target[i]] = key[i]
        selected = [in_tree[i] and key[i] == best_key[target[i]] for i in range(n)]
        chain_ok = [in_tree[i] and all(selected[j] for j in path_of[i]) for i in range(n)]
        moves = [moving[i] and (chain_ok[i] or on_rotation[i]) for i in range(n)]
        ties = 0
        for i in range(n):
            if in_tree[i] and not selected[i] and deepest[i] == (best_key[target[i]] - 1) // (n + 1) \
                    and (into_empty[i] or chain_ok[successor[i]]):
                ties += 1
        return moves, ties

    def settle(self, state: WarehouseState, reward: list[float], has_delivered: list[bool],
               agent_grid: np.ndarray, shelf_grid: np.ndarray,
               draws: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, int]:
        """Deliveries goal by goal (as :func:`dynamics.settle`), updating ``reward`` and
        ``has_delivered`` in place: ``(request_queue, requested, deliveries)``."""
        n, n_shelves = self.n, self.n_shelves
        queue = state.request_queue.tolist()[0] if self.goals else []
        if not any(shelf_grid.item(goal) in queue for goal in self.goals):
            return state.request_queue, state.requested, 0
        uniforms = draws.tolist()[0]
        reward_type = self.rules.reward_type
        deliveries = 0
        for goal in self.goals:
            shelf = shelf_grid.item(goal)
            if shelf not in queue:
                continue
            replacement = self.draw_unrequested(queue, uniforms[deliveries])
            queue[queue.index(shelf)] = replacement
            deliveries += 1
            agent = agent_grid.item(goal)
            if reward_type == RewardType.GLOBAL:
                reward[:] = [r + 1.0 for r in reward]
            elif agent < n:
                if reward_type == RewardType.INDIVIDUAL:
                    reward[agent] += 1.0
                else:
                    reward[agent] += 0.5
                    has_delivered[agent] = True
        requested = np.zeros((1, n_shelves + 1), dtype=np.bool_)
        requested[0, queue] = True
        return _tensor([queue]), torch.from_numpy(requested), deliveries

    def draw_unrequested(self, queue: list[int], uniform: float) -> int:
        """The ``floor(u * n_candidates)``-th unrequested shelf, as :func:`dynamics._draw_unrequested`
        (the product in float32, as the tensor form computes it)."""
        answer = min(int(np.float32(uniform) * np.float32(self.n_candidates)), self.n_candidates - 1)
        for requested_shelf in sorted(queue):
            answer += requested_shelf <= answer
        return answer


class OneEnvFlatObservation:
    """``ObservationBuilder.flattened`` for a batch of one, on numpy copies of the builder's tables:
    ``state -> [1, n, 8 + K * (7 + msg_bits)]`` float32 (about 15 numpy operations of ~1 µs instead of
    ~35 tensor ops of ~3 µs; the same table lookups, so the same values, which the tests compare)."""

    def __init__(self, observer: ObservationBuilder):
        self.n, self.n_shelves, self.msg_bits = observer.n_agents, observer.n_shelves, observer.msg_bits
        self.window = observer.geometry.window.numpy()
        self.cell_table = observer.cell_table.numpy()
        # own features [x, y, carrying, direction one-hot, on_highway] by (cell, heading, carrying)
        coordinates, highway = observer.cell_coordinates.numpy(), observer.cell_highway.numpy()
        n_cells = coordinates.shape[0]
        own = np.zeros((n_cells, 4, 2, 8), dtype=np.float32)
        own[..., 0:2] = coordinates[:, None, None, :]
        own[:, :, 1, 2] = 1.0
        own[:, np.arange(4), :, 3 + np.arange(4)] = 1.0
        own[..., 7] = highway[:, None, None]
        self.own_table = own
        # window shelf code (0 none, 1 shelf, 2 requested) = present + requested, by shelf index
        self.shelf_present = (np.arange(self.n_shelves + 1) < self.n_shelves).astype(np.int64)
        # Per-agent codes with the "no agent" entry n last, refilled each call (np.append costs ~3x).
        self.agent_code = np.zeros(self.n + 1, dtype=np.int64)

    def __call__(self, state: WarehouseState) -> torch.Tensor:
        n = self.n
        cell, heading = state.agent_cell.numpy()[0], state.agent_dir.numpy()[0]
        carrying = state.carried_shelf.numpy()[0] < self.n_shelves
        cells = cell[:, None] + self.window  # [n, K]
        agents = state.agent_grid.numpy()[0][cells]
        shelves = state.shelf_grid.numpy()[0][cells]
        np.add(heading, 1, out=self.agent_code[:n])
        agent_code = self.agent_code[agents]  # 0 no agent, else 1 + heading
        shelf_code = (self.shelf_present + state.requested.numpy()[0])[shelves]
        window = self.cell_table[agent_code * 3 + shelf_code]  # [n, K, 7]
        if self.msg_bits:
            message = np.concatenate([state.message.numpy()[0], np.zeros((1, self.msg_bits), np.float32)])
            window = np.concatenate([window[..., :5], message[agents], window[..., 5:]], -1)
        own = self.own_table[cell, heading, carrying.astype(np.int64)]
        return torch.from_numpy(np.concatenate([own, window.reshape(n, -1)], -1)[None])


class OneEnvGlobalState:
    """``ObservationBuilder.global_state`` for a batch of one, on numpy: ``state -> [1, 6, H, W]`` uint8."""

    def __init__(self, observer: ObservationBuilder):
        geometry = observer.geometry
        self.n, self.n_shelves = observer.n_agents, observer.n_shelves
        self.map_cells = geometry.map_cells.numpy()
        self.goal_layer = observer.goal_layer.numpy()
        self.shape = (1, 6, geometry.height, geometry.width)
        # Per-agent (heading + 1, load) with the "no agent" row n last (zeros), refilled each call.
        self.agent_rows = np.zeros((2, self.n + 1), dtype=np.uint8)

    def __call__(self, state: WarehouseState) -> torch.Tensor:
        agents = state.agent_grid.numpy()[0][self.map_cells]
        shelves = state.shelf_grid.numpy()[0][self.map_cells]
        channels = np.empty((6, self.map_cells.shape[0]), dtype=np.uint8)
        channels[0] = shelves < self.n_shelves
        channels[1] = state.requested.numpy()[0][shelves]
        channels[2] = agents < self.n
        rows = self.agent_rows
        np.add(state.agent_dir.numpy()[0], 1, out=rows[0, :self.n], casting="unsafe")
        np.less(state.carried_shelf.numpy()[0], self.n_shelves, out=rows[1, :self.n], casting="unsafe")
        channels[3:5] = rows[:, agents]
        channels[5] = self.goal_layer
        return torch.from_numpy(channels.reshape(self.shape))
