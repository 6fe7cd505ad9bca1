"""The centralised planner as an algorithm (``algo=planner``): the classical reference a learned
return is read against. It learns nothing and runs through the same loop as ``algo=random``.

What it reads (the full state, from the TensorDict the loop already carries; no hook into the env):

* ``"state"`` ``[B, 6, H, W]`` (the RWARE family's native global state: shelves, requests, agents,
  heading, load, goals) for where the shelves stand, which are requested and where the goals are;
* ``(group, "observation")`` FLATTENED ``[B, n, D]``: each robot's own ``x, y, carrying, heading``
  (offsets 0-6), which ties robots to their actions (the state grid does not say which robot is where);
* ``"is_init"`` (TorchRL's ``InitTracker``, added by ``env_transforms``): a warehouse just reset, so its
  plans are dropped. At its first reset a warehouse's shelves stand exactly on the non-highway cells
  (RWARE's reset), which is how the planner learns the highways, which the state does not hold.

What it does each step, per warehouse (:mod:`~warehouse_marl.algorithms.planning` holds the search):

1. tasks from the state: a robot carrying a requested shelf delivers it to a goal (the nearest, plus a
   penalty per robot already heading there) and then takes it back to a free shelf cell it holds from
   the pick-up on (in practice the cell it came from: a shelf cell is free only while its shelf is
   carried, and each carrier holds one), in one search; the robots left free are assigned the
   unclaimed requested shelves by minimum total travel (``scipy.optimize.linear_sum_assignment`` on
   robots x shelves: the empty drive there, plus ``goal_weight`` x the loaded drive on to the nearest
   goal, 0 by default); a free robot without a shelf that stands on a highway drives off it (under a
   standing shelf) to clear the way;
2. paths: cooperative A* over (cell, heading, time) against a space-time reservation table (vertices,
   swaps, and a *park* at every path's end), robots planned one by one, those carrying first. A robot
   is replanned only when its task changes or its last search failed (retried every step), so a step
   costs a few searches, not ``n``; any deviation from the plan (none happens under RWARE's rules
   when the table is consistent) drops every plan and replans them all;
3. actions: each robot's next step on its path (FORWARD / LEFT / RIGHT / NOOP) and TOGGLE_LOAD where
   it stands at its pick-up or drop cell.

Why cooperative A* with a reservation table rather than PIBT: RWARE robots turn before they move, so
one-step rules such as PIBT need rotation-aware variants whose guarantees RWARE's simultaneous chain
resolution does not keep; a reserved plan without vertex or swap conflicts is instead executed exactly
by RWARE (following into a vacated cell is allowed, swaps are not), which the plan check verifies
every step. The price is the search: one A* per replanned robot, ``O(path length)`` expansions
without conflicts (a path is 20-60 steps on the ladder) and up to ``max_expansions`` with them, in
Python; the loop over the ``B`` warehouses of a batch is Python too (planning time per step grows
with ``B``: evaluate with few envs). ``benchmarks/planner_scale.py`` measures it per rung.

Statistics (``extra_metrics``, logged as ``planner/…`` in each log row, from the collection policy):
``ms_per_step`` (planning wall time per env-step), ``searches_per_step``, ``failed_searches_per_step``,
``stranded_robots`` (the robot-episodes in which a robot with a task made no progress, same cell, heading
and load, for ``stranded_steps`` steps in a row: the planner's deadlocks) and ``stranded_fraction`` (their
share of all robot-episodes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import InitTracker

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, register
from warehouse_marl.algorithms.planning import (
    FAR,
    NOOP,
    TOGGLE,
    UP,
    Floor,
    Reservations,
    free_distances,
    path_actions,
    plan_path,
)
from warehouse_marl.algorithms.settings import AlgoSettings, check_positive
from warehouse_marl.envs.keys import STATE
from warehouse_marl.envs.rware.allocation import assign

SHELVES, REQUESTS, AGENTS, HEADING, LOAD, GOALS = range(6)  # channels of RWARE's "state"
PICKUP, DELIVER, RETURN, CLEAR = "pickup", "deliver", "return", "clear"


@dataclass
class PlannerSettings(AlgoSettings):
    """``algo=planner``: centralised assignment + cooperative A*; nothing is learned.

    Attributes:
        max_expansions: A* nodes expanded per search before it gives up (the robot waits, retried next step).
        slack: steps beyond the conflict-free travel time a path may take (waits, detours).
        goal_penalty: steps added to a goal's distance per robot already delivering there (spreads robots
            over the goals).
        stranded_steps: steps without progress after which a robot with a task counts as stranded.
        goal_weight: weight of a shelf's loaded drive to its nearest goal in the assignment's cost (robot x
            shelf: the empty drive to the shelf + ``goal_weight`` x that drive). 0 (the default) assigns by
            the empty drive alone, which delivers more (``docs/planner.md``): over an episode the shelves
            fetched are close to uniform whatever the weight (each delivery draws a uniform request, and
            the queue holds only ``n`` of them), so favouring shelves near a goal mostly lengthens the
            empty drives.
    """

    name: str = "planner"
    num_envs: int = 4
    frames_per_batch: int = 400
    max_expansions: int = 12000
    slack: int = 40
    goal_penalty: int = 4
    stranded_steps: int = 50
    goal_weight: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("algo", max_expansions=self.max_expansions, slack=self.slack,
                       stranded_steps=self.stranded_steps)
        for name in ("goal_penalty", "goal_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"algo.{name} must be >= 0, got {getattr(self, name)}")


@dataclass
class Task:
    """What a robot is doing: ``kind`` toward ``target`` (a flat cell); a delivery also names the shelf
    cell it takes the shelf back to afterwards (``then``), planned in the same search."""

    kind: str
    target: int
    then: int = -1


class WarehousePlan:
    """The planner's memory of one warehouse: tasks, the reservation table and each robot's path."""

    def __init__(self, floor: Floor, n_agents: int, settings: PlannerSettings):
        self.floor, self.n, self.settings = floor, n_agents, settings
        self.time = 0
        self.table = Reservations()
        self.tasks: list[Task | None] = [None] * n_agents
        self.paths: list[list[tuple[int, int]] | None] = [None] * n_agents  # from path_start on
        self.path_start = [0] * n_agents
        self.needs_plan = [True] * n_agents
        self.retry_at = [0] * n_agents
        self.origin = [-1] * n_agents  # the shelf cell a carrier picked its shelf up from
        self.failures = [0] * n_agents
        self.searches = self.failed = 0
        self.still = np.zeros(n_agents, dtype=np.int64)
        self.stranded = np.zeros(n_agents, dtype=bool)
        self.last_pose: np.ndarray | None = None

    # ------------------------------------------------------------------ bookkeeping
    def expected(self, robot: int) -> tuple[int, int] | None:
        path = self.paths[robot]
        if path is None:
            return None
        offset = self.time - self.path_start[robot]
        return path[min(offset, len(path) - 1)]

    def replan_everything(self, cells, headings) -> None:
        """Drop every path: each robot parks where it stands until it is planned again."""
        self.table = Reservations()
        for robot in range(self.n):
            self.paths[robot] = [(int(cells[robot]), int(headings[robot]))]
            self.path_start[robot] = self.time
            self.table.reserve(robot, self.paths[robot], self.time)
            self.needs_plan[robot] = True

    # ------------------------------------------------------------------ one step
    def act(self, cells: np.ndarray, headings: np.ndarray, carrying: np.ndarray, shelves: np.ndarray,
            requested: np.ndarray) -> np.ndarray:
        """Actions ``[n]`` for the robots at ``cells`` / ``headings`` / ``carrying`` (``[n]`` each), with
        ``shelves`` and ``requested`` the ``[C]`` bool grids of the state."""
        floor, n = self.floor, self.n
        pose = np.stack([cells, headings, carrying.astype(np.int64)], 1)
        if self.last_pose is not None:
            moved = (pose != self.last_pose).any(1)
            self.still = np.where(moved, 0, self.still + 1)
            has_task = np.array([task is not None and task.kind != CLEAR for task in self.tasks])
            self.stranded |= has_task & (self.still >= self.settings.stranded_steps)
        self.last_pose = pose
        if any(self.expected(r) != (int(cells[r]), int(headings[r])) for r in range(n)):
            self.replan_everything(cells, headings)
        if self.time % 64 == 0:
            self.table.prune(self.time)

        standing = shelves.copy()
        standing[cells[carrying]] = False  # shelves on the floor, not on a robot
        self._update_tasks(cells, headings, carrying, standing, requested)
        order = sorted(range(n), key=lambda r: (not carrying[r], r))
        for robot in order:
            if self.needs_plan[robot] and self.tasks[robot] is not None and self.time >= self.retry_at[robot]:
                self._plan(robot, int(cells[robot]), int(headings[robot]), bool(carrying[robot]))

        actions = np.full(n, NOOP, dtype=np.int64)
        for robot in range(n):
            path, offset = self.paths[robot], self.time - self.path_start[robot]
            if path is not None and offset + 1 < len(path):
                actions[robot] = path_actions(path[offset:offset + 2])[0]
                continue
            task = self.tasks[robot]
            if task is not None and task.target == cells[robot]:
                if task.kind == PICKUP and not carrying[robot] and standing[cells[robot]]:
                    actions[robot] = TOGGLE
                elif task.kind == RETURN and carrying[robot] and not floor.highway[cells[robot]]:
                    actions[robot] = TOGGLE
        self.time += 1
        return actions

    def _update_tasks(self, cells, headings, carrying, standing, requested) -> None:
        floor, n, tasks = self.floor, self.n, self.tasks
        # what robots are heading for, so that no two take the same shelf, drop cell or parking cell
        claimed = {task.target for task in tasks if task is not None and task.kind != DELIVER}
        claimed |= {task.then for task in tasks if task is not None and task.kind == DELIVER}
        delivering = {}
        for task in tasks:
            if task is not None and task.kind == DELIVER:
                delivering[task.target] = delivering.get(task.target, 0) + 1
        free = []
        for robot in range(n):
            cell, task = int(cells[robot]), tasks[robot]
            if carrying[robot] and task is not None and task.kind == PICKUP:
                self.origin[robot] = task.target
            if carrying[robot]:
                if requested[cell]:  # a requested shelf on board: to a goal, then back to a shelf cell
                    if task is None or task.kind != DELIVER or (task.then >= 0 and standing[task.then]):
                        goal = self._choose_goal(cell, int(headings[robot]), delivering)
                        mine = {task.target, task.then} if task else set()
                        drop = self._choose_drop(robot, goal, UP, standing, claimed - mine, cells)
                        self._set_task(robot, Task(DELIVER, goal, drop), claimed, delivering)
                elif task is not None and task.kind == DELIVER and task.then >= 0 and not standing[task.then]:
                    # delivered: the planned path goes on to the drop cell
                    self._set_task(robot, Task(RETURN, task.then), claimed, delivering, keep_path=True)
                elif task is None or task.kind != RETURN or standing[task.target]:
                    target = self._choose_drop(robot, cell, int(headings[robot]), standing,
                                               claimed - {task.target} if task else claimed, cells)
                    self._set_task(robot, Task(RETURN, target) if target >= 0 else None, claimed, delivering)
                continue
            if task is not None and task.kind == PICKUP and standing[task.target] and requested[task.target]:
                continue  # on its way to a shelf that is still waiting
            if task is not None and task.kind == CLEAR and standing[task.target]:
                continue
            self._set_task(robot, None, claimed, delivering)
            free.append(robot)
        if not free:
            return
        waiting = np.flatnonzero(requested & standing)
        waiting = np.array([c for c in waiting if int(c) not in claimed], dtype=np.int64)
        unassigned = list(free)
        if len(waiting):
            costs = np.stack([free_distances(floor, int(cells[r]), int(headings[r]), waiting) for r in free])
            if self.settings.goal_weight:
                costs = costs + self.settings.goal_weight * self._to_goal(waiting)[None, :]
            for row, col in assign(costs.astype(float)):
                robot = free[row]
                self._set_task(robot, Task(PICKUP, int(waiting[col])), claimed, delivering)
                unassigned.remove(robot)
        for robot in unassigned:  # nothing to fetch: keep the highways and the free shelf cells clear
            cell = int(cells[robot])
            if floor.highway[cell] or not standing[cell]:
                spot = self._choose_parking(cell, int(headings[robot]), standing, requested, claimed, cells)
                if spot >= 0:
                    self._set_task(robot, Task(CLEAR, spot), claimed, delivering)

    def _set_task(self, robot, task, claimed, delivering, keep_path: bool = False) -> None:
        old = self.tasks[robot]
        if old == task:
            return
        if old is not None:
            if old.kind == DELIVER:
                delivering[old.target] -= 1
                claimed.discard(old.then)
            else:
                claimed.discard(old.target)
        if task is not None:
            if task.kind == DELIVER:
                delivering[task.target] = delivering.get(task.target, 0) + 1
                claimed.add(task.then)
            else:
                claimed.add(task.target)
        self.tasks[robot] = task
        if not keep_path:
            self.needs_plan[robot] = True
            self.retry_at[robot] = self.failures[robot] = 0

    def _to_goal(self, cells: np.ndarray) -> np.ndarray:
        """Loaded steps from each shelf cell to its nearest goal (best heading), cached per floor."""
        cache = getattr(self.floor, "_shelf_to_goal", None)
        if cache is None:
            cache = np.full(self.floor.n_cells, FAR, dtype=np.int64)
            for goal in self.floor.goal_cells:
                cache = np.minimum(cache, self.floor.loaded_best_heading(self.floor.loaded_distance(int(goal))))
            self.floor._shelf_to_goal = cache
        return np.minimum(cache[cells], 10 * (self.floor.height + self.floor.width))

    def _choose_goal(self, cell, heading, delivering) -> int:
        floor, penalty = self.floor, self.settings.goal_penalty
        scores = [floor.loaded_estimate(floor.loaded_distance(int(g)), cell, heading) + penalty * delivering.get(int(g), 0)
                  for g in floor.goal_cells]
        return int(floor.goal_cells[int(np.argmin(scores))])

    def _choose_drop(self, robot, cell, heading, standing, claimed, cells) -> int:
        """Where ``robot`` takes its shelf back: the free shelf cell (no shelf, not claimed, no other robot
        on it) nearest to ``cell``, or the cell it picked the shelf up from (free unless another robot
        took it since, so a carrier always has one); -1 if there is none."""
        floor = self.floor
        candidates = floor.shelf_cells[~standing[floor.shelf_cells]]
        occupied = {int(c) for other, c in enumerate(cells) if other != robot}
        candidates = [int(c) for c in candidates if int(c) not in claimed and int(c) not in occupied]
        origin = self.origin[robot]
        if origin >= 0 and not standing[origin] and origin not in claimed and origin not in candidates:
            candidates.append(origin)
        candidates = np.array(candidates, dtype=np.int64)
        if not len(candidates):
            return -1
        # rank by the straight-line estimate, then measure the few nearest exactly
        rough = free_distances(floor, cell, heading, candidates)
        nearest = candidates[np.argsort(rough, kind="stable")[:8]]
        exact = [floor.loaded_estimate(floor.loaded_distance(int(c)), cell, heading) for c in nearest]
        return int(nearest[int(np.argmin(exact))])

    def _choose_parking(self, cell, heading, standing, requested, claimed, cells) -> int:
        """The nearest cell under a standing, unrequested shelf, for an idle robot on a highway."""
        floor = self.floor
        spots = floor.shelf_cells[standing[floor.shelf_cells] & ~requested[floor.shelf_cells]]
        occupied = set(int(c) for c in cells)
        spots = np.array([c for c in spots if int(c) not in claimed and int(c) not in occupied], dtype=np.int64)
        if not len(spots):
            return -1
        return int(spots[int(np.argmin(free_distances(floor, cell, heading, spots)))])

    def _plan(self, robot: int, cell: int, heading: int, loaded: bool) -> None:
        settings, table = self.settings, self.table
        saved = table.release(robot)
        self.searches += 1
        task = self.tasks[robot]
        waypoints = [task.target, task.then] if task.kind == DELIVER and task.then >= 0 else [task.target]
        result = plan_path(self.floor, table, robot, (cell, heading), self.time, waypoints, loaded,
                           settings.max_expansions, settings.slack, step_on_first=task.kind == DELIVER)
        if result.path is None:
            self.failed += 1
            table.restore(robot, saved)  # keep the old path (or park): the others were planned around it
            self.failures[robot] += 1
            self.retry_at[robot] = self.time + min(8, self.failures[robot])  # back off: a failed search is costly
            return
        self.failures[robot] = 0
        table.reserve(robot, result.path, self.time)
        self.paths[robot], self.path_start[robot] = result.path, self.time
        self.needs_plan[robot] = False


class CentralPlanner(TensorDictModuleBase):
    """The planner as a TensorDict module: reads ``"state"``, the observations and ``"is_init"``, writes
    ``(group, "action")`` ``[*B, n]`` int64. Keeps one :class:`WarehousePlan` per env of the batch.

    Args:
        env: the facts of the env (``n_agents``, keys, state shape ``(6, H, W)``).
        settings: the planner's settings.
    """

    def __init__(self, env: EnvInfo, settings: PlannerSettings):
        super().__init__()
        self.n_agents, self.settings = env.n_agents, settings
        self.observation_key, self.action_key = env.keys.observation, env.keys.action
        self.in_keys = [STATE, self.observation_key, "is_init"]
        self.out_keys = [self.action_key]
        self.floor: Floor | None = None
        self.plans: list[WarehousePlan] = []
        self.reset_counters()

    def reset_counters(self) -> None:
        self.steps = 0
        self.seconds = 0.0
        self.searches = self.failed = 0
        self.robot_episodes = self.stranded_robots = 0

    def counters(self) -> dict[str, float]:
        """The statistics since the last call (then reset): see the module docstring."""
        steps = max(self.steps, 1)
        for plan in self.plans:  # episodes still running count with what they did so far
            self.searches, self.failed = self.searches + plan.searches, self.failed + plan.failed
            plan.searches = plan.failed = 0
        robot_episodes = self.robot_episodes + sum(plan.n for plan in self.plans)
        stranded = self.stranded_robots + sum(int(plan.stranded.sum()) for plan in self.plans)
        out = {"planner/ms_per_step": 1000 * self.seconds / steps, "planner/searches_per_step": self.searches / steps,
               "planner/failed_searches_per_step": self.failed / steps,
               "planner/stranded_fraction": stranded / max(robot_episodes, 1), "planner/stranded_robots": float(stranded)}
        self.reset_counters()
        for plan in self.plans:
            plan.stranded[:] = False
        return out

    def _learn_floor(self, shelves: np.ndarray, goals: np.ndarray) -> Floor:
        goal_cells = [(int(x), int(y)) for y, x in np.argwhere(goals)]
        return Floor(~shelves, goal_cells)

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        started = time.perf_counter()
        state = tensordict.get(STATE)
        observation = tensordict.get(self.observation_key)
        batch_shape = observation.shape[:-2]
        state_np = state.reshape(-1, *state.shape[-3:]).cpu().numpy()
        obs_np = observation.reshape(-1, *observation.shape[-2:]).cpu().numpy()
        is_init = tensordict.get("is_init", None)
        is_init = (np.ones(len(obs_np), dtype=bool) if is_init is None
                   else is_init.reshape(len(obs_np), -1)[:, 0].cpu().numpy())
        if len(self.plans) != len(obs_np):
            self.plans = [None] * len(obs_np)
            is_init = np.ones(len(obs_np), dtype=bool)
        xy = obs_np[..., :2]
        if not np.allclose(xy, np.round(xy)) or obs_np.shape[-1] < 7:
            raise ValueError("algo=planner reads each robot's x, y, carrying and heading from RWARE's FLATTENED "
                             "observation with map coordinates: set env.overrides.observation_type=flattened "
                             "and env.overrides.normalised_coordinates=false")
        actions = np.zeros((len(obs_np), self.n_agents), dtype=np.int64)
        for env_index in range(len(obs_np)):  # a Python loop over warehouses: see the module docstring
            grid = state_np[env_index]
            if self.floor is None:
                if not is_init[env_index]:
                    raise ValueError("algo=planner learns the highways at a reset; it must see every env from its "
                                     "first step (the InitTracker of AlgorithmParts.env_transforms)")
                self.floor = self._learn_floor(grid[SHELVES] > 0, grid[GOALS] > 0)
            if is_init[env_index] or self.plans[env_index] is None:
                old = self.plans[env_index]
                if old is not None:
                    self.robot_episodes += old.n
                    self.stranded_robots += int(old.stranded.sum())
                    self.searches, self.failed = self.searches + old.searches, self.failed + old.failed
                self.plans[env_index] = WarehousePlan(self.floor, self.n_agents, self.settings)
            width = self.floor.width
            x, y = xy[env_index, :, 0].round().astype(np.int64), xy[env_index, :, 1].round().astype(np.int64)
            cells = y * width + x
            headings = obs_np[env_index, :, 3:7].argmax(-1)
            carrying = obs_np[env_index, :, 2] > 0.5
            actions[env_index] = self.plans[env_index].act(cells, headings, carrying,
                                                           grid[SHELVES].reshape(-1) > 0, grid[REQUESTS].reshape(-1) > 0)
        tensordict.set(self.action_key, torch.as_tensor(actions, device=observation.device).reshape(
            *batch_shape, self.n_agents))
        self.steps += len(obs_np)
        self.seconds += time.perf_counter() - started
        return tensordict


def check_planner_env(env: EnvInfo) -> None:
    """Raise a ValueError unless ``env`` looks like RWARE with its native state and FLATTENED observations."""
    state = env.state_shape
    if state is None or len(state) != 3 or state[0] != 6:
        raise ValueError(f"algo=planner reads RWARE's native 'state' [6, H, W] (shelves, requests, agents, heading, "
                         f"load, goals); this env's state is {state}: use an RWARE env with env.state=native and "
                         f"env.state_format=grid")
    if len(env.obs_shape) != 1 or env.obs_shape[0] < 8:
        raise ValueError(f"algo=planner reads RWARE's FLATTENED observation [n, 8 + ...]; this env's observation is "
                         f"{list(env.obs_shape)}: set env.overrides.observation_type=flattened")


@register("planner", PlannerSettings, needs_state=True)
def build_planner(env: EnvInfo, algo: PlannerSettings, model) -> AlgorithmParts:
    """The centralised planner; no loss, no parameters (``AlgorithmParts.loss`` is None). The collection and
    the greedy policy are two planners (each keeps its own warehouses' plans); ``extra_metrics`` reports
    the collection planner's statistics."""
    check_planner_env(env)
    collection, greedy = CentralPlanner(env, algo), CentralPlanner(env, algo)
    return AlgorithmParts(loss=None, collection_policy=collection, greedy_policy=greedy, off_policy=False,
                          loss_terms=(), env_transforms=lambda: [InitTracker()], extra_metrics=collection.counters)
