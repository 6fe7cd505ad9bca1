"""The central task allocation over RWARE (``env.task_allocation=true``, envs/rware/allocation.py): keys
and specs, the assignment computed by hand on tiny layouts, when it is recomputed, its invariants under
random play with partial resets, the refusals, and the learning check (learning tier)."""

from __future__ import annotations

import importlib.util
import itertools
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs
from training_app import run_in_process

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.rware.allocation import (
    ALLOCATION_FEATURES,
    DELIVER,
    FETCH,
    NO_TASK,
    RETURN,
    TaskAllocation,
    empty_travel,
    match,
)
from warehouse_marl.envs.rware.family import RwareSettings
from warehouse_marl.envs.rware.types import Action, Direction
from warehouse_marl.envs.seam import FAMILIES, make_family
from warehouse_marl.envs.spec_info import EnvInfo

# x shelf, . highway, g goal: shelves 0, 1, 2 at (0, 0), (4, 0), (6, 0); the goal at (2, 2)
THREE_SHELVES = """
x...x.x
.......
..g....
"""
UP, DOWN, LEFT, RIGHT = (int(d) for d in Direction)
EXTRA = len(ALLOCATION_FEATURES)


def allocated(task: str = "tiny-2ag", num_envs: int = 1, **overrides):
    family = make_family(RwareSettings(task=task, task_allocation=True, overrides=overrides))
    env = family.make(num_envs, seed=0, device="cpu", state=True)
    return env, env.transform, env.base_env


def hand_state(env, transform, base, positions, headings, carrying, queue):
    """Put the warehouse of ``base`` into a state given by hand (shelves not carried stay at home) and
    return the next observation's allocation features ``[n, 5]`` after a step of NOOPs."""
    env.reset()
    shelves = base.get_state()["shelf_pos"].clone()
    for robot, shelf in enumerate(carrying):
        if shelf >= 0:
            shelves[0, shelf] = torch.tensor(positions[robot])
    base.set_state(TensorDict({"agent_pos": torch.tensor([positions]), "agent_dir": torch.tensor([headings]),
                               "agent_carrying": torch.tensor([carrying]), "shelf_pos": shelves,
                               "request_queue": torch.tensor([queue]), "step_count": torch.tensor([0])},
                              batch_size=[1]))
    transform.forget()
    return step(env, [int(Action.NOOP)] * len(positions))


def step(env, actions) -> torch.Tensor:
    out = env.step(TensorDict({"agents": {"action": torch.tensor([actions])}}, batch_size=[1]))
    return out["next", "agents", "observation"][0, :, -EXTRA:]


# ---------------------------------------------------------------------------------------------- keys and specs
@pytest.mark.parametrize("num_envs", [1, 5])
def test_the_allocation_passes_check_env_specs_and_widens_the_observation(num_envs):
    env, _, base = allocated("tiny-2ag", num_envs)
    check_env_specs(env)
    spec = env.observation_spec["agents", "observation"]
    assert spec.shape == (num_envs, 2, 71 + EXTRA)
    assert EnvInfo.from_env(env).obs_shape == (71 + EXTRA,)
    low, high = spec.space.low[0, 0, -EXTRA:], spec.space.high[0, 0, -EXTRA:]
    width, height = base.layout.width, base.layout.height
    assert low.tolist() == [-(width - 1), -(height - 1), 0, 0, 0]
    assert high.tolist() == [width - 1, height - 1, 1, 1, 1]
    # the env's own observation is unchanged in front of the features
    td = env.reset()
    assert torch.equal(td["agents", "observation"][..., :71], base._observe(base._state)["observation"])


def test_normalised_coordinates_divide_the_relative_coordinates():
    env, _, base = allocated("small-4ag", 2, normalised_coordinates=True)
    plain, _, _ = allocated("small-4ag", 2)  # the same seed: the same warehouses
    scale = torch.tensor([base.layout.width - 1, base.layout.height - 1], dtype=torch.float32)
    torch.testing.assert_close(env.reset()["agents", "observation"][..., -EXTRA:-3] * scale,
                               plain.reset()["agents", "observation"][..., -EXTRA:-3])
    check_env_specs(env)
    spec = env.observation_spec["agents", "observation"]
    assert spec.space.low[0, 0, -EXTRA:].tolist() == [-1, -1, 0, 0, 0]


def test_a_partial_reset_recomputes_only_the_reset_warehouses():
    env, transform, base = allocated("small-4ag", 3)
    td = env.reset()
    for _ in range(5):
        td["agents", "action"] = torch.full((3, 4), int(Action.FORWARD))
        td = env.step(td)["next"]
    kind, target = transform.kind.clone(), transform.target.clone()
    before = td["agents", "observation"][..., -EXTRA:]
    cells_before = base._state.agent_cell.clone()
    reallocations = transform.reallocations
    # as a collector resets: the last observation, with the warehouses to reset flagged
    reset = env.reset(td.clone().set("_reset", torch.tensor([[False], [True], [False]])))
    assert transform.reallocations == reallocations + 1  # one warehouse, the reset one
    assert torch.equal(transform.kind[[0, 2]], kind[[0, 2]]) and torch.equal(transform.target[[0, 2]], target[[0, 2]])
    assert torch.equal(transform.features()[[0, 2]], before[[0, 2]])
    assert torch.equal(reset["agents", "observation"][1, :, -EXTRA:], transform.features()[1])
    assert not torch.equal(base._state.agent_cell[1], cells_before[1])  # a fresh warehouse there
    assert (transform.kind[1] == FETCH).all()  # 4 free robots, 4 requested standing shelves: all fetch
    check_invariants(transform, base)


# ---------------------------------------------------------------------------------------------- by hand
def test_free_robots_get_the_shelves_of_minimum_total_travel_not_the_greedy_choice():
    env, transform, base = allocated(None, layout=THREE_SHELVES, n_agents=2, request_queue_size=2)
    # robot 0 at (1, 0) facing LEFT: shelf 0 costs 1 step, shelf 1 (4, 0) costs 3 + 2 turns = 5;
    # robot 1 at (0, 2) facing UP: shelf 0 costs 2, shelf 1 costs 4 + 2 + 1 turn = 7. Each shelf is 4 from
    # the goal. Greedy (robot 0 first takes its nearest) costs 1 + 7; the optimum 5 + 2 sends robot 0 to
    # shelf 1, three cells right (3, 0), and robot 1 to shelf 0, two cells up (0, -2).
    features = hand_state(env, transform, base, positions=[[1, 0], [0, 2]], headings=[LEFT, UP], carrying=[-1, -1],
                          queue=[0, 1])
    assert features.tolist() == [[3, 0, 1, 0, 0], [0, -2, 1, 0, 0]]


def test_carriers_are_sent_to_the_nearest_goal_or_to_a_free_shelf_cell():
    env, transform, base = allocated(None, layout=THREE_SHELVES, n_agents=2, request_queue_size=2)
    # robot 0 at (1, 1) carries shelf 0, requested: to the goal (2, 2), one right and one down. Robot 1 at
    # (3, 1) facing UP carries shelf 1, not requested: the free shelf cells are (0, 0) (3 + 1 + 1 turn = 5)
    # and (4, 0) (1 + 1 + 1 turn = 3): it returns to (4, 0), (1, -1). Shelf 2 is requested, but no robot is free.
    features = hand_state(env, transform, base, positions=[[1, 1], [3, 1]], headings=[DOWN, UP], carrying=[0, 1],
                          queue=[0, 2])
    assert features.tolist() == [[1, 1, 0, 1, 0], [1, -1, 0, 0, 1]]


def test_the_assignment_is_recomputed_only_when_requests_or_a_robots_status_change():
    env, transform, base = allocated(None, layout=THREE_SHELVES, n_agents=2, request_queue_size=2)
    noop, forward, toggle = int(Action.NOOP), int(Action.FORWARD), int(Action.TOGGLE_LOAD)
    # robot 0 at (2, 1) facing DOWN carries requested shelf 0, one step from the goal; robot 1 at (6, 1)
    # facing UP is free, one step below requested shelf 2
    features = hand_state(env, transform, base, positions=[[2, 1], [6, 1]], headings=[DOWN, UP], carrying=[0, -1],
                          queue=[0, 2])
    assert features.tolist() == [[0, 1, 0, 1, 0], [0, -1, 1, 0, 0]]
    done = transform.reallocations
    for _ in range(3):  # nothing changes: no recomputation, the same features
        assert step(env, [noop, noop]).tolist() == features.tolist()
    # turning changes no status either; the target stays, its relative coordinates too
    assert step(env, [noop, int(Action.LEFT)]).tolist() == features.tolist()
    assert transform.reallocations == done
    step(env, [noop, int(Action.RIGHT)])  # face UP again
    # robot 1 drives under its shelf: still no status change, the target is now where it stands
    assert step(env, [noop, forward]).tolist() == [[0, 1, 0, 1, 0], [0, 0, 1, 0, 0]]
    assert transform.reallocations == done
    # robot 0 enters the goal and delivers: the requests change (and its status): recomputed once. Its
    # shelf is no longer requested: back to the nearest free shelf cell, (0, 0) (robot 1 still stands on
    # (6, 0), whose shelf it has not picked up), from (2, 2) two left and two up
    delivered = step(env, [forward, noop])
    assert transform.reallocations == done + 1
    queue = base._state.request_queue[0].tolist()
    assert 0 not in queue and 2 in queue
    assert delivered[0].tolist() == [-2, -2, 0, 0, 1]
    # robot 1 picks shelf 2 up: its status changes, it now delivers to the goal (2, 2) from (6, 0)
    picked = step(env, [noop, toggle])
    assert transform.reallocations == done + 2
    assert picked[1].tolist() == [-4, 2, 0, 1, 0]


def test_match_is_the_brute_force_optimum_over_a_batch():
    generator = torch.Generator().manual_seed(0)
    E, n, M = 40, 4, 5
    costs = torch.randint(0, 20, (E, n, M), generator=generator).float()
    wanting = torch.rand(E, n, generator=generator) < 0.6
    offered = torch.rand(E, M, generator=generator) < 0.6
    chosen, calls = match(wanting, offered, costs)
    assert calls == int(((wanting.sum(1) >= 2) & (offered.sum(1) >= 2)).sum())
    for e in range(E):
        rows, cols = wanting[e].nonzero().flatten().tolist(), offered[e].nonzero().flatten().tolist()
        got = {r: int(chosen[e, r]) for r in range(n) if chosen[e, r] >= 0}
        assert set(got) <= set(rows) and set(got.values()) <= set(cols) and len(set(got.values())) == len(got)
        assert len(got) == min(len(rows), len(cols))
        if len(rows) <= len(cols):
            best = min((sum(costs[e, r, c] for r, c in zip(rows, pick)) for pick in itertools.permutations(cols, len(rows))),
                       default=0)
        else:
            best = min(sum(costs[e, r, c] for r, c in zip(pick, cols)) for pick in itertools.permutations(rows, len(cols)))
        assert sum(costs[e, r, c] for r, c in got.items()) == best


def test_empty_travel_counts_the_turns():
    heading = torch.tensor([UP, UP, DOWN, LEFT, RIGHT])
    # to (0, -3) facing UP: 3; to (2, 0) facing UP: 2 + 1 turn; to (0, -1) facing DOWN: 1 + 2 turns;
    # to (1, 1) facing LEFT: 2 + 2 turns; to (1, 1) facing RIGHT: 2 + 1 turn
    target_x, target_y = torch.tensor([0, 2, 0, 1, 1]), torch.tensor([-3, 0, -1, 1, 1])
    zero = torch.zeros(5, dtype=torch.int64)
    assert empty_travel(zero, zero, heading, target_x, target_y).tolist() == [3, 3, 3, 4, 3]


# ---------------------------------------------------------------------------------------------- invariants
def check_invariants(transform: TaskAllocation, base: RwareEnv) -> None:
    """Every task is possible and none is shared: a fetch targets a requested shelf standing there and
    its robot is free, a delivery a goal, a return a shelf cell with no shelf standing; two robots never
    fetch the same shelf or return to the same cell; a carrier always has a task; a free robot has none
    only when every requested standing shelf is taken."""
    state, geometry, n_shelves = base._state, base.geometry, base.layout.n_shelves
    kind, target = transform.kind.numpy(), transform.target.numpy()
    highway, goal = geometry.highway.numpy(), geometry.goal.numpy()
    for e in range(kind.shape[0]):
        carried = state.carried_shelf[e].numpy()
        shelf_grid = state.shelf_grid[e].numpy()
        requested = state.requested[e].numpy()
        standing = {int(c) for s, c in enumerate(state.shelf_cell[e, :n_shelves].numpy()) if s not in set(carried)}
        for robot in range(kind.shape[1]):
            k, t = kind[e, robot], target[e, robot]
            if carried[robot] < n_shelves:
                assert k == (DELIVER if requested[carried[robot]] else RETURN), (e, robot, k)
            if k == FETCH:
                assert carried[robot] == n_shelves and t in standing and requested[shelf_grid[t]]
            elif k == DELIVER:
                assert goal[t]
            elif k == RETURN:
                assert not highway[t] and t not in standing
            else:
                assert k == NO_TASK and t == -1
        for shared in (FETCH, RETURN):
            targets = target[e][kind[e] == shared]
            assert len(set(targets.tolist())) == len(targets), f"two robots share a target in env {e}"
        waiting = {c for c in standing if requested[shelf_grid[c]]} - set(target[e][kind[e] == FETCH].tolist())
        idle = (kind[e] == NO_TASK) & (carried == n_shelves)
        assert not (idle.any() and waiting), f"env {e}: a free robot without a task while shelves wait"


def test_every_task_is_possible_and_unshared_under_random_play_with_resets():
    env, transform, base = allocated("small-4ag", 8, max_steps=40)
    generator = torch.Generator().manual_seed(1)
    td = env.reset()
    kinds = set()
    for _ in range(100):
        # random play that toggles often, so that robots pick up, deliver by chance and drop a lot
        td["agents", "action"] = torch.multinomial(torch.tensor([1.0, 4.0, 1.0, 1.0, 2.0]), 8 * 4, replacement=True,
                                                   generator=generator).view(8, 4)
        step_td, td = env.step_and_maybe_reset(td)
        check_invariants(transform, base)
        features = td["agents", "observation"][..., -EXTRA:]
        assert torch.equal(features[..., 2:].sum(-1) > 0, transform.kind > 0)
        kinds |= set(transform.kind.unique().tolist())
    assert kinds == {NO_TASK, FETCH, DELIVER, RETURN} or kinds == {FETCH, DELIVER, RETURN}
    assert transform.solver_calls > 0


# ---------------------------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("family", sorted(set(FAMILIES) - {"rware"}))
def test_other_families_refuse_the_allocation_naming_the_valid_ones(family):
    settings = FAMILIES[family].settings_class(task_allocation=True)
    with pytest.raises(ValueError, match=r"no task allocation.*\['rware'\]"):
        make_family(settings)


def test_rware_refuses_the_allocation_without_flattened_observations():
    with pytest.raises(ValueError, match="FLATTENED.*observation_type=flattened"):
        make_family(RwareSettings(task="tiny-2ag", task_allocation=True, overrides={"observation_type": "image"}))


def test_the_allocation_experiment_trains_and_evaluates_through_the_app(tmp_path):
    run = run_in_process("experiment=mappo_allocation", "env=tiny_2ag", "env.overrides.max_steps=50",
                         "algo.num_envs=4", "algo.frames_per_batch=200", "algo.minibatch_size=100",
                         "train.total_frames=200", "train.log_interval=200", "train.eval_episodes=2", "train.gif=false",
                         "train.progress_bar=false", "logger=none", run_dir=tmp_path / "run")
    assert run.settings.env.task_allocation and run.settings.algo.name == "mappo"
    assert run.trainer.env_info.obs_shape == (71 + EXTRA,)  # the policy reads the tasks
    assert run.final["eval/deliveries"] >= 0


# ---------------------------------------------------------------------------------------------- learning
# benchmarks/allocation_learning.py's runs: flat IPPO against IPPO over the allocation, tiny-2ag, 100-step
# episodes, its fast settings; it holds the three-seed figures (docs/environments/rware.md)
SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "allocation_learning.py"
_spec = importlib.util.spec_from_file_location("allocation_learning", SCRIPT)
allocation_learning = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(allocation_learning)
LEARNING_FRAMES = 300_000
LEARNED_DELIVERIES = 1.0  # greedy deliveries per 100-step episode


@pytest.mark.learning
# One seed keeps the learning tier within CI's budget (each seed is two 300k-frame runs); the 3-seed
# figures (1.91 / 2.38 / 2.59 over the allocation, 0.00 flat) come from benchmarks/allocation_learning.py.
@pytest.mark.parametrize("seed", [0])
def test_ippo_with_the_allocation_delivers_where_flat_ippo_does_not(seed, tmp_path):
    allocated = allocation_learning.train("ippo_allocation", seed, LEARNING_FRAMES, tmp_path / "allocation")
    flat = allocation_learning.train("ippo", seed, LEARNING_FRAMES, tmp_path / "flat")
    assert allocated["deliveries"] >= LEARNED_DELIVERIES > flat["deliveries"], (allocated, flat)
