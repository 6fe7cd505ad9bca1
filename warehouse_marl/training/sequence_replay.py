"""Sequence replay for recurrent agents: fixed-length windows of consecutive steps.

Collected batches ``[num_envs, T]`` are written time-major into a preallocated TensorDict
``[capacity_steps, num_envs]`` (a ring buffer along time): each environment's steps stay
contiguous across batches. :class:`SequenceReplay` samples windows of ``seq_len`` consecutive
steps of one environment anywhere in that stream. Windows cross episode boundaries (``is_init``
marks each episode start, and the networks reset there) but never the ring buffer's write
cursor, where the newest and oldest steps meet.

TorchRL's ``SliceSampler`` splits the storage at trajectory ends and samples within one
trajectory; sampling across episode starts, with ``seq_len`` independent of the collection
length, is why this sampler is written here.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase


class SequenceReplay:
    """A ring buffer of per-environment step streams, sampled as ``[n_sequences, seq_len]``.

    Args:
        capacity_steps: steps kept per environment (the buffer holds ``capacity_steps * num_envs``
            transitions).
        num_envs: environments in each collected batch.
        compact: flattens a ``[num_envs, T]`` batch into ``[num_envs * T]`` transitions to store (a
            :class:`~warehouse_marl.training.replay.Compactor`: compact observations, no statistics).
    """

    def __init__(self, capacity_steps: int, num_envs: int, compact: Callable[[TensorDictBase], TensorDictBase],
                 generator: torch.Generator | None = None):
        self.capacity = capacity_steps
        self.num_envs = num_envs
        self.compact = compact
        self.data: TensorDictBase | None = None  # allocated on the first write
        self.cursor = 0  # next time row to write
        self.filled = 0  # time rows holding data
        self.generator = generator

    def __len__(self) -> int:
        return self.filled * self.num_envs

    def extend(self, batch: TensorDictBase) -> None:
        """Append a collected ``[num_envs, T]`` batch (T consecutive steps of every environment)."""
        num_envs, length = batch.shape
        if num_envs != self.num_envs:
            raise ValueError(f"expected batches of {self.num_envs} environments, got {num_envs}")
        if length > self.capacity:
            raise ValueError(f"a batch of {length} steps does not fit a buffer of {self.capacity} steps")
        data = self.compact(batch).reshape(num_envs, length).transpose(0, 1)
        rows = (torch.arange(length) + self.cursor) % self.capacity
        if self.data is None:
            self.data = data[0].expand(self.capacity, num_envs).clone()
        self.data[rows] = data
        self.cursor = int((self.cursor + length) % self.capacity)
        self.filled = min(self.filled + length, self.capacity)

    def sample(self, n_sequences: int, seq_len: int) -> TensorDictBase:
        """``n_sequences`` windows of ``seq_len`` consecutive steps, ``[n_sequences, seq_len]``."""
        if seq_len > self.filled:
            raise ValueError(f"cannot sample {seq_len}-step windows from {self.filled} stored steps")
        # Logical time 0 is the oldest stored row; a window starts at most filled - seq_len.
        oldest = self.cursor if self.filled == self.capacity else 0
        start = torch.randint(0, self.filled - seq_len + 1, (n_sequences,), generator=self.generator)
        env = torch.randint(0, self.num_envs, (n_sequences,), generator=self.generator)
        rows = (oldest + start[:, None] + torch.arange(seq_len)) % self.capacity  # [N, L]
        return self.data[rows, env[:, None].expand(-1, seq_len)]
