"""The vectorised RWARE step at scale against literal ports of the reference's loops.

``dynamics.settle`` resolves the deliveries of all goals in rounds and ``movement.resolve_moves``
stops its pointer doubling early; both must give exactly what the reference's sequential code
gives. Random states are crowded on purpose (agents carrying shelves onto every goal, few unrequested
shelves left to draw from), so that the rare cases happen often: a replacement that requests the
shelf standing on a later goal, several deliveries in one env and step, long chains of movers.
"""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.rware import dynamics, movement

# Eight goals and eight shelves: with a queue of six, each draw picks one of two shelves, often one
# standing on a later goal.
DENSE_GOALS_LAYOUT = """
x.x.x.x.
x.x.x.x.
........
gggggggg
"""


def reference_deliveries(goals, shelf_at, agent_at, queue, draws, n_shelves, n_agents):
    """rware 2.0.0's delivery loop (``Warehouse.step``), for one env, in plain Python.

    ``shelf_at`` / ``agent_at`` map a goal's (x, y) to the shelf / agent there; ``draws[k]`` is the
    uniform of the ``k``-th delivery. Returns the new queue, the per-agent delivery count and the
    number of deliveries.
    """
    queue, paid, k = list(queue), [0] * n_agents, 0
    for goal in goals:
        shelf = shelf_at.get(goal)
        if shelf is None or shelf not in queue:
            continue
        requested = set(queue)
        candidates = [s for s in range(n_shelves) if s not in requested]
        # (the product in float32, as the env computes it)
        new_request = candidates[min(int(np.float32(draws[k]) * np.float32(len(candidates))), len(candidates) - 1)]
        k += 1
        queue[queue.index(shelf)] = new_request
        if goal in agent_at:
            paid[agent_at[goal]] += 1
    return queue, paid, k


def crowded_goal_states(env: RwareEnv, rng: np.random.Generator, goal_share: float, request_bias: float):
    """Public states with a loaded agent on each goal with probability ``goal_share``; each such
    shelf is requested with probability ``request_bias`` (the rest of the queue is random)."""
    layout, config = env.layout, env.config
    n, n_shelves, queue_size = config.n_agents, layout.n_shelves, config.request_queue_size
    goals = list(layout.goals)
    all_cells = [(x, y) for y in range(layout.height) for x in range(layout.width)]
    states = []
    for _ in range(env.num_envs):
        shelf_pos = layout.shelf_cells.copy()
        on_goal = [g for g in goals if rng.random() < goal_share][:n]
        carried = rng.choice(n_shelves, size=len(on_goal), replace=False)
        taken = set(on_goal)
        free = [c for c in all_cells if c not in taken]
        others = [free[i] for i in rng.choice(len(free), size=n - len(on_goal), replace=False)]
        agent_pos = np.array(on_goal + others, dtype=np.int64).reshape(n, 2)
        carrying = np.full(n, -1)
        carrying[:len(on_goal)] = carried
        shelf_pos[carried] = agent_pos[:len(on_goal)]
        wanted = [int(s) for s in carried if rng.random() < request_bias][:queue_size]
        rest = [s for s in rng.permutation(n_shelves).tolist() if s not in wanted]
        queue = wanted + rest[:queue_size - len(wanted)]
        order = rng.permutation(n)  # agents on goals get arbitrary indices
        states.append({"agent_pos": agent_pos[order], "agent_dir": rng.integers(0, 4, n), "agent_carrying": carrying[order],
                       "shelf_pos": shelf_pos, "request_queue": np.array(rng.permutation(queue)),
                       "step_count": np.array(0)})
    return TensorDict({k: torch.as_tensor(np.stack([s[k] for s in states])) for k in states[0]},
                      batch_size=(env.num_envs,))


@pytest.mark.parametrize("task, overrides, goal_share, request_bias", [
    (None, {"layout": DENSE_GOALS_LAYOUT, "n_agents": 10, "request_queue_size": 6}, 0.9, 0.5),
    (None, {"layout": DENSE_GOALS_LAYOUT, "n_agents": 10, "request_queue_size": 6, "reward_type": "twostage"},
     0.9, 0.5),
    (None, {"layout": DENSE_GOALS_LAYOUT, "n_agents": 10, "request_queue_size": 6, "reward_type": "global"},
     0.9, 0.5),
    ("scale-128ag", {}, 0.7, 0.3),
])
def test_deliveries_match_the_reference_loop_on_crowded_goals(task, overrides, goal_share, request_bias):
    env = RwareEnv(task, num_envs=32, seed=0, include_state=False, **overrides)
    layout, config = env.layout, env.config
    n, n_shelves, n_goals = config.n_agents, layout.n_shelves, len(layout.goals)
    rng = np.random.default_rng(0)
    several, chained = 0, 0
    for _ in range(4):
        state = crowded_goal_states(env, rng, goal_share, request_bias)
        env.set_state(state)
        draws = torch.as_tensor(rng.random((env.num_envs, n_goals)), dtype=torch.float32)
        env.replacement_draws = lambda draws=draws: draws
        noop = torch.zeros(env.num_envs, n, dtype=torch.int64)
        out = env.step(TensorDict({"agents": {"action": noop}}, batch_size=(env.num_envs,)))["next"]
        after = env.get_state()
        for i in range(env.num_envs):
            pos = state["agent_pos"][i].tolist()
            carrying = state["agent_carrying"][i].tolist()
            shelf_at = {tuple(pos[a]): carrying[a] for a in range(n) if carrying[a] >= 0}
            agent_at = {tuple(pos[a]): a for a in range(n)}
            initially = set(state["request_queue"][i].tolist())
            queue, paid, k = reference_deliveries(layout.goals, shelf_at, agent_at, state["request_queue"][i].tolist(),
                                                  draws[i].tolist(), n_shelves, n)
            assert after["request_queue"][i].tolist() == queue, i
            assert int(out["stats", "deliveries"][i, 0]) == k, i
            several += k > 1
            chained += k > len(initially & set(shelf_at.values()))
            reward = out["agents", "reward"][i, :, 0]
            expected = {"INDIVIDUAL": torch.tensor(paid, dtype=torch.float32),
                        "TWO_STAGE": 0.5 * torch.tensor(paid, dtype=torch.float32),
                        "GLOBAL": torch.full((n,), float(k))}[config.reward_type.name]
            assert torch.equal(reward, expected), i
            if config.reward_type.name == "TWO_STAGE":
                assert after["agent_has_delivered"][i].tolist() == [p > 0 for p in paid], i
            assert int(after["inactive_steps"][i]) == (0 if k else 1)
    assert several > 0, "no env delivered twice in one step: the case tests nothing about rounds"
    if task is None:  # (at 3,712 shelves a draw hitting a goal's shelf is rare)
        assert chained > 0, "no replacement requested a later goal's shelf: the case tests nothing about it"


def crowded_moves(env: RwareEnv, batch: int, block: tuple[int, int], rng: np.random.Generator):
    """``batch`` move requests as ``resolve_moves`` takes them, ``(agent_cell, target_cell, agent_grid)``.

    In each env a ``w x h`` block of the floor holds either a snake (agents along a serpentine path,
    each asking for the next one's cell; its head asks for an empty cell, its own cell, or the cell
    of the snake agent beside it: a chain of up to ``w * h - 1`` hops, a blocked chain, or a rotation
    with a tail) or a random crowd (each cell taken with probability 0.85, random directions: swaps,
    short chains, equal-length ties). The other agents stand or step into random directions elsewhere.
    """
    geometry, layout, n = env.geometry, env.layout, env.n_agents
    width, height = block
    cells, targets = [], []
    for _ in range(batch):
        x0, y0 = int(rng.integers(0, layout.width - width)), int(rng.integers(0, layout.height - height))
        path = [(x0 + (dx if dy % 2 == 0 else width - 1 - dx), y0 + dy) for dy in range(height) for dx in range(width)]
        inside = set(path)
        if rng.random() < 0.5:  # a snake
            length = int(rng.integers(width + 2, len(path)))
            placed = path[:length]
            wanted = path[1:length + 1] if length < len(path) else path[1:length] + [path[-1]]
            head_choice = rng.integers(0, 3)
            hx, hy = placed[-1]
            if head_choice == 1:
                wanted[-1] = placed[-1]  # the head stands: nobody in the snake moves
            elif head_choice == 2 and (hx, hy - 1) in inside:
                wanted[-1] = (hx, hy - 1)  # into the snake's previous row: a rotation with a tail
        else:  # a random crowd
            placed = [c for c in path if rng.random() < 0.85]
            steps = [(0, -1), (0, 1), (-1, 0), (1, 0)]
            wanted = [(x + steps[d][0], y + steps[d][1]) for (x, y), d in zip(placed, rng.integers(0, 4, len(placed)))]
        outside = [(x, y) for y in range(layout.height) for x in range(layout.width) if (x, y) not in inside]
        others = [outside[i] for i in rng.choice(len(outside), size=n - len(placed), replace=False)]
        placed, wanted = placed + others, wanted + [
            (x + int(rng.integers(-1, 2)), y) if rng.random() < 0.3 else (x, y) for x, y in others]
        wanted = [(x, y) if 0 <= x < layout.width and 0 <= y < layout.height else start
                  for (x, y), start in zip(wanted, placed)]
        order = rng.permutation(n)
        cells.append([geometry.cell(*placed[i]) for i in order])
        targets.append([geometry.cell(*wanted[i]) for i in order])
    cell, target = torch.tensor(cells), torch.tensor(targets)
    agent_grid, _ = dynamics.build_grids(geometry, cell, geometry.shelf_home.expand(batch, -1))
    return cell, target, agent_grid


@pytest.mark.parametrize("task, block", [("scale-128ag", (10, 6)), ("scale-32ag", (5, 3)), ("tiny-19ag", (5, 3))])
def test_collision_rounds_bounded_by_the_data_give_the_full_count_result(task, block, monkeypatch):
    """Eagerly, pointer doubling stops once it covers the longest possible chain; compiled graphs run
    ceil(log2 n) rounds. Both must decide the same moves and ties."""
    env = RwareEnv(task, num_envs=1, seed=0, include_state=False)
    cell, target, agent_grid = crowded_moves(env, 128, block, np.random.default_rng(0))
    bounded = movement.resolve_moves(cell, target, agent_grid, env.geometry.move_delta)
    with monkeypatch.context() as patch:  # what a compiled graph runs: the static number of rounds
        patch.setattr(movement.torch.compiler, "is_compiling", lambda: True)
        full = movement.resolve_moves(cell, target, agent_grid, env.geometry.move_delta)
    assert torch.equal(bounded.moves, full.moves)
    assert torch.equal(bounded.chain_ties, full.chain_ties)
    into_agent = (target != cell) & (agent_grid.gather(1, target) < env.n_agents)
    longest_bound = int(into_agent.sum(1).max())
    assert movement.doubling_rounds(longest_bound + 1) < movement.doubling_rounds(env.n_agents)  # fewer rounds ran
    assert int(full.chain_ties.sum()) > 0 and int(full.moves.sum()) > 0


@pytest.mark.slow  # (a cold compile of this graph takes ~90 s on the 2-core VM)
def test_compiled_whole_step_matches_eager_on_crowded_goals():
    """``compile_dynamics`` at a small batch runs the whole step as one graph, its deliveries in the
    static number of rounds (one per goal): the same outputs and states as the eager step's rounds,
    on states where envs deliver several times in one step and replacements request later goals."""
    overrides = {"layout": DENSE_GOALS_LAYOUT, "n_agents": 10, "request_queue_size": 6, "include_state": True}
    eager = RwareEnv(None, num_envs=32, seed=0, **overrides)
    compiled = RwareEnv(None, num_envs=32, seed=0, compile_dynamics=True, **overrides)
    assert compiled._whole_step is not None
    rng = np.random.default_rng(1)
    generator = torch.Generator()
    several = 0
    for round_ in range(3):
        state = crowded_goal_states(eager, rng, 0.9, 0.5)
        draws = torch.as_tensor(rng.random((32, len(eager.layout.goals))), dtype=torch.float32)
        outs, states = [], []
        for env in (eager, compiled):
            env.set_state(state)
            env.replacement_draws = lambda draws=draws: draws
            generator.manual_seed(round_)  # the same random actions for both envs
            steps = []
            actions = [torch.zeros(32, 10, dtype=torch.int64)] + [torch.randint(0, 5, (32, 10), generator=generator)
                                                                  for _ in range(3)]
            for action in actions:
                steps.append(env.step(TensorDict({"agents": {"action": action}}, batch_size=(32,)))["next"])
            outs.append(steps)
            states.append(env.get_state())
        for step, (ours, theirs) in enumerate(zip(*outs)):
            for key in theirs.keys(True, True):
                assert torch.equal(ours[key], theirs[key]), (step, key)
        assert all(torch.equal(states[0][key], states[1][key]) for key in states[0].keys(True, True))
        several += int((outs[0][0]["stats", "deliveries"] > 1).sum())
    assert several > 0, "no env delivered twice in one step: the case tests nothing about the rounds"
