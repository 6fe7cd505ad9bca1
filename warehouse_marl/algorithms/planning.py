"""Search for the centralised planner (``algo=planner``): the floor graph over (cell, heading), exact
travel distances, a space-time reservation table, cooperative A* and the travel-distance upper bound
on deliveries. The task assignment itself lives in :mod:`warehouse_marl.envs.rware.allocation`,
where the task-allocation transform shares it.

Everything here is per warehouse and in numpy / Python: :mod:`~warehouse_marl.algorithms.planner`
loops over the batch (a planner's cost is the point being measured; evaluate it on few envs).

Cells are flat map indices ``y * W + x``; headings are RWARE's (UP 0 = y - 1, DOWN 1, LEFT 2, RIGHT
3); a state is ``cell * 4 + heading``. Under RWARE's rules (``rware==2.0.0``):

* an empty robot drives anywhere on the map (under shelves too); a robot carrying a shelf drives only
  where no shelf stands, which the planner narrows to the highways (shelves are dropped only off the
  highways, so a highway never holds a standing shelf) plus the one shelf cell it starts from or goes to;
* FORWARD moves one cell along the heading, LEFT / RIGHT turn in place (a step each), TOGGLE_LOAD
  picks up the shelf under an empty robot or drops a carried one off the highways;
* moves are simultaneous: a head-on swap fails, two robots entering one cell leave one standing, a
  robot may follow one that leaves its cell in the same step. A plan without vertex and swap conflicts
  is therefore executed exactly (every chain it contains drains into a free cell or is a rotation).
"""

from __future__ import annotations

import heapq
from collections import OrderedDict
from dataclasses import dataclass
from math import lgamma

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from warehouse_marl.envs.rware.layout import Layout
from warehouse_marl.envs.rware.types import Action, Direction

UP, DOWN, LEFT, RIGHT = (int(d) for d in (Direction.UP, Direction.DOWN, Direction.LEFT, Direction.RIGHT))
NOOP, FORWARD, TURN_LEFT, TURN_RIGHT, TOGGLE = (int(a) for a in Action)
# heading after the RIGHT (clockwise) and LEFT actions, indexed by heading
CLOCKWISE = np.array([RIGHT, LEFT, UP, DOWN])
ANTICLOCKWISE = np.array([LEFT, RIGHT, DOWN, UP])
FAR = np.iinfo(np.int32).max // 4  # "unreachable" in distance tables


def turns_between(heading: int, wanted: int) -> int:
    """Turns (LEFT / RIGHT steps) from ``heading`` to ``wanted``: 0, 1 or 2."""
    if heading == wanted:
        return 0
    return 2 if CLOCKWISE[CLOCKWISE[heading]] == wanted else 1


class Floor:
    """The static graph of one warehouse layout.

    Args:
        highways: ``[H, W]`` bool, True on highway cells (goals included).
        goals: goal cells ``(x, y)`` in the reference's order.

    Attributes:
        ahead: ``[C, 4]`` the cell one FORWARD step away, -1 at the border.
        goal_cells: ``[G]`` flat goal cells. shelf_cells: ``[S]`` flat non-highway cells.
        exits: ``[C, 4]`` for each cell, the highway cell next to it in each direction (-1 if none).
    """

    def __init__(self, highways: np.ndarray, goals):
        self.height, self.width = highways.shape
        self.n_cells = self.height * self.width
        self.highway = np.asarray(highways, dtype=bool).reshape(-1)
        ys, xs = np.divmod(np.arange(self.n_cells), self.width)
        self.x, self.y = xs, ys
        ahead = np.full((self.n_cells, 4), -1, dtype=np.int64)
        for heading, (dx, dy) in ((UP, (0, -1)), (DOWN, (0, 1)), (LEFT, (-1, 0)), (RIGHT, (1, 0))):
            nx, ny = xs + dx, ys + dy
            inside = (nx >= 0) & (nx < self.width) & (ny >= 0) & (ny < self.height)
            ahead[inside, heading] = (ny * self.width + nx)[inside]
        self.ahead = ahead
        self.goal_cells = np.array([y * self.width + x for x, y in goals], dtype=np.int64)
        self.is_goal = np.zeros(self.n_cells, dtype=bool)
        self.is_goal[self.goal_cells] = True
        self.shelf_cells = np.flatnonzero(~self.highway)
        self.exits = np.where((ahead >= 0) & self.highway[np.maximum(ahead, 0)], ahead, -1)
        self.loaded_graph = self._state_graph(passable=self.highway)  # reversed: edges point backwards
        self._loaded_cache: OrderedDict[int, np.ndarray] = OrderedDict()

    @classmethod
    def from_layout(cls, layout: Layout) -> Floor:
        return cls(layout.highways, layout.goals)

    def _state_graph(self, passable: np.ndarray) -> csr_matrix:
        """The *reversed* (cell, heading) graph: an edge ``s' -> s`` for every step ``s -> s'`` (a turn, or
        FORWARD into a ``passable`` cell from a passable cell), so a search from a target gives the
        distance *to* it."""
        states = np.arange(self.n_cells * 4)
        cells, headings = np.divmod(states, 4)
        sources, targets = [], []
        for turn in (CLOCKWISE, ANTICLOCKWISE):
            sources.append(states)
            targets.append(cells * 4 + turn[headings])
        nxt = self.ahead[cells, headings]
        ok = (nxt >= 0) & passable[cells] & passable[np.maximum(nxt, 0)]
        sources.append(states[ok])
        targets.append(nxt[ok] * 4 + headings[ok])
        source, target = np.concatenate(sources), np.concatenate(targets)
        size = self.n_cells * 4
        return csr_matrix((np.ones(len(source)), (target, source)), shape=(size, size))

    def loaded_distance(self, target: int) -> np.ndarray:
        """``[C * 4]`` int32: steps for a robot *carrying* a shelf from each highway state to ``target``
        (a highway cell, or a shelf cell entered from the highway next to it), FAR if unreachable.
        Cached (least recently used, 512 targets: ~50 kB each at 128 robots)."""
        cached = self._loaded_cache.get(target)
        if cached is not None:
            self._loaded_cache.move_to_end(target)
            return cached
        if self.highway[target]:
            sources, offset = [target * 4 + h for h in range(4)], 0
        else:  # enter the shelf cell from a highway cell next to it, facing it
            sources = [int(self.ahead[target, h]) * 4 + int(_opposite(h)) for h in range(4)
                       if self.exits[target, h] >= 0]
            offset = 1
        if not sources:
            result = np.full(self.n_cells * 4, FAR, dtype=np.int32)
        else:
            raw = dijkstra(self.loaded_graph, unweighted=True, indices=sources, min_only=True)
            result = np.where(np.isfinite(raw), raw + offset, FAR).astype(np.int32)
            if not self.highway[target]:
                result[target * 4:target * 4 + 4] = 0
        self._loaded_cache[target] = result
        if len(self._loaded_cache) > 512:
            self._loaded_cache.popitem(last=False)
        return result

    def loaded_estimate(self, distance: np.ndarray, cell: int, heading: int) -> int:
        """Exact loaded steps from ``(cell, heading)`` given a target's :meth:`loaded_distance`, also from a
        shelf cell off the highways (where the robot picked its shelf up: it must drive out first)."""
        value = int(distance[cell * 4 + heading])
        if self.highway[cell] or value == 0:
            return value
        best = FAR
        for wanted in range(4):
            out = self.exits[cell, wanted]
            if out >= 0:
                best = min(best, turns_between(heading, wanted) + 1 + int(distance[out * 4 + wanted]))
        return best

    def loaded_best_heading(self, distance: np.ndarray) -> np.ndarray:
        """``[C]`` int64: :meth:`loaded_estimate` from every cell at its best heading, given a target's
        :meth:`loaded_distance` (vectorised over cells: the planner's per-shelf goal distances and the
        bound read it for every shelf cell at once). A shelf cell's robot drives out to a highway
        next to it first (1 step, facing it); FAR where the target cannot be reached."""
        by_state = distance.reshape(self.n_cells, 4).astype(np.int64)
        best = by_state.min(1)
        out = np.maximum(self.exits, 0)
        leaving = np.where(self.exits >= 0, 1 + by_state[out, np.arange(4)[None, :]], FAR).min(1)
        off_highway = ~self.highway & (best != 0)
        return np.minimum(np.where(off_highway, leaving, best), FAR)

    def free_estimate(self, cell: int, heading: int, target: int) -> int:
        """Exact steps for an *empty* robot (the whole map is open to it) from ``(cell, heading)`` to
        ``target``: the Manhattan distance plus the turns it needs."""
        dx = int(self.x[target]) - int(self.x[cell])
        dy = int(self.y[target]) - int(self.y[cell])
        wanted = [d for d, need in ((RIGHT, dx > 0), (LEFT, dx < 0), (DOWN, dy > 0), (UP, dy < 0)) if need]
        if not wanted:
            return 0
        if len(wanted) == 1:
            turns = turns_between(heading, wanted[0])
        else:
            turns = 1 if heading in wanted else 2
        return abs(dx) + abs(dy) + turns


def _opposite(heading: int) -> int:
    return {UP: DOWN, DOWN: UP, LEFT: RIGHT, RIGHT: LEFT}[heading]


def free_distances(floor: Floor, cell, heading, targets: np.ndarray) -> np.ndarray:
    """:meth:`Floor.free_estimate` from one state to many ``targets`` at once, ``[len(targets)]``; ``cell``,
    ``heading`` and ``targets`` broadcast (``[K, 1]`` states against ``[1, S]`` targets give ``[K, S]``)."""
    dx = floor.x[targets] - floor.x[cell]
    dy = floor.y[targets] - floor.y[cell]
    facing_x = ((heading == RIGHT) & (dx > 0)) | ((heading == LEFT) & (dx < 0))
    facing_y = ((heading == DOWN) & (dy > 0)) | ((heading == UP) & (dy < 0))
    against_x = ((heading == LEFT) & (dx > 0)) | ((heading == RIGHT) & (dx < 0))
    against_y = ((heading == UP) & (dy > 0)) | ((heading == DOWN) & (dy < 0))
    both = (dx != 0) & (dy != 0)
    only_x, only_y = (dx != 0) & (dy == 0), (dy != 0) & (dx == 0)
    turns = np.where(both, np.where(facing_x | facing_y, 1, 2), 0)
    turns = np.where(only_x, np.where(facing_x, 0, np.where(against_x, 2, 1)), turns)
    turns = np.where(only_y, np.where(facing_y, 0, np.where(against_y, 2, 1)), turns)
    return np.abs(dx) + np.abs(dy) + turns


# ---------------------------------------------------------------------------- reservations and search
class Reservations:
    """A space-time reservation table for one warehouse.

    Every robot holds a path (``(cell, time)`` vertices and the moves between them) and, from its
    path's last time on, a *park* at its last cell (it stays there until it is planned again), so the
    table always says where every robot is at every future time. A new path must avoid the other
    robots' vertices, parks and opposite moves (swaps), and end where it can park: at a cell nobody
    else reserves at or after its arrival.
    """

    def __init__(self):
        self.vertex: dict[tuple[int, int], int] = {}  # (cell, t) -> robot
        self.moves: set[tuple[int, int, int]] = set()  # (from, to, arrival t)
        self.park: dict[int, tuple[int, int]] = {}  # cell -> (robot, from t)
        self.cell_last: dict[int, int] = {}  # cell -> latest t of a vertex reservation (may be stale-high)
        self.owned: dict[int, tuple[list, list, int | None]] = {}  # robot -> (vertices, moves, park cell)

    def release(self, robot: int) -> tuple[list, list, int | None, tuple | None]:
        """Remove ``robot``'s reservations; returns them for :meth:`restore`."""
        vertices, moves, park_cell = self.owned.pop(robot, ([], [], None))
        for key in vertices:
            if self.vertex.get(key) == robot:
                del self.vertex[key]
        for key in moves:
            self.moves.discard(key)
        park = None
        if park_cell is not None and self.park.get(park_cell, (None,))[0] == robot:
            park = self.park.pop(park_cell)
        return vertices, moves, park_cell, park

    def restore(self, robot: int, saved: tuple) -> None:
        vertices, moves, park_cell, park = saved
        for key in vertices:
            self.vertex[key] = robot
        self.moves.update(moves)
        if park is not None:
            self.park[park_cell] = park
        self.owned[robot] = (vertices, moves, park_cell)

    def reserve(self, robot: int, path: list[tuple[int, int]], start_time: int) -> None:
        """Reserve ``path`` (``(cell, heading)`` at ``start_time``, ``start_time + 1``, ...) and a park at its end."""
        vertices, moves = [], []
        previous = None
        for offset, (cell, _) in enumerate(path):
            t = start_time + offset
            vertices.append((cell, t))
            self.vertex[(cell, t)] = robot
            if t > self.cell_last.get(cell, -1):
                self.cell_last[cell] = t
            if previous is not None and previous != cell:
                moves.append((previous, cell, t))
            previous = cell
        self.moves.update(moves)
        end_cell, end_time = path[-1][0], start_time + len(path) - 1
        self.park[end_cell] = (robot, end_time)
        self.owned[robot] = (vertices, moves, end_cell)

    def blocked(self, robot: int, cell: int, t: int) -> bool:
        """Whether another robot holds ``cell`` at time ``t`` (a vertex or a park)."""
        holder = self.vertex.get((cell, t))
        if holder is not None and holder != robot:
            return True
        park = self.park.get(cell)
        return park is not None and park[0] != robot and park[1] <= t

    def can_park(self, robot: int, cell: int, t: int) -> bool:
        """Whether ``robot`` may stay at ``cell`` from ``t`` on (no one else reserves it then or later)."""
        park = self.park.get(cell)
        if park is not None and park[0] != robot:
            return False
        if self.cell_last.get(cell, -1) < t:
            return True
        # cell_last may be stale after a release: look at the actual reservations
        return not any(self.vertex.get((cell, later), robot) != robot for later in range(t, self.cell_last[cell] + 1))

    def prune(self, now: int) -> None:
        """Forget vertices and moves before ``now`` (they can no longer be asked about)."""
        self.vertex = {key: robot for key, robot in self.vertex.items() if key[1] >= now}
        self.moves = {key for key in self.moves if key[2] >= now}
        for robot, (vertices, moves, park_cell) in self.owned.items():
            self.owned[robot] = ([k for k in vertices if k[1] >= now], [k for k in moves if k[2] >= now], park_cell)


@dataclass
class SearchResult:
    """A path ``[(cell, heading), ...]`` from the start time on (None if none found), and the nodes expanded."""

    path: list[tuple[int, int]] | None
    expanded: int


def plan_path(floor: Floor, table: Reservations, robot: int, start: tuple[int, int], start_time: int,
              waypoints: list[int], loaded: bool, max_expansions: int, slack: int,
              step_on_first: bool = False) -> SearchResult:
    """Cooperative A* over ``(cell, heading, time, leg)`` for one robot against the reservation ``table``:
    through ``waypoints`` in order (e.g. a goal, then the shelf cell the delivered shelf goes back to),
    ending where the robot can park (nobody else reserves the last waypoint from its arrival on).

    Waits, turns and FORWARD steps each take one time step; the heuristic is the robot's exact travel
    time alone on the floor (:meth:`Floor.free_estimate` empty, :meth:`Floor.loaded_distance` carrying)
    plus the remaining legs', so without conflicts A* walks straight down a shortest path
    (``O(path length)`` expansions) and only conflicts cost more. The search gives up after
    ``max_expansions`` expansions, or beyond ``slack`` steps more than the conflict-free travel time. A
    loaded robot drives only on the highways, its start cell and its waypoints. A waypoint the robot
    starts on counts as passed, unless ``step_on_first``: then the first waypoint is passed only by being
    on it after a step (a requested shelf is delivered at the end of a step on a goal, so a carrier that
    starts on its goal must stay a step there or come back).
    """
    start_cell, start_heading = start
    if loaded:
        tables = [floor.loaded_distance(w) for w in waypoints]

        def leg_estimate(leg, cell, heading):
            return floor.loaded_estimate(tables[leg], cell, heading)
    else:
        def leg_estimate(leg, cell, heading):
            return floor.free_estimate(cell, heading, waypoints[leg])

    # the conflict-free length of every leg after the first (from the previous waypoint, best heading)
    rest = [0] * len(waypoints)
    for leg in range(len(waypoints) - 2, -1, -1):
        rest[leg] = rest[leg + 1] + min(leg_estimate(leg + 1, waypoints[leg], h) for h in range(4))
    if any(r >= FAR for r in rest):
        return SearchResult(None, 0)
    last = len(waypoints) - 1
    targets = set(waypoints)

    def estimate(leg, cell, heading):
        return leg_estimate(leg, cell, heading) + rest[leg]

    first = estimate(0, start_cell, start_heading)
    if first >= FAR:
        return SearchResult(None, 0)
    deadline = start_time + first + slack
    highway, ahead = floor.highway, floor.ahead
    vertex, park, moves = table.vertex, table.park, table.moves

    def blocked(cell, t):
        holder = vertex.get((cell, t))
        if holder is not None and holder != robot:
            return True
        parked = park.get(cell)
        return parked is not None and parked[0] != robot and parked[1] <= t

    start_leg = 0
    while start_leg < last and waypoints[start_leg] == start_cell and not (step_on_first and start_leg == 0):
        start_leg += 1
    start_node = (start_cell, start_heading, start_time, start_leg)
    parents = {start_node: None}
    frontier = [(estimate(start_leg, start_cell, start_heading), 0, start_node)]
    expanded = 0
    while frontier:
        _, _, node = heapq.heappop(frontier)
        cell, heading, t, leg = node
        if leg == last and cell == waypoints[last] and table.can_park(robot, cell, t):
            path = []
            while node is not None:
                path.append((node[0], node[1]))
                node = parents[node]
            return SearchResult(path[::-1], expanded)
        expanded += 1
        if expanded > max_expansions:
            break
        if t >= deadline:
            continue
        nt = t + 1
        successors = [(cell, heading), (cell, int(CLOCKWISE[heading])), (cell, int(ANTICLOCKWISE[heading]))]
        nxt = int(ahead[cell, heading])
        if nxt >= 0 and (not loaded or highway[nxt] or nxt in targets) and (nxt, cell, nt) not in moves:
            successors.append((nxt, heading))
        for ncell, nheading in successors:
            nleg = leg + 1 if leg < last and ncell == waypoints[leg] else leg
            child = (ncell, nheading, nt, nleg)
            if child in parents or blocked(ncell, nt):
                continue
            h = estimate(nleg, ncell, nheading)
            if h >= FAR or nt + h > deadline:
                continue
            parents[child] = node
            # ties: prefer the node that is further along in time (closer to the target)
            heapq.heappush(frontier, (nt - start_time + h, -nt, child))
    return SearchResult(None, expanded)


def path_actions(path: list[tuple[int, int]]) -> list[int]:
    """RWARE actions that walk ``path`` (one per step between consecutive states)."""
    actions = []
    for (cell, heading), (ncell, nheading) in zip(path, path[1:]):
        if ncell != cell:
            actions.append(FORWARD)
        elif nheading == heading:
            actions.append(NOOP)
        elif nheading == CLOCKWISE[heading]:
            actions.append(TURN_RIGHT)
        else:
            actions.append(TURN_LEFT)
    return actions


# ---------------------------------------------------------------------------- the upper bound
@dataclass(frozen=True)
class TravelBound:
    """The congestion-free delivery cycle of one layout (steps) and what it allows.

    ``cycle_steps`` = pick up (1) + carry the shelf to its nearest goal + carry it on to the shelf cell
    nearest that goal + drop (1) + drive empty to the nearest of the ``requests`` requested shelves
    (expected over uniform requests), each leg a shortest path over (cell, heading) with no other
    robot, averaged over the requested shelf (requests are uniform over the shelves).
    ``per_robot_step`` = 1 / cycle_steps, capped by the goals (one delivery per goal per step at most,
    shared by ``n_agents``); ``per_episode`` = per_robot_step x n_agents x episode steps.
    """

    cycle_steps: float
    per_robot_step: float
    per_episode: float


def expected_minimum(values: np.ndarray, draws: int) -> float:
    """The expected minimum of ``draws`` values drawn without replacement from ``values``."""
    ordered = np.sort(np.asarray(values, dtype=float))
    size = len(ordered)
    draws = max(1, min(draws, size))
    # P(the smallest drawn is the k-th smallest) = C(size - k, draws - 1) / C(size, draws), k = 1..size
    def log_choose(a, b):
        return lgamma(a + 1) - lgamma(b + 1) - lgamma(a - b + 1) if 0 <= b <= a else -np.inf

    total = log_choose(size, draws)
    weights = np.array([np.exp(log_choose(size - k, draws - 1) - total) for k in range(1, size + 1)])
    return float((weights * ordered).sum())


def travel_bound(layout: Layout, n_agents: int, requests: int | None = None, episode_steps: int = 500) -> TravelBound:
    """The travel-distance upper bound on deliveries for ``layout`` with ``n_agents`` robots and a
    request queue of ``requests`` shelves (default: one per robot).

    An upper bound: every leg is a shortest path taken alone (no waiting, no congestion), the robot is
    at its best heading at the start of every leg, the shelf goes back to the free shelf cell nearest
    the goal as if every shelf cell were free, and the empty robot takes the nearest request as if no
    other robot wanted it. Costs a few seconds at 128 robots (one search per goal).
    """
    requests = n_agents if requests is None else requests
    floor = Floor.from_layout(layout)
    shelves = floor.shelf_cells
    forward_graph = floor.loaded_graph.T.tocsr()
    to_goal = np.full(len(shelves), FAR, dtype=np.int64)
    nearest_goal = np.zeros(len(shelves), dtype=np.int64)
    tail = {}  # goal -> carried on to the nearest shelf cell + drop + empty to the nearest request
    for goal in floor.goal_cells:
        goal = int(goal)
        distance = floor.loaded_distance(goal)
        steps = floor.loaded_best_heading(distance)[shelves]
        closer = steps < to_goal
        to_goal, nearest_goal = np.where(closer, steps, to_goal), np.where(closer, goal, nearest_goal)
        from_goal = dijkstra(forward_graph, unweighted=True, indices=[goal * 4 + h for h in range(4)],
                                  min_only=True)
        best, home = np.inf, -1
        for s in shelves:
            for h in range(4):
                out = floor.ahead[s, h]  # the highway cell a robot facing back (h's opposite) enters s from
                if out >= 0 and floor.highway[out] and from_goal[out * 4 + _opposite(h)] + 1 < best:
                    best, home = from_goal[out * 4 + _opposite(h)] + 1, int(s)
        empty = np.min(np.stack([free_distances(floor, home, h, shelves[shelves != home]) for h in range(4)]), 0)
        tail[goal] = float(best) + 1 + expected_minimum(empty, requests)
    cycle = 1 + to_goal + np.array([tail[int(g)] for g in nearest_goal])
    cycle_steps = float(cycle.mean())
    per_robot_step = min(1.0 / cycle_steps, len(floor.goal_cells) / n_agents)
    return TravelBound(cycle_steps, per_robot_step, per_robot_step * n_agents * episode_steps)
