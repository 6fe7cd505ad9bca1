"""One warehouse step and the initial-state distribution, as functions of tensors.

A step follows the reference's order: requested moves and turns, load-aware cancellation,
collision resolution (:mod:`~warehouse_marl.envs.rware.movement`), pick-ups and drops, deliveries goal
by goal (each replacing its request with a uniform draw from the unrequested shelves), then the
step and inactivity counters. It is split in three phases; ``RwareEnv(compile_dynamics=True)``
compiles the first (and the observation), while the grid caches are updated in place in between
(in-place scatters into graph inputs are slower under ``torch.compile`` than in eager mode):

* :func:`plan_moves` (pure): who moves, turns, picks up and drops;
* :func:`apply_moves` (in place): move agents and carried shelves in the grid caches;
* :func:`settle` (pure, eager): deliveries, request replacement, rewards, counters and limits. The
  deliveries of all goals are resolved together in rounds, one per delivery in the env that
  delivers most this step (:func:`deliver`), so their number depends on the data; traced by
  ``torch.compile`` it is the static bound, one round per goal, with the same results.

At small batches ``RwareEnv(compile_dynamics=True)`` compiles all three phases and the observation
as one graph instead (the grid update on copies of the caches): there a graph's fixed per-call cost,
not its arithmetic, is what a step pays, and two graphs with eager phases between pay it twice.

Randomness enters only as the ``replacement_draw`` argument of :func:`settle`.

At small batches, eagerly on the CPU, the phases skip work that cannot change anything, after one
cheap test each (:func:`~warehouse_marl.envs.rware.movement.eager_shortcuts`): the move planning
when no agent steps FORWARD, the pick-ups and drops when none toggles, collision resolution when no
agent asks to change cell, the grid writes when no agent moves. At ``num_envs=1`` a step is a few
hundred tensor ops of a few microseconds each, and these skip about half of them
(``benchmarks/README.md``). The tests cost a device sync, so they are off on a GPU, off under
``torch.compile`` (whose graphs stay branch-free) and off above 64 envs (where they would almost
never pass); the results are the same either way. (The deliveries test for a requested shelf on a
goal at every batch size: it is the end of their rounds.)
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import NamedTuple

import torch

from warehouse_marl.envs.rware.geometry import Geometry
from warehouse_marl.envs.rware.movement import eager_shortcuts, resolve_moves
from warehouse_marl.envs.rware.types import Action, RewardType, StepInfo, WarehouseState

# Plain ints: under torch.compile (2.13), ``tensor == IntEnum member`` traces to a Python bool.
FORWARD, TOGGLE_LOAD = int(Action.FORWARD), int(Action.TOGGLE_LOAD)


@dataclass(frozen=True)
class Rules:
    """The scalar parameters that the dynamics need."""

    n_agents: int
    n_shelves: int
    request_queue_size: int
    msg_bits: int
    reward_type: RewardType
    max_steps: int | None
    max_inactivity_steps: int | None


class MovePlan(NamedTuple):
    """What :func:`plan_moves` decided (all ``[B, n]`` unless noted)."""

    new_cell: torch.Tensor
    new_heading: torch.Tensor
    new_carried: torch.Tensor
    has_delivered: torch.Tensor
    message: torch.Tensor
    moved_shelf: torch.Tensor  # bool: carrying and moving, so the shelf changes cell too
    drop_reward: torch.Tensor  # float32: TWO_STAGE's second half, paid on drop
    blocked_moves: torch.Tensor  # [B]
    idle_agents: torch.Tensor  # [B]
    chain_ties: torch.Tensor  # [B]


def plan_moves(geometry: Geometry, rules: Rules, state: WarehouseState, actions: torch.Tensor) -> MovePlan:
    """Resolve one step's moves, turns and loads without touching the state.

    Args:
        actions: ``[B, n]`` int64 :class:`Action` values, or ``[B, n, 1 + msg_bits]`` when agents
            also send message bits (the action first, then the bits).
    """
    n_shelves = rules.n_shelves
    if rules.msg_bits > 0:
        message = actions[..., 1:].to(torch.float32)
        actions = actions[..., 0]
    else:
        message = state.message
    cell, heading, carried = state.agent_cell, state.agent_dir, state.carried_shelf
    agent_grid, shelf_grid = state.agent_grid, state.shelf_grid
    carrying = carried < n_shelves

    shortcuts = eager_shortcuts(cell)
    batch_zeros = torch.zeros(cell.shape[0], dtype=torch.int64, device=cell.device)
    no_reward = torch.zeros(cell.shape, dtype=torch.float32, device=cell.device)

    # Requested moves; a move off the map leaves the agent standing.
    forward = actions == FORWARD
    if shortcuts and not bool(forward.any()):  # nobody asks to move
        moves, new_cell, blocked_moves, chain_ties = forward, cell, batch_zeros, batch_zeros
    else:
        ahead = cell + geometry.move_delta[heading]
        ahead_in_map = geometry.in_map[ahead]
        target = torch.where(forward & ahead_in_map, ahead, cell)
        # A loaded agent cannot enter a cell holding a shelf, unless a loaded agent stands there
        # (which it may follow if that agent leaves).
        occupant = agent_grid.gather(1, target).long()
        occupant_carrying = torch.cat([carrying, carrying.new_zeros(carrying.shape[0], 1)], 1).gather(1, occupant)
        into_shelf = shelf_grid.gather(1, target) < n_shelves
        cancelled = carrying & (target != cell) & into_shelf & ~occupant_carrying
        target = torch.where(cancelled, cell, target)

        resolution = resolve_moves(cell, target, agent_grid, geometry.move_delta)
        moves = resolution.moves
        new_cell = torch.where(moves, target, cell)
        blocked_moves = (forward & ahead_in_map & ~moves).sum(1)
        chain_ties = resolution.chain_ties.sum(1)
    new_heading = geometry.turn[actions, heading]

    # Pick up (the shelf under an empty-handed agent) and drop (only off the highways).
    toggle = actions == TOGGLE_LOAD
    if shortcuts and not bool(toggle.any()):  # nobody toggles: loads and delivery flags stand
        new_carried, has_delivered, drop_reward = carried, state.has_delivered, no_reward
    else:
        shelf_here = shelf_grid.gather(1, cell).long()
        picks = toggle & ~carrying & (shelf_here < n_shelves)
        drops = toggle & carrying & ~geometry.highway[cell]
        drop_reward = no_reward
        if rules.reward_type == RewardType.TWO_STAGE:
            drop_reward = drop_reward + 0.5 * (drops & state.has_delivered)
        new_carried = torch.where(picks, shelf_here, torch.where(drops, n_shelves, carried))
        has_delivered = state.has_delivered & ~drops
    idle = (new_cell == cell) & (new_heading == heading) & (new_carried == carried)
    return MovePlan(
        new_cell=new_cell,
        new_heading=new_heading,
        new_carried=new_carried,
        has_delivered=has_delivered,
        message=message,
        moved_shelf=carrying & moves,
        drop_reward=drop_reward,
        blocked_moves=blocked_moves,
        idle_agents=idle.sum(1),
        chain_ties=chain_ties,
    )


def put_rows(table: torch.Tensor, index: torch.Tensor, values) -> None:
    """``table[b, index[b, j]] = values[b, j]`` in place, for a ``[B, K]`` table.

    The same as ``table.scatter_(1, index, values)``, written as one flat ``index_put_``, which is
    several times faster on the CPU. Indices within a row must be distinct (or point at a trash
    slot whose value does not matter).
    """
    rows, width = table.shape
    if rows == 1:  # one env: the flat index is the index
        flat = index.reshape(-1)
    else:
        offsets = torch.arange(0, rows * width, width, device=table.device).view(rows, *([1] * (index.dim() - 1)))
        flat = (index + offsets).reshape(-1)
    if isinstance(values, torch.Tensor):
        table.view(-1).index_put_((flat,), values.reshape(-1).to(table.dtype))
    else:
        table.view(-1).index_fill_(0, flat, values)


def apply_moves(geometry: Geometry, rules: Rules, state: WarehouseState, plan: MovePlan) -> WarehouseState:
    """Write the planned moves into the position caches (in place) and return the moved state."""
    n, n_shelves, trash = rules.n_agents, rules.n_shelves, geometry.trash
    cell = state.agent_cell
    moved_state = state._replace(agent_cell=plan.new_cell, agent_dir=plan.new_heading, carried_shelf=plan.new_carried,
                                 has_delivered=plan.has_delivered, message=plan.message)
    if eager_shortcuts(cell) and not bool((plan.new_cell != cell).any()):
        return moved_state  # nobody moved, so no shelf moved either: the grids stand
    # Clear every old cell first, then write the new ones, so chains of movers stay consistent.
    # Agents that keep their shelf in place write to the trash slots.
    moved = plan.moved_shelf
    state.shelf_grid.scatter_(1, torch.where(moved, cell, trash), n_shelves)
    put_rows(state.shelf_grid, torch.where(moved, plan.new_cell, trash), state.carried_shelf)
    state.shelf_grid[:, trash] = n_shelves
    put_rows(state.shelf_cell, torch.where(moved, state.carried_shelf, n_shelves), plan.new_cell)
    state.agent_grid.scatter_(1, cell, n)
    put_rows(state.agent_grid, plan.new_cell, torch.arange(n, device=cell.device).expand_as(cell))
    return moved_state


def settle(geometry: Geometry, rules: Rules, state: WarehouseState, plan: MovePlan,
           replacement_draw: torch.Tensor) -> tuple[WarehouseState, StepInfo]:
    """Deliveries, rewards and counters after :func:`apply_moves`.

    Args:
        replacement_draw: ``[B, G]`` uniform floats in ``[0, 1)``; the ``k``-th delivery of the
            step (goals in order) uses column ``k`` to choose the shelf that replaces it, as the
            reference consumes one draw per delivery.

    The deliveries run in rounds (:func:`deliver`): eagerly their number depends on the data, so at
    large batches this phase stays eager between the compiled graphs (its tensors are ``[B, G]`` and
    ``[B, R]``, a few dozen small ops a step); the small-batch whole-step graph traces it with one
    round per goal.
    """
    queue, requested, reward, has_delivered, deliveries = deliver(geometry, rules, state, plan, replacement_draw)
    step_count = state.step_count + 1
    inactive_steps = torch.where(deliveries > 0, 0, state.inactive_steps + 1)
    truncated = torch.zeros_like(deliveries, dtype=torch.bool)
    if rules.max_steps:
        truncated = truncated | (step_count >= rules.max_steps)
    if rules.max_inactivity_steps:
        truncated = truncated | (inactive_steps >= rules.max_inactivity_steps)
    new_state = state._replace(request_queue=queue, requested=requested, has_delivered=has_delivered,
                               step_count=step_count, inactive_steps=inactive_steps)
    info = StepInfo(reward=reward, deliveries=deliveries, blocked_moves=plan.blocked_moves,
                    idle_agents=plan.idle_agents, chain_ties=plan.chain_ties, truncated=truncated)
    return new_state, info


def deliver(geometry: Geometry, rules: Rules, state: WarehouseState, plan: MovePlan, replacement_draw: torch.Tensor):
    """The reference's delivery loop over the goals, vectorised over goals and envs.

    The reference visits the goals in order; a goal delivers when the shelf standing on it is
    requested *at that moment*, and each delivery replaces its request with a draw from the shelves
    then unrequested, so a replacement may request a shelf standing on a later goal, which then
    delivers too. Here each round finds, in every env at once, the first goal after the previous
    delivery whose shelf is requested (a ``[B, G]`` test), draws its replacement and marks later goals
    whose shelf the replacement requests. Rounds repeat while any env has such a goal: as many as
    the most deliveries in one env this step (usually 0 or 1), not one per goal.
    Under ``torch.compile`` (branch-free) it runs ``G`` rounds, the most one env can need: each round
    delivers at a goal after the previous one, and a round in which an env finds no pending goal leaves
    it as it is (its pending set stays empty from then on), so the extra rounds change nothing.

    Returns:
        ``(request_queue [B, R], requested [B, S + 1], reward [B, n], has_delivered [B, n],
        deliveries [B])``.
    """
    n, n_shelves = rules.n_agents, rules.n_shelves
    queue, requested = state.request_queue, state.requested
    reward, has_delivered = plan.drop_reward, state.has_delivered
    batch, n_goals = queue.shape[0], geometry.goal_cells.numel()
    deliveries = torch.zeros(batch, dtype=torch.int64, device=queue.device)
    if rules.request_queue_size == 0:
        return queue, requested, reward, has_delivered, deliveries
    goal_shelf = state.shelf_grid.index_select(1, geometry.goal_cells).long()  # [B, G], S where none
    pending = requested.gather(1, goal_shelf)  # [B, G]: the shelf on the goal is requested now
    traced = torch.compiler.is_compiling()
    if not traced and not bool(pending.any()):  # most steps: no requested shelf on a goal, nothing changes
        return queue, requested, reward, has_delivered, deliveries
    goal_index = torch.arange(n_goals, device=queue.device)
    delivered = torch.zeros_like(pending)  # [B, G]
    unvisited = torch.ones_like(pending)  # goals after the last delivery so far
    n_candidates = n_shelves - rules.request_queue_size
    for _ in range(n_goals) if traced else itertools.count():
        pending = pending & unvisited
        found = pending.any(1)  # [B]
        if not traced and not bool(found.any()):
            break
        goal = torch.where(found, pending.to(torch.uint8).argmax(1), n_goals)  # first pending goal (G: none)
        at_goal = goal_index == goal[:, None]
        delivered = delivered | at_goal
        unvisited = goal_index > goal[:, None]
        shelf = goal_shelf.gather(1, goal.clamp(max=n_goals - 1)[:, None])  # [B, 1]
        uniform = replacement_draw.gather(1, deliveries.clamp(max=n_goals - 1)[:, None])[:, 0]
        replacement = _draw_unrequested(queue, uniform, n_candidates)[:, None]  # [B, 1]
        queue = torch.where((queue == shelf) & found[:, None], replacement, queue)
        pending = pending | ((goal_shelf == replacement) & found[:, None])
        deliveries = deliveries + found
    requested = torch.zeros_like(requested).scatter_(1, queue, True)
    if rules.reward_type == RewardType.GLOBAL:
        return queue, requested, reward + deliveries[:, None].float(), has_delivered, deliveries
    # The delivering agent stands on its goal (a shelf reaches a goal only carried); none: slot n.
    goal_agent = state.agent_grid.index_select(1, geometry.goal_cells).long()
    paid = torch.zeros(batch, n + 1, dtype=torch.float32, device=queue.device)
    paid = paid.scatter_add_(1, goal_agent, delivered.float())[:, :n]
    if rules.reward_type == RewardType.INDIVIDUAL:
        return queue, requested, reward + paid, has_delivered, deliveries
    return queue, requested, reward + 0.5 * paid, has_delivered | (paid > 0), deliveries


def step(geometry: Geometry, rules: Rules, state: WarehouseState, actions: torch.Tensor,
         replacement_draw: torch.Tensor) -> tuple[WarehouseState, StepInfo]:
    """Advance every environment by one step (the three phases in order, eagerly).

    The grid caches of ``state`` are updated in place; all other fields are new tensors.
    """
    plan = plan_moves(geometry, rules, state, actions)
    state = apply_moves(geometry, rules, state, plan)
    return settle(geometry, rules, state, plan, replacement_draw)


def _draw_unrequested(queue: torch.Tensor, uniform: torch.Tensor, n_candidates: int) -> torch.Tensor:
    """The ``floor(u * n_candidates)``-th shelf (in index order) that is not in ``queue``, ``[B]``.

    With the requested shelves sorted, ``q_j - j`` is the number of unrequested shelves below
    ``q_j``; the ``a``-th unrequested shelf is ``a`` plus the number of requested ones with
    ``q_j - j <= a`` (one sort and one comparison over ``R``, not a scan over all ``S`` shelves).
    """
    answer = (uniform * n_candidates).long().clamp(max=n_candidates - 1)
    below = queue.sort(1).values - torch.arange(queue.shape[1], device=queue.device)
    return answer + (below <= answer[:, None]).sum(1)


def grid_dtype(count: int) -> torch.dtype:
    """The smallest integer dtype that holds indices ``0..count`` (grids are read far more than
    written, so their size is memory traffic on every step)."""
    return torch.int16 if count < 2**15 - 1 else torch.int32


def build_grids(geometry: Geometry, agent_cell: torch.Tensor, shelf_cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Fresh ``agent_grid`` / ``shelf_grid`` caches ``[B, cells + 1]`` for the given positions."""
    batch, n = agent_cell.shape
    n_shelves = shelf_cell.shape[1]
    device = agent_cell.device
    agent_dtype, shelf_dtype = grid_dtype(n), grid_dtype(n_shelves)
    agent_grid = torch.full((batch, geometry.n_cells + 1), n, dtype=agent_dtype, device=device)
    agent_grid.scatter_(1, agent_cell, torch.arange(n, dtype=agent_dtype, device=device).expand(batch, n))
    shelf_grid = torch.full((batch, geometry.n_cells + 1), n_shelves, dtype=shelf_dtype, device=device)
    shelf_grid.scatter_(1, shelf_cell, torch.arange(n_shelves, dtype=shelf_dtype, device=device).expand(batch, n_shelves))
    return agent_grid, shelf_grid


def initial_state(geometry: Geometry, rules: Rules, batch: int, generator: torch.Generator | None) -> WarehouseState:
    """Sample ``batch`` initial states as the reference's ``reset`` does.

    Agents take distinct cells drawn uniformly over the whole map (under shelves and on goals
    too), headings are uniform, and the request queue is a uniform draw without replacement.
    """
    device = geometry.device
    n, n_shelves, queue_size = rules.n_agents, rules.n_shelves, rules.request_queue_size
    n_map = geometry.map_cells.shape[0]
    placement = torch.rand(batch, n_map, generator=generator, device=device).topk(n, dim=1).indices
    agent_cell = geometry.map_cells[placement]
    agent_dir = torch.randint(0, 4, (batch, n), generator=generator, device=device)
    if queue_size > 0:
        queue = torch.rand(batch, n_shelves, generator=generator, device=device).topk(queue_size, dim=1).indices
    else:
        queue = torch.zeros(batch, 0, dtype=torch.int64, device=device)
    requested = torch.zeros(batch, n_shelves + 1, dtype=torch.bool, device=device)
    requested.scatter_(1, queue, True)
    shelf_cell = torch.cat([geometry.shelf_home, geometry.shelf_home.new_full((1,), geometry.trash)])
    shelf_cell = shelf_cell.expand(batch, n_shelves + 1).clone()
    agent_grid, shelf_grid = build_grids(geometry, agent_cell, shelf_cell[:, :n_shelves])
    zeros = torch.zeros(batch, dtype=torch.int64, device=device)
    return WarehouseState(
        agent_cell=agent_cell,
        agent_dir=agent_dir,
        carried_shelf=torch.full((batch, n), n_shelves, dtype=torch.int64, device=device),
        shelf_cell=shelf_cell,
        request_queue=queue,
        requested=requested,
        has_delivered=torch.zeros(batch, n, dtype=torch.bool, device=device),
        message=torch.zeros(batch, n, rules.msg_bits, dtype=torch.float32, device=device),
        step_count=zeros,
        inactive_steps=zeros.clone(),
        agent_grid=agent_grid,
        shelf_grid=shelf_grid,
    )
