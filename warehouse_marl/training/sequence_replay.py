"""Sequence replay for recurrent agents: fixed-length windows of consecutive steps.

Collected batches ``[num_envs, T]`` are written time-major into a preallocated TensorDict
``[capacity_steps, num_envs]`` (a ring buffer along time): each environment's steps stay
contiguous across batches. :class:`SequenceReplay` samples windows of ``seq_len`` consecutive
steps of one environment anywhere in that stream. Windows cross episode boundaries (``is_init``
marks each episode start, and the networks reset there) but never the ring buffer's write
cursor, where the newest and oldest steps meet.

With ``aligned=True`` windows start only at an episode start or a multiple of ``seq_len`` steps
after one: they tile every episode, as EPyMARL's whole-episode batches do when ``seq_len`` is the
episode length. With fixed-length episodes that are a multiple of ``seq_len`` (RWARE's time
limit) no window then holds an episode start after its first step, so the GRU runs over exactly
``n_sequences`` rows instead of one padded row per episode segment: measured 1.6x less GRU time
per update on the paper's 100-step episodes with 100-step windows (benchmarks/README.md).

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
        aligned: sample windows that start at an episode start or ``k * seq_len`` steps after one
            (batches must then carry ``"is_init"`` ``[num_envs, T, 1]``); False: anywhere.
    """

    def __init__(self, capacity_steps: int, num_envs: int, compact: Callable[[TensorDictBase], TensorDictBase],
                 generator: torch.Generator | None = None, aligned: bool = False):
        self.capacity = capacity_steps
        self.num_envs = num_envs
        self.compact = compact
        self.data: TensorDictBase | None = None  # allocated on the first write
        self.cursor = 0  # next time row to write
        self.filled = 0  # time rows holding data
        self.generator = generator
        self.aligned = aligned
        # aligned: steps since its episode's start of every stored step, and of each env's newest step
        self.episode_step = torch.zeros(capacity_steps, num_envs, dtype=torch.long) if aligned else None
        self._newest_episode_step = torch.full((num_envs,), -1, dtype=torch.long)
        self._starts: tuple[int, torch.Tensor] | None = None  # (seq_len, [M, 2] logical start, env) cache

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
        if self.aligned:
            self.episode_step[rows] = self._episode_steps(batch.get("is_init").reshape(num_envs, length)).T
            self._starts = None
        self.cursor = int((self.cursor + length) % self.capacity)
        self.filled = min(self.filled + length, self.capacity)

    def _episode_steps(self, is_init: torch.Tensor) -> torch.Tensor:
        """``[num_envs, T]`` steps since the episode start of each new step, continuing the stream."""
        time = torch.arange(is_init.shape[1]).expand_as(is_init)
        last_start = torch.where(is_init.cpu(), time, -1).cummax(dim=1).values
        steps = torch.where(last_start >= 0, time - last_start, self._newest_episode_step[:, None] + 1 + time)
        self._newest_episode_step = steps[:, -1].clone()
        return steps

    def _aligned_starts(self, seq_len: int, oldest: int) -> torch.Tensor:
        """``[M, 2]`` (logical start, env) of every window that starts an episode's tile of ``seq_len``."""
        if self._starts is None or self._starts[0] != seq_len:
            logical = torch.arange(self.filled - seq_len + 1)
            steps = self.episode_step[(oldest + logical) % self.capacity]  # [starts, num_envs]
            self._starts = (seq_len, (steps % seq_len == 0).nonzero())
        return self._starts[1]

    def sample(self, n_sequences: int, seq_len: int) -> TensorDictBase:
        """``n_sequences`` windows of ``seq_len`` consecutive steps, ``[n_sequences, seq_len]``
        (uniform over the allowed start positions and environments)."""
        if seq_len > self.filled:
            raise ValueError(f"cannot sample {seq_len}-step windows from {self.filled} stored steps")
        # Logical time 0 is the oldest stored row; a window starts at most filled - seq_len.
        oldest = self.cursor if self.filled == self.capacity else 0
        starts = self._aligned_starts(seq_len, oldest) if self.aligned else None
        if starts is not None and len(starts):
            start, env = starts[torch.randint(0, len(starts), (n_sequences,), generator=self.generator)].unbind(-1)
        else:  # anywhere (also while no stored window starts a tile, e.g. an episode longer than the buffer)
            start = torch.randint(0, self.filled - seq_len + 1, (n_sequences,), generator=self.generator)
            env = torch.randint(0, self.num_envs, (n_sequences,), generator=self.generator)
        rows = (oldest + start[:, None] + torch.arange(seq_len)) % self.capacity  # [N, L]
        return self.data[rows, env[:, None].expand(-1, seq_len)]
