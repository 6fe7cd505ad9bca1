"""Simultaneous-move collision resolution, vectorised over environments and agents.

The reference (``rware==2.0.0``) builds a directed graph with one edge per agent, from its cell
to the cell it wants (a self-loop when it stays), and resolves each weakly connected component:

* a component whose cycle has length 2 (a head-on swap): nobody moves;
* a component with any other cycle (a self-loop, i.e. a standing agent, or a rotation of three
  or more agents): exactly the agents on the cycle commit; everyone queued behind fails;
* a component without a cycle (a tree draining into one empty cell): the agents on one longest
  path commit, all others fail.

Here the same is computed with tensors. Each agent points to the agent standing on its target
cell (its *successor*); agents that stay, or that move into an empty cell, point to themselves.
That functional graph is resolved with pointer doubling in ``ceil(log2 n)`` rounds:

1. ``hops`` (distance to the chain end) and the end/cycle node each agent drains into;
2. cycle membership (the image of the ``2^R``-th successor map is exactly the cycle nodes);
3. for trees, the deepest chain through each agent, propagated towards the root by
   scatter-max over the same doubling levels;
4. at each target cell, the entering agent with the deepest chain is selected. Agents entering
   a cell can only come from its four neighbours, so the competitors are found by four grid
   lookups instead of a per-cell scratch buffer. Ties go to the lowest agent index — the
   reference leaves equal-length ties to networkx's iteration order, so this is the one place
   where we choose a rule. An agent commits when it and every agent ahead of it were selected.

When no agent asks to change cell there is nothing to resolve: at small batches, eagerly on the
CPU (:func:`eager_shortcuts`), that is tested first (one reduction) and the rounds are skipped (a
common step at one env with few agents).

Eagerly on the CPU the doubling stops after ``R`` rounds with ``2^R`` above the most agents moving
into agents in any env (a bound on every chain's hops and every tail's length), which at 128 agents
is typically 2-4 rounds instead of 7. Rounds beyond that change nothing: chain ends are fixed
points, whose hops add zero; rotation nodes only keep rotating (their hops are never read, and the
image of the last level is the rotation's nodes either way); the scatter-max and the ``chain_ok``
walk reach no further agent. ``tests/test_rware_scale_step.py`` checks it against the full count.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

# Above this many envs a "nobody does X" test almost never passes (it needs all B x n agents to
# agree), so it would only cost its reduction and sync.
SHORTCUT_MAX_BATCH = 64


def eager_shortcuts(tensor: torch.Tensor) -> bool:
    """Whether the data-dependent shortcuts of a step apply to a ``[B, ...]`` tensor: a small batch
    (``B <= SHORTCUT_MAX_BATCH``), eager (not tracing, so compiled graphs stay branch-free) and on the
    CPU (the test is a device sync on a GPU)."""
    return tensor.shape[0] <= SHORTCUT_MAX_BATCH and tensor.device.type == "cpu" and not torch.compiler.is_compiling()


class MoveResolution(NamedTuple):
    """``[B, n]`` outcome of :func:`resolve_moves`."""

    moves: torch.Tensor  # bool: the agent changes cell this step
    chain_ties: torch.Tensor  # bool: the agent lost an equal-length longest-chain tie


def doubling_rounds(n_agents: int) -> int:
    """Rounds so that ``2 ** rounds >= n_agents`` (a chain has at most ``n - 1`` hops)."""
    return max(1, (n_agents - 1).bit_length())


def resolve_moves(agent_cell: torch.Tensor, target_cell: torch.Tensor, agent_grid: torch.Tensor,
                  move_delta: torch.Tensor) -> MoveResolution:
    """Decide which agents move.

    Args:
        agent_cell: ``[B, n]`` current cells.
        target_cell: ``[B, n]`` requested cells (equal to ``agent_cell`` for agents that stay,
            including cancelled moves); always in the map.
        agent_grid: ``[B, cells + 1]`` agent index per cell, ``n`` where empty (read only).
        move_delta: ``[4]`` cell offset of a step in each direction.
    """
    batch, n = agent_cell.shape
    moving = target_cell != agent_cell
    if eager_shortcuts(agent_cell) and not bool(moving.any()):
        return MoveResolution(moves=moving, chain_ties=moving.clone())  # all False: nobody moves
    index = torch.arange(n, device=agent_cell.device).expand(batch, n)
    occupant = agent_grid.gather(1, target_cell).long()
    into_agent = moving & (occupant < n)
    into_empty = moving & ~into_agent
    successor = torch.where(into_agent, occupant, index)

    # 1. Pointer doubling: hops to the chain's fixed point, and the doubling levels for later.
    rounds = doubling_rounds(n)
    if rounds > 1 and agent_cell.device.type == "cpu" and not torch.compiler.is_compiling():
        # Every hop of a chain (or of a tail into a rotation) is an agent moving into an agent, so
        # the most such agents in one env bounds the hops: usually a few rounds, not log2(n). More
        # rounds change nothing (see the module docstring); compiled graphs keep the static count.
        rounds = min(rounds, doubling_rounds(int(into_agent.sum(1).max()) + 1))
    hops = into_agent.long()
    pointer = successor
    levels = [pointer]
    for _ in range(rounds):
        hops = hops + hops.gather(1, pointer)
        pointer = pointer.gather(1, pointer)
        levels.append(pointer)
    sink = pointer  # a chain end, a standing agent, or a node on a cycle of length >= 2

    # 2. Cycles of length >= 2 are exactly the non-fixed nodes in the image of `sink`.
    in_image = torch.zeros(batch, n, dtype=torch.bool, device=agent_cell.device).scatter(1, sink, True)
    on_rotation = in_image & into_agent
    sink_moves_into_agent = into_agent.gather(1, sink)
    swap = sink_moves_into_agent & (successor.gather(1, successor.gather(1, sink)) == sink)
    in_tree = into_empty.gather(1, sink)
    commits_on_cycle = sink_moves_into_agent & ~swap & on_rotation

    # 3. Deepest chain through each tree agent: max hops over agents draining through it.
    deepest = torch.where(in_tree, hops, -1)
    for level in levels[:-1]:
        deepest = deepest.scatter_reduce(1, level, deepest, reduce="amax", include_self=True)
    deepest = torch.where(in_tree, deepest, -1)

    # 4. Select, per target cell, the entering agent with the deepest chain (ties: lowest index).
    key = torch.where(in_tree, 1 + deepest * (n + 1) + (n - index), 0)
    neighbours = target_cell[..., None] - move_delta  # [B, n, 4]: cells an entrant can come from
    entrant = agent_grid.gather(1, neighbours.view(batch, -1)).view(batch, n, 4).long()
    entrant_index = entrant.clamp(max=n - 1).view(batch, -1)
    competes = (entrant < n) & (target_cell.gather(1, entrant_index).view(batch, n, 4) == target_cell[..., None])
    best_key = torch.where(competes, key.gather(1, entrant_index).view(batch, n, 4), 0).amax(-1)
    selected = in_tree & (best_key == key)
    chain_ok = selected
    for level in levels[:-1]:
        chain_ok = chain_ok & chain_ok.gather(1, level)

    moves = moving & (chain_ok | commits_on_cycle)
    best_deepest = (best_key - 1) // (n + 1)
    ahead_commits = into_empty | chain_ok.gather(1, successor)
    chain_ties = in_tree & ~selected & (deepest == best_deepest) & ahead_commits
    return MoveResolution(moves=moves, chain_ties=chain_ties)
