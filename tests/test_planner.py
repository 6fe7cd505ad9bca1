"""The centralised planner (``algo=planner``): search, reservations, assignment, bound, and the CLI."""

import itertools
from collections import deque

import numpy as np
import pandas as pd
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import step_mdp
from training_app import train_in_process

from warehouse_marl.algorithms import build_algorithm
from warehouse_marl.algorithms.planner import DELIVER, RETURN, SHELVES, PlannerSettings, WarehousePlan
from warehouse_marl.algorithms.planning import (
    ANTICLOCKWISE,
    CLOCKWISE,
    FAR,
    LEFT,
    RIGHT,
    Floor,
    Reservations,
    path_actions,
    plan_path,
    travel_bound,
)
from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.rware.allocation import assign
from warehouse_marl.envs.rware.layout import Layout
from warehouse_marl.envs.spec_info import EnvInfo

# x shelf, . highway, g goal. A robot carrying a shelf must go round the two shelves at x = 2.
DETOUR = """
..x.g
..x..
.....
"""


def bfs_steps(floor: Floor, start: tuple[int, int], target: int, loaded: bool) -> int:
    """Shortest (cell, heading) steps from ``start`` to ``target``, written independently of the planner."""
    seen, queue = {start: 0}, deque([start])
    while queue:
        cell, heading = queue.popleft()
        if cell == target:
            return seen[(cell, heading)]
        nexts = [(cell, int(CLOCKWISE[heading])), (cell, int(ANTICLOCKWISE[heading]))]
        ahead = int(floor.ahead[cell, heading])
        if ahead >= 0 and (not loaded or floor.highway[ahead] or ahead == target):
            nexts.append((ahead, heading))
        for state in nexts:
            if state not in seen:
                seen[state] = seen[(cell, heading)] + 1
                queue.append(state)
    raise AssertionError("unreachable")


def test_a_single_robot_plan_is_the_bfs_shortest_path():
    layout = Layout.from_string(DETOUR)
    floor = Floor.from_layout(layout)
    start, target = (0 * 5 + 0, RIGHT), 0 * 5 + 4  # (0, 0) facing right, to (4, 0)
    # by hand: empty, straight along the top row under the shelf: 4 steps; carrying, down two rows,
    # along the bottom and back up: turn, 2 forward, turn, 4 forward, turn, 2 forward = 11 steps
    empty = plan_path(floor, Reservations(), 0, start, 0, [target], False, 4000, 40).path
    loaded = plan_path(floor, Reservations(), 0, start, 0, [target], True, 4000, 40).path
    assert len(empty) - 1 == 4 and path_actions(empty) == [1, 1, 1, 1]
    assert len(loaded) - 1 == 11
    assert all(floor.highway[cell] for cell, _ in loaded)  # never under a shelf while carrying
    rng = np.random.default_rng(0)
    for _ in range(20):  # and the same as a plain BFS from random states
        cell, heading, goal = int(rng.integers(15)), int(rng.integers(4)), int(rng.choice(np.flatnonzero(floor.highway)))
        for carrying in (False, True):
            if carrying and not floor.highway[cell]:
                continue
            path = plan_path(floor, Reservations(), 0, (cell, heading), 0, [goal], carrying, 4000, 40).path
            assert len(path) - 1 == bfs_steps(floor, (cell, heading), goal, carrying)


def test_a_carrier_that_starts_on_its_goal_stays_a_step_there_before_leaving():
    floor = Floor.from_layout(Layout.from_string(DETOUR))
    start = (4, LEFT)  # on the goal (4, 0), facing left; then to the shelf cell (2, 0)
    # by hand: forward, forward = 2 steps; but RWARE delivers at the end of a step on the goal, so a carrier whose
    # shelf was requested while it stood there must first spend a step on it: wait, forward, forward = 3
    passing = plan_path(floor, Reservations(), 0, start, 0, [4, 2], True, 4000, 40).path
    staying = plan_path(floor, Reservations(), 0, start, 0, [4, 2], True, 4000, 40, step_on_first=True).path
    assert len(passing) - 1 == 2 and len(staying) - 1 == 3 and staying[1][0] == 4


# A loaded corridor (row 1) with one bay below its middle.
CORRIDOR = """
xxxxxxxxx
g........
xxxx.xxxx
"""


def test_two_robots_in_a_corridor_never_swap_and_rware_executes_their_plans():
    layout = Layout.from_string(CORRIDOR)
    floor, width = Floor.from_layout(layout), layout.width
    table = Reservations()
    # robot 0 carries a shelf straight along the corridor from (0, 1) to (8, 1)
    first = plan_path(floor, table, 0, (width + 0, RIGHT), 0, [width + 8], True, 4000, 40).path
    assert [cell for cell, _ in first] == [width + x for x in range(9)]
    table.reserve(0, first, 0)
    # robot 1, carrying, heads the other way from (6, 1) to (1, 1): it must wait in the bay (4, 2)
    second = plan_path(floor, table, 1, (width + 6, LEFT), 0, [width + 1], True, 4000, 40).path
    assert second is not None and (2 * width + 4) in {cell for cell, _ in second}
    horizon = max(len(first), len(second))
    at = [[path[min(t, len(path) - 1)][0] for t in range(horizon)] for path in (first, second)]
    for t in range(1, horizon):
        assert at[0][t] != at[1][t], f"both robots in one cell at t={t}"
        assert not (at[0][t] == at[1][t - 1] and at[1][t] == at[0][t - 1]), f"a swap at t={t}"
    # RWARE itself executes both plans step for step (no blocked move, no swap)
    env = RwareEnv(None, layout=CORRIDOR, n_agents=2, request_queue_size=1, seed=0)
    env.reset()
    shelves = env.get_state()["shelf_pos"].clone()
    shelves[0, 0] = torch.tensor([0, 1])  # the shelves they carry, under them
    shelves[0, 1] = torch.tensor([6, 1])
    env.set_state(TensorDict({"agent_pos": torch.tensor([[[0, 1], [6, 1]]]), "agent_dir": torch.tensor([[RIGHT, LEFT]]),
                              "agent_carrying": torch.tensor([[0, 1]]), "shelf_pos": shelves,
                              "request_queue": torch.tensor([[5]]), "step_count": torch.tensor([0])}, batch_size=[1]))
    actions = [path_actions(path) + [0] * (horizon - len(path)) for path in (first, second)]
    for t in range(horizon - 1):
        env.step(TensorDict({"agents": {"action": torch.tensor([[actions[0][t], actions[1][t]]])}}, batch_size=[1]))
        position = env.get_state()["agent_pos"][0]
        assert [int(p[1]) * width + int(p[0]) for p in position] == [at[0][t + 1], at[1][t + 1]], t


def test_the_assignment_is_the_brute_force_optimum():
    rng = np.random.default_rng(3)
    for robots, shelves in ((3, 3), (4, 6), (5, 3)):
        costs = rng.integers(0, 30, size=(robots, shelves)).astype(float)
        pairs = assign(costs)
        assert len(pairs) == min(robots, shelves)
        assert len({r for r, _ in pairs}) == len(pairs) and len({c for _, c in pairs}) == len(pairs)
        total = sum(costs[r, c] for r, c in pairs)
        if robots <= shelves:
            best = min(sum(costs[r, c] for r, c in enumerate(cols)) for cols in itertools.permutations(range(shelves), robots))
        else:
            best = min(sum(costs[r, c] for c, r in enumerate(rows)) for rows in itertools.permutations(range(robots), shelves))
        assert total == best


def test_the_travel_bound_of_a_hand_computed_warehouse():
    # shelves at (0, 0) and (2, 0), the goal at (1, 1) between them below
    layout = Layout.from_string("x.x\n.g.")
    bound = travel_bound(layout, n_agents=1, requests=1, episode_steps=100)
    # by hand, from either shelf (the layout is symmetric): pick up 1; carried to the goal: facing down, forward
    # to (0, 1), turn, forward = 3; carried back to the nearest shelf cell: turn to face it... (1, 1) -> (0, 1)
    # -> (0, 0) = forward, turn, forward = 3 at the best heading; drop 1; empty to the other shelf: 2 forward
    assert bound.cycle_steps == pytest.approx(1 + 3 + 3 + 1 + 2)
    assert bound.per_robot_step == pytest.approx(1 / bound.cycle_steps)
    assert bound.per_episode == pytest.approx(100 / bound.cycle_steps)


def test_the_vectorised_best_heading_distances_match_the_per_state_estimate():
    floor = Floor.from_layout(Layout.from_string(DETOUR))
    for target in (4, 7, 2 * 5 + 1):  # the goal (4, 0), the shelf (2, 1), a highway cell (1, 2)
        distance = floor.loaded_distance(target)
        vectorised = floor.loaded_best_heading(distance)
        for cell in range(floor.n_cells):
            assert vectorised[cell] == min(min(floor.loaded_estimate(distance, cell, h) for h in range(4)), FAR)
    # by hand, carrying, to the goal (4, 0) at the best heading: from (0, 0) round the shelves, 10 (the 11 above
    # less its first turn: start facing down); from
    # under the shelf (2, 0): out right onto (3, 0), forward = 2; from under (2, 1): out right, forward to (4, 1),
    # turn up, forward = 4
    to_goal = floor.loaded_best_heading(floor.loaded_distance(4))
    assert (to_goal[0], to_goal[2], to_goal[7]) == (10, 2, 4)


def test_carriers_never_share_a_drop_cell_and_drop_only_on_free_shelf_cells():
    base = RwareEnv("scale-8ag", num_envs=1, seed=1)
    parts = build_algorithm("planner", EnvInfo.from_env(base), PlannerSettings(num_envs=1), None)
    env, policy = TransformedEnv(base, Compose(*parts.env_transforms())), parts.greedy_policy
    td, drops, delivered = env.reset(), 0, 0
    for _ in range(160):
        td = policy(td)
        plan, grid = policy.plans[0], td["state"][0].numpy()
        observation = td["agents", "observation"][0].numpy()
        cells = (observation[:, 1] * plan.floor.width + observation[:, 0]).round().astype(int)
        carrying = observation[:, 2] > 0.5
        standing = grid[SHELVES].reshape(-1) > 0
        standing[cells[carrying]] = False
        held = [t.then if t.kind == DELIVER else t.target for t in plan.tasks
                if t is not None and t.kind in (DELIVER, RETURN) and (t.kind == RETURN or t.then >= 0)]
        assert len(held) == len(set(held)), f"two carriers hold one drop cell: {sorted(held)}"
        assert not any(standing[c] or plan.floor.highway[c] for c in held), "a drop cell that is not a free shelf cell"
        returning = {r: t.target for r, t in enumerate(plan.tasks) if t is not None and t.kind == RETURN}
        td = env.step(td)
        after = td["next", "agents", "observation"][0].numpy()
        dropped = np.flatnonzero(carrying & (after[:, 2] < 0.5))
        for robot in dropped:  # a shelf lands only on the free shelf cell its carrier held
            assert returning.get(int(robot)) == cells[robot] and not standing[cells[robot]]
        drops += len(dropped)
        delivered += int(td["next", "stats", "deliveries"].sum())
        td = step_mdp(td)
    assert delivered > 0 and drops > 0


def test_a_robot_that_cannot_reach_a_goal_is_counted_stranded_after_stranded_steps():
    # (0, 0) carries a requested shelf, walled in by shelves: no loaded path reaches the goal at (2, 0)
    layout = Layout.from_string(".xg\nxxx")
    plan = WarehousePlan(Floor.from_layout(layout), 1, PlannerSettings(stranded_steps=5))
    shelves = np.array([1, 1, 0, 1, 1, 1], dtype=bool)  # the carried one at (0, 0) included
    requested = np.array([1, 0, 0, 0, 0, 0], dtype=bool)
    for step in range(6):  # the first call only records the pose; 5 more without progress strand it
        assert not plan.stranded[0], step
        plan.act(np.array([0]), np.array([RIGHT]), np.array([True]), shelves, requested)
    assert plan.stranded[0] and plan.tasks[0].kind == DELIVER and plan.failed > 0


def test_the_planner_refuses_envs_it_cannot_read():
    env = RwareEnv("tiny-2ag", observation_type="image", seed=0)
    with pytest.raises(ValueError, match="FLATTENED"):
        build_algorithm("planner", EnvInfo.from_env(env), PlannerSettings(), None)
    env = RwareEnv("tiny-2ag", include_state=False, seed=0)
    with pytest.raises(ValueError, match="state"):
        build_algorithm("planner", EnvInfo.from_env(env), PlannerSettings(), None)
    with pytest.raises(ValueError, match="max_expansions"):
        PlannerSettings(max_expansions=0)
    with pytest.raises(ValueError, match="goal_weight"):
        PlannerSettings(goal_weight=-1.0)


def test_the_planner_delivers_on_tiny_2ag_through_the_training_app(tmp_path):
    final = train_in_process("algo=planner", "env=tiny_2ag", "env.overrides.max_steps=200", "experiment=quick",
                             "algo.num_envs=2", "algo.frames_per_batch=400", "train.total_frames=800",
                             "train.log_interval=400", "train.eval_episodes=2", "train.gif=false",
                             "train.progress_bar=false", run_dir=tmp_path / "run")
    assert final["eval/deliveries"] > 0
    bound = travel_bound(Layout.from_params(3, 1, 8), n_agents=2, requests=2, episode_steps=200)
    assert final["eval/deliveries"] <= bound.per_episode  # the bound is one
    metrics = pd.read_csv(tmp_path / "run" / "metrics.csv")
    stranded = metrics["planner/stranded_fraction"].dropna()
    assert len(stranded) and (stranded == 0).all() and (metrics["planner/stranded_robots"].dropna() == 0).all()
    assert (metrics["planner/ms_per_step"].dropna() > 0).all()
