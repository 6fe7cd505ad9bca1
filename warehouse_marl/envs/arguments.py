"""Argument checks that every environment of the package makes the same way."""

from __future__ import annotations

import torch


def positive_int(name: str, value: object) -> int:
    """``value`` if it is a positive int, else ValueError naming ``name`` (``True`` is refused too: it is an
    int to Python but never a meant count)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return value


def batch_size(num_envs: int) -> torch.Size:
    """``torch.Size([num_envs])`` for ``EnvBase.__init__`` of a natively batched env, ``num_envs`` checked."""
    return torch.Size([positive_int("num_envs", num_envs)])
