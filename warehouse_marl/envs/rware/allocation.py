"""Central task allocation over RWARE (``env.task_allocation=true``): the hierarchy's upper layer.

:class:`TaskAllocation` is a TorchRL transform over :class:`~warehouse_marl.envs.rware.RwareEnv`. From
the full simulator state it gives every robot one task, and appends it to the robot's FLATTENED
observation, so that the learned policy only has to move and to load / unload:

* a free robot (carrying nothing) is sent to a requested shelf that stands on the floor: the free robots
  without a task and the requested shelves nobody is sent to are matched by minimum total travel
  (:func:`assign`, ``scipy.optimize.linear_sum_assignment``); a robot's travel to a shelf is the empty
  drive there (Manhattan distance plus the turns it needs: exact for an empty robot, which drives under
  shelves) plus the shelf's Manhattan distance to its nearest goal (so that, with more shelves than
  robots, shelves near a goal are fetched first);
* a robot carrying a requested shelf is sent to the goal nearest to it (Manhattan distance);
* a robot carrying a shelf that is not requested (it has just delivered it: under RWARE's rules it keeps
  carrying it, and a loaded robot cannot pass under shelves, so it is not free until it puts the shelf
  down on a free shelf cell, off the highways) is sent to a free shelf cell, the carriers without a task
  and the free cells nobody is sent to matched by minimum total travel as above.

Tasks are recomputed only in the warehouses where the request queue or a robot's status (free, carrying
a requested shelf, carrying another) changed since the previous step, or that were reset; there, only
the robots whose task ended or became impossible (its shelf taken by another robot or no longer
requested, its drop cell taken) are given a new one, so a robot's target does not jump while it drives.
No path is planned.

Appended to ``(group, "observation")`` ``[*B, n, D]`` (``D`` grows by :data:`ALLOCATION_FEATURES`, 5):
``target_dx, target_dy`` (the target's cell minus the robot's, in cells, or divided by ``W - 1, H - 1``
with ``normalised_coordinates``; 0, 0 without a task), then one flag per task kind: ``fetching``,
``delivering``, ``returning`` (all 0 without a task). The observation spec's bounds are widened to
match (the relative coordinates may be negative).

Cost: every step, a few ``[B, n]`` comparisons find the warehouses whose requests or robots' status
changed; only those are looked at. There, all is batched over them, costs are computed for the robots to
match only, and matching problems with one robot or one candidate (most of them: a robot that has just
delivered or dropped its shelf) are one batched ``argmin``; only a warehouse with two or more robots
*and* two or more candidates to match (every warehouse at a reset) calls ``linear_sum_assignment`` on its
own, in a Python loop over those warehouses only. ``benchmarks/allocation_cost.py`` measures it on the
ladder: 2-4 µs of CPU per robot-step under random play, about as much as the env's own step, the solver
~5 % of it (benchmarks/README.md).
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs import Transform

from warehouse_marl.envs.rware.rware_env import RwareEnv
from warehouse_marl.envs.rware.types import Direction, ObservationType, WarehouseState

NO_TASK, FETCH, DELIVER, RETURN = 0, 1, 2, 3  # task kinds; the flags are one-hot over FETCH..RETURN
ALLOCATION_FEATURES = ("target_dx", "target_dy", "fetching", "delivering", "returning")
FREE, CARRYING_REQUESTED, CARRYING_OTHER = 0, 1, 2  # a robot's status
UP, DOWN, LEFT, RIGHT = (int(d) for d in Direction)
UNREACHABLE = 1e9  # the cost of a candidate that is not on offer


def assign(costs: np.ndarray) -> list[tuple[int, int]]:
    """Minimum-total-cost assignment of rows (robots) to columns (tasks), at most one each:
    ``scipy.optimize.linear_sum_assignment`` (rectangular: min(rows, columns) pairs)."""
    if costs.size == 0:
        return []
    rows, cols = linear_sum_assignment(costs)
    return list(zip(rows.tolist(), cols.tolist()))


def empty_travel(x: torch.Tensor, y: torch.Tensor, heading: torch.Tensor, target_x: torch.Tensor,
                 target_y: torch.Tensor) -> torch.Tensor:
    """Steps for an empty robot at ``(x, y)`` facing ``heading`` to reach ``(target_x, target_y)``: the
    Manhattan distance plus the turns (90° each) it needs, exact on RWARE's open floor. Broadcasts."""
    dx, dy = target_x - x, target_y - y
    facing_x = ((heading == RIGHT) & (dx > 0)) | ((heading == LEFT) & (dx < 0))
    facing_y = ((heading == DOWN) & (dy > 0)) | ((heading == UP) & (dy < 0))
    against_x = ((heading == LEFT) & (dx > 0)) | ((heading == RIGHT) & (dx < 0))
    against_y = ((heading == UP) & (dy > 0)) | ((heading == DOWN) & (dy < 0))
    move_x, move_y = dx != 0, dy != 0
    both = move_x & move_y
    turns = torch.where(both, torch.where(facing_x | facing_y, 1, 2), 0)
    turns = torch.where(move_x & ~move_y, torch.where(facing_x, 0, torch.where(against_x, 2, 1)), turns)
    turns = torch.where(move_y & ~move_x, torch.where(facing_y, 0, torch.where(against_y, 2, 1)), turns)
    return dx.abs() + dy.abs() + turns


def match(wanting: torch.Tensor, offered: torch.Tensor, costs: torch.Tensor) -> tuple[torch.Tensor, int]:
    """Minimum-total-cost matching of the ``wanting`` robots to the ``offered`` candidates, per warehouse.

    Args:
        wanting: ``[E, n]`` bool, the robots to match. offered: ``[E, M]`` bool, the candidates.
        costs: ``[E, n, M]`` float, a robot's cost of each candidate.

    Returns:
        ``[E, n]`` int64, each robot's candidate (-1: none, e.g. fewer candidates than robots), and how
        many warehouses needed ``linear_sum_assignment`` (those with >= 2 robots and >= 2 candidates;
        a warehouse with one of either is one batched ``argmin``).
    """
    chosen = torch.full(wanting.shape, -1, dtype=torch.int64, device=wanting.device)
    robots, candidates = wanting.sum(1), offered.sum(1)
    if not bool((robots > 0).any() & (candidates > 0).any()):
        return chosen, 0
    masked = costs.masked_fill(~offered[:, None, :], UNREACHABLE)
    # one robot: its cheapest candidate
    one_robot = (robots == 1) & (candidates >= 1)
    best_candidate = masked.argmin(2)
    chosen = torch.where(wanting & one_robot[:, None], best_candidate, chosen)
    # one candidate, several robots: the cheapest robot takes it
    one_candidate = (candidates == 1) & (robots >= 2)
    if bool(one_candidate.any()):
        only = offered.to(torch.int8).argmax(1)  # the one offered column
        column_costs = masked.gather(2, only[:, None, None].expand(-1, masked.shape[1], 1))[..., 0]
        best_robot = column_costs.masked_fill(~wanting, UNREACHABLE).argmin(1)
        takes = one_candidate[:, None] & (torch.arange(wanting.shape[1], device=wanting.device) == best_robot[:, None])
        chosen = torch.where(takes, only[:, None], chosen)
    several = ((robots >= 2) & (candidates >= 2)).nonzero().squeeze(1)
    if several.numel():
        cost_np = costs[several].cpu().numpy()
        wanting_np, offered_np = wanting[several].cpu().numpy(), offered[several].cpu().numpy()
        rows_out, cols_out, envs_out = [], [], []
        for k in range(len(several)):  # only the warehouses with a real matching problem
            rows, cols = np.flatnonzero(wanting_np[k]), np.flatnonzero(offered_np[k])
            for row, col in assign(cost_np[k][np.ix_(rows, cols)]):
                envs_out.append(k)
                rows_out.append(rows[row])
                cols_out.append(cols[col])
        if envs_out:
            index = torch.as_tensor(np.array([envs_out, rows_out, cols_out]), dtype=torch.int64, device=chosen.device)
            chosen[several[index[0]], index[1]] = index[2]
    return chosen, int(several.numel())


def pack(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The True columns of each row of ``mask`` ``[E, n]``, packed to the left: ``(index, valid)``, both
    ``[E, k]`` with ``k`` the most True in a row (at least 1), ``index`` -1 where ``valid`` is False."""
    width = max(int(mask.sum(1).max()), 1)
    index = torch.full((mask.shape[0], width), -1, dtype=torch.int64, device=mask.device)
    rows, columns = mask.nonzero(as_tuple=True)
    index[rows, (mask.long().cumsum(1) - 1)[rows, columns]] = columns
    return index, index >= 0


class TaskAllocation(Transform):
    """Each robot's task from the central allocation, appended to its FLATTENED observation (see the module
    docstring for the rules and the five features).

    Args:
        env: the :class:`~warehouse_marl.envs.rware.RwareEnv` this transform is put over (it reads the env's
            live simulator state each step: ``get_state`` would copy and convert it every step).

    Attributes:
        kind: ``[B, n]`` int64, each robot's task kind (:data:`NO_TASK`, :data:`FETCH`, :data:`DELIVER`,
            :data:`RETURN`). target: ``[B, n]`` int64, its target cell (padded flat cell of the env's
            :class:`~warehouse_marl.envs.rware.geometry.Geometry`; -1 without a task).
        reallocations: warehouses (summed over steps) in which tasks were recomputed.
        solver_calls: calls of ``linear_sum_assignment`` (one per warehouse and matching problem with
            >= 2 robots and >= 2 candidates).
    """

    def __init__(self, env: RwareEnv):
        if not isinstance(env, RwareEnv):
            raise TypeError(f"TaskAllocation goes over an RwareEnv, got {type(env).__name__}")
        if env.config.observation_type != ObservationType.FLATTENED:
            raise ValueError(f"env.task_allocation=true appends each robot's task to RWARE's FLATTENED observation; "
                             f"this env's observation_type is {env.config.observation_type.name.lower()}: set "
                             f"env.overrides.observation_type=flattened")
        key = (env.group, "observation")
        super().__init__(in_keys=[key], out_keys=[key])
        self.observation_key = key
        self.__dict__["_warehouse"] = env  # not an nn.Module child: the env holds this transform, not the reverse
        geometry = env.geometry
        self.geometry, self.n_shelves = geometry, env.layout.n_shelves
        goal_x, goal_y = geometry.cell_x[geometry.goal_cells], geometry.cell_y[geometry.goal_cells]
        # static per-cell tables ([C + 1]): the nearest goal (Manhattan distance, the first one on a tie), the
        # distance to it (the loaded leg of fetching a shelf there), and a cell's index among the shelf cells
        goal_distance = (geometry.cell_x[:, None] - goal_x).abs() + (geometry.cell_y[:, None] - goal_y).abs()
        self.to_goal, nearest = goal_distance.min(1)
        self.nearest_goal = geometry.goal_cells[nearest]
        self.shelf_cells = geometry.shelf_home  # [S] the non-highway cells (every shelf starts on one)
        self.shelf_slot = torch.full((geometry.n_cells + 1,), self.n_shelves, dtype=torch.int64, device=env.device)
        self.shelf_slot[self.shelf_cells] = torch.arange(self.n_shelves, device=env.device)
        width, height = env.layout.width, env.layout.height
        self.span = (max(width - 1, 1), max(height - 1, 1))  # the largest |dx|, |dy|
        scale = self.span if env.config.normalised_coordinates else (1, 1)
        self.scale = torch.tensor(scale, dtype=torch.float32, device=env.device)
        self.flags = torch.eye(4, device=env.device)[:, 1:]  # kind -> (fetching, delivering, returning)
        B, n = env.num_envs, env.n_agents
        self.kind = torch.zeros(B, n, dtype=torch.int64, device=env.device)
        self.target = torch.full((B, n), -1, dtype=torch.int64, device=env.device)
        self.last_status: torch.Tensor | None = None
        self.last_queue: torch.Tensor | None = None
        self.reallocations = self.solver_calls = 0

    # ------------------------------------------------------------------ the allocation
    def _state(self) -> WarehouseState:
        state = self.__dict__["_warehouse"]._state  # the live tensors (read only)
        if state is None:
            raise RuntimeError("TaskAllocation needs the env to be reset first")
        return state

    def _status(self, state: WarehouseState) -> torch.Tensor:
        carrying = state.carried_shelf < self.n_shelves
        requested = state.requested.gather(1, state.carried_shelf)  # the "no shelf" entry is never requested
        return torch.where(carrying, torch.where(requested, CARRYING_REQUESTED, CARRYING_OTHER), FREE)

    def forget(self) -> None:
        """Drop every task: the next step or reset recomputes them all (call it after ``env.set_state``,
        which replaces the state behind this transform's back)."""
        self.kind.zero_()
        self.target.fill_(-1)
        self.last_status = self.last_queue = None

    def update(self, reset: torch.Tensor | None = None) -> None:
        """Recompute the tasks where the requests or a robot's status changed, or ``reset`` ``[B]`` is True."""
        state = self._state()
        status, queue = self._status(state), state.request_queue
        if self.last_status is None:
            changed = torch.ones(status.shape[0], dtype=torch.bool, device=status.device)
        else:
            changed = (status != self.last_status).any(1) | (queue != self.last_queue).any(1)
        if reset is not None:
            changed = changed | reset
            self.kind[reset] = NO_TASK
            self.target[reset] = -1
        self.last_status, self.last_queue = status, queue.clone()
        if bool(changed.any()):
            self._reallocate(changed.nonzero().squeeze(1), state, status)

    def _reallocate(self, envs: torch.Tensor, state: WarehouseState, status: torch.Tensor) -> None:
        geometry, n_shelves = self.geometry, self.n_shelves
        cell, heading = state.agent_cell[envs], state.agent_dir[envs]
        status, kind, target = status[envs], self.kind[envs], self.target[envs]
        shelf_grid = state.shelf_grid[envs].long()
        carried = state.carried_shelf[envs]
        E, n = cell.shape
        is_carried = torch.zeros(E, n_shelves + 1, dtype=torch.bool, device=cell.device).scatter_(1, carried, True)
        is_carried[:, n_shelves] = False

        def standing_at(cells: torch.Tensor) -> torch.Tensor:  # a shelf stands there (not on a robot)
            shelf = shelf_grid.gather(1, cells.clamp(min=0))
            return (shelf < n_shelves) & ~is_carried.gather(1, shelf)

        # which tasks go on
        requested = state.requested[envs]
        shelf_at_target = shelf_grid.gather(1, target.clamp(min=0))
        fetch_goes_on = ((kind == FETCH) & (status == FREE) & standing_at(target)
                         & requested.gather(1, shelf_at_target))
        delivery_goes_on = (kind == DELIVER) & (status == CARRYING_REQUESTED)
        return_goes_on = (kind == RETURN) & (status == CARRYING_OTHER) & ~standing_at(target)
        goes_on = fetch_goes_on | delivery_goes_on | return_goes_on
        kind = torch.where(goes_on, kind, NO_TASK)
        target = torch.where(goes_on, target, -1)
        x, y = geometry.cell_x[cell], geometry.cell_y[cell]

        # deliver: the nearest goal
        delivering = ~goes_on & (status == CARRYING_REQUESTED)
        kind = torch.where(delivering, DELIVER, kind)
        target = torch.where(delivering, self.nearest_goal[cell], target)

        def send(wanting: torch.Tensor, cells: torch.Tensor, offered: torch.Tensor, extra: torch.Tensor | None):
            """Each ``wanting`` robot's matched cell among the ``offered`` ``cells`` ``[E, M]`` (-1: none),
            ``[E, n]``; the costs are computed for the wanting robots only (usually one or two of n)."""
            robots, real = pack(wanting)
            safe, cell_safe = robots.clamp(min=0), cells.clamp(min=0)
            costs = empty_travel(x.gather(1, safe)[..., None], y.gather(1, safe)[..., None],
                                 heading.gather(1, safe)[..., None], geometry.cell_x[cell_safe][:, None],
                                 geometry.cell_y[cell_safe][:, None])
            if extra is not None:
                costs = costs + extra[:, None]
            chosen, calls = match(real, offered, costs.float())
            self.solver_calls += calls
            sent = torch.full_like(wanting, -1, dtype=torch.int64)
            got = chosen >= 0
            rows = got.nonzero(as_tuple=True)
            sent[rows[0], robots[rows]] = cells[rows[0], chosen[rows]]
            return sent

        # return: the free shelf cells nobody is sent to, matched by total travel
        returning = ~goes_on & (status == CARRYING_OTHER)
        if bool(returning.any()):
            # free shelf cells: no shelf there, or a carrier's (its shelf is on board); as many as carried shelves
            # (<= n: RWARE's reset puts a shelf on every one); less those a carrier is already sent to
            free = torch.cat([shelf_grid.index_select(1, self.shelf_cells) == n_shelves,
                              torch.zeros(E, 1, dtype=torch.bool, device=cell.device)], 1)
            carrier_slots = torch.where(status != FREE, self.shelf_slot[cell], n_shelves)
            free.scatter_(1, carrier_slots, True)
            free.scatter_(1, torch.where(return_goes_on, self.shelf_slot[target.clamp(min=0)], n_shelves), False)
            slots, offered = pack(free[:, :n_shelves])
            free_cells = torch.where(offered, self.shelf_cells[slots.clamp(min=0)], -1)
            sent = send(returning, free_cells, offered, None)
            kind = torch.where(sent >= 0, RETURN, kind)
            target = torch.where(sent >= 0, sent, target)

        # fetch: the requested standing shelves nobody is sent to, matched by total travel
        fetching = ~goes_on & (status == FREE)
        if bool(fetching.any()):
            queue = state.request_queue[envs]
            shelf_cell = state.shelf_cell[envs].gather(1, queue)
            taken = is_carried.scatter(1, torch.where(fetch_goes_on, shelf_at_target, n_shelves), True)
            offered = ~taken.gather(1, queue)  # standing (not carried) and nobody sent to it yet
            sent = send(fetching, shelf_cell, offered, self.to_goal[shelf_cell])
            kind = torch.where(sent >= 0, FETCH, kind)
            target = torch.where(sent >= 0, sent, target)

        self.kind[envs], self.target[envs] = kind, target
        self.reallocations += E

    def features(self) -> torch.Tensor:
        """``[B, n, 5]`` float32: :data:`ALLOCATION_FEATURES` of every robot's current task."""
        geometry, state = self.geometry, self._state()
        has_task = self.kind != NO_TASK
        target = self.target.clamp(min=0)
        dx = torch.where(has_task, geometry.cell_x[target] - geometry.cell_x[state.agent_cell], 0)
        dy = torch.where(has_task, geometry.cell_y[target] - geometry.cell_y[state.agent_cell], 0)
        relative = torch.stack([dx, dy], -1).float() / self.scale
        return torch.cat([relative, self.flags[self.kind]], -1)

    # ------------------------------------------------------------------ Transform
    def _append(self, tensordict: TensorDictBase) -> TensorDictBase:
        observation = tensordict.get(self.observation_key)
        tensordict.set(self.observation_key, torch.cat([observation, self.features().to(observation.dtype)], -1))
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self.update()
        return self._append(next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        B = self.kind.shape[0]
        reset = torch.ones(B, dtype=torch.bool, device=self.kind.device) if reset is None else reset.reshape(B, -1).any(1)
        self.update(reset)
        return self._append(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = observation_spec[self.observation_key]
        *batch, size = spec.shape
        extra = len(ALLOCATION_FEATURES)
        span = torch.tensor(self.span, dtype=torch.float32, device=spec.device) / self.scale.to(spec.device)
        low_extra = torch.cat([-span, torch.zeros(extra - 2, device=spec.device)]).to(spec.dtype)
        high_extra = torch.cat([span, torch.ones(extra - 2, device=spec.device)]).to(spec.dtype)
        shape = (*batch, size + extra)
        low = torch.cat([spec.space.low.expand(*batch, size), low_extra.expand(*batch, extra)], -1)
        high = torch.cat([spec.space.high.expand(*batch, size), high_extra.expand(*batch, extra)], -1)
        observation_spec[self.observation_key] = Bounded(low=low, high=high, shape=shape, dtype=spec.dtype,
                                                         device=spec.device)
        return observation_spec
