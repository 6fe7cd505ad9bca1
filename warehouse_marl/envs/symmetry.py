"""Symmetries of an environment, used to augment replayed transitions.

If rotating or mirroring the whole world maps every transition of an environment onto another
equally likely transition (same reward, same done flags), a replayed transition can be
transformed before an update: the learner sees up to eight times as many distinct situations from
the same collected data. MPE's planar tasks are such worlds: no walls, rotation-invariant physics
(speed limits and contact forces depend on distances only), agents and landmarks placed uniformly
in a square, rewards of distances and collisions, and observations made only of 2-D vectors
(velocity, position, relative positions, silent 2-D communication). RWARE is not (its shelves,
goals and headings fix the grid's orientation).

:class:`PlanarSymmetry` holds the eight symmetries of the square (the dihedral group D4) as 2 x 2
integer matrices and, for discrete actions that each push along one axis direction, the action
permutation each of them induces. ``apply(batch, element)`` transforms the vector entries of a
TensorDict (each value pair ``(x, y)`` of their last dimension is one vector) and permutes the
action indices (and action masks); :meth:`PlanarSymmetry.augment` draws one element per transition.
Network inputs that are not vectors would be silently corrupted by this, so a family offers a
symmetry only for tasks whose observations are vectors throughout (``EnvFamily.symmetry``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key


def square_symmetries() -> torch.Tensor:
    """The eight symmetries of the square as ``[8, 2, 2]`` int64 matrices: four rotations by
    0, 90, 180, 270 degrees (counter-clockwise), then each of them after the mirror ``y -> -y``."""
    quarter_turn = torch.tensor([[0, -1], [1, 0]])
    rotations = [torch.linalg.matrix_power(quarter_turn, k) for k in range(4)]
    mirror = torch.tensor([[1, 0], [0, -1]])
    return torch.stack(rotations + [rotation @ mirror for rotation in rotations])


def action_permutations(matrices: torch.Tensor, directions: Sequence[tuple[int, int]]) -> torch.Tensor:
    """``[G, A]`` int64: entry ``[g, a]`` is the action whose direction is ``matrices[g] @ directions[a]``.

    Raises ValueError when some transformed direction is no action's (the actions are then not
    closed under the group, and the symmetry does not hold for them).
    """
    table = torch.tensor(directions, dtype=torch.int64)  # [A, 2]
    if table.ndim != 2 or table.shape[1] != 2:
        raise ValueError(f"action directions must be (x, y) pairs, got {directions!r}")
    moved = torch.einsum("gij,aj->gai", matrices, table)  # [G, A, 2]
    matches = (moved.unsqueeze(2) == table.view(1, 1, -1, 2)).all(-1)  # [G, A, A]
    if not bool((matches.sum(-1) == 1).all()):
        raise ValueError(f"the action directions {directions!r} are not closed under the symmetries of the square "
                         f"(each must map onto exactly one action's direction)")
    return matches.int().argmax(-1)


class PlanarSymmetry:
    """The symmetries of the square acting on a TensorDict of transitions.

    Args:
        vector_keys: entries whose last dimension is a sequence of 2-D vectors ``(x0, y0, x1, y1, ...)``
            (observations, a state made of observations). Their ``("next", ...)`` copies are
            transformed as well; absent keys are skipped.
        action_key: the discrete action indices ``[*B, n]`` (int64), permuted.
        action_directions: the push direction of each action index, e.g. MPE's
            ``[(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]`` (no-op, left, right, down, up).
        action_mask_key: boolean masks ``[*B, n, A]`` permuted with the actions (and their ``"next"``
            copies), when present.

    Attributes:
        matrices: ``[8, 2, 2]`` (:func:`square_symmetries`).
        permutations: ``[8, A]``: action ``a`` becomes ``permutations[g, a]`` under element ``g``.
    """

    def __init__(self, vector_keys: Sequence[NestedKey], action_key: NestedKey,
                 action_directions: Sequence[tuple[int, int]], action_mask_key: NestedKey | None = None):
        self.vector_keys = tuple(vector_keys)
        self.action_key = action_key
        self.action_mask_key = action_mask_key
        self.matrices = square_symmetries()
        self.permutations = action_permutations(self.matrices, action_directions)
        # mask'[..., permutations[g, a]] = mask[..., a], i.e. mask' = mask[..., inverse[g]]
        self.inverse_permutations = torch.argsort(self.permutations, dim=-1)

    @property
    def size(self) -> int:
        return self.matrices.shape[0]

    def apply(self, batch: TensorDictBase, element: torch.Tensor) -> TensorDictBase:
        """A copy of ``batch`` with row ``i`` transformed by group element ``element[i]``.

        ``element`` is ``[batch.shape[0]]`` int64 in ``0 .. 7``; one element per leading row (a
        transition, or a whole sequence of a recurrent batch), broadcast over the other dimensions.
        """
        rows = batch.shape[0]
        if element.shape != (rows,):
            raise ValueError(f"one group element per row expected: shape ({rows},), got {tuple(element.shape)}")
        out = batch.clone(False)  # shallow: the entries transformed below are replaced, not written into
        present = set(batch.keys(include_nested=True, leaves_only=True))
        for key in self.vector_keys:
            for name in (key, unravel_key(("next", key))):
                if name in present:
                    out.set(name, self._rotate(batch.get(name), element))
        if self.action_key in present:
            actions = batch.get(self.action_key)
            table = self.permutations.to(actions.device)[element.to(actions.device)]  # [rows, A]
            flat = actions.reshape(rows, -1)
            out.set(self.action_key, torch.gather(table, 1, flat).reshape(actions.shape))
        if self.action_mask_key is not None:
            for name in (self.action_mask_key, unravel_key(("next", self.action_mask_key))):
                if name in present:
                    out.set(name, self._permute_last(batch.get(name), element))
        return out

    def augment(self, batch: TensorDictBase, generator: torch.Generator | None = None) -> TensorDictBase:
        """``batch`` with every row transformed by a uniformly drawn group element."""
        element = torch.randint(self.size, (batch.shape[0],), generator=generator)
        return self.apply(batch, element)

    def _rotate(self, values: torch.Tensor, element: torch.Tensor) -> torch.Tensor:
        if values.shape[-1] % 2:
            raise ValueError(f"a vector entry needs an even last dimension (x, y pairs), got shape {tuple(values.shape)}")
        rows = values.shape[0]
        matrices = self.matrices.to(device=values.device, dtype=values.dtype)[element.to(values.device)]
        pairs = values.reshape(rows, -1, 2)
        return torch.einsum("rij,rmj->rmi", matrices, pairs).reshape(values.shape)

    def _permute_last(self, mask: torch.Tensor, element: torch.Tensor) -> torch.Tensor:
        rows, actions = mask.shape[0], mask.shape[-1]
        index = self.inverse_permutations.to(mask.device)[element.to(mask.device)]  # [rows, A]
        flat = mask.reshape(rows, -1, actions)
        return torch.gather(flat, 2, index.unsqueeze(1).expand_as(flat)).reshape(mask.shape)
