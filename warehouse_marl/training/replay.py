"""Replay storage for off-policy algorithms, with compact observations.

RWARE's FLATTENED and IMAGE features are small non-negative integers (flags, one-hots,
coordinates) and the global state is already uint8, so transitions are stored with uint8
observations — 4x less memory than float32, read back exactly. Networks cast to float on input.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer

OBSERVATION_KEYS = (("agents", "observation"), ("next", "agents", "observation"))
DROPPED_KEYS = ("stats", ("next", "stats"), "collector", ("agents", "logits"), ("agents", "action_value"),
                ("agents", "chosen_action_value"), ("next", "agents", "episode_reward"))


def compact_dtype(max_coordinate: int, normalised: bool) -> torch.dtype:
    """uint8 when every observation value is an integer in 0..255, else float32."""
    return torch.uint8 if not normalised and max_coordinate <= 255 else torch.float32


def compact_transitions(batch: TensorDictBase, dtype: torch.dtype) -> TensorDictBase:
    """``[num_envs, T]`` collected data -> ``[num_envs * T]`` transitions to store."""
    flat = batch.reshape(-1).exclude(*DROPPED_KEYS)
    if dtype != torch.float32:
        for key in OBSERVATION_KEYS:
            if key in flat.keys(include_nested=True):
                flat.set(key, flat.get(key).to(dtype))
    return flat


def make_replay_buffer(capacity: int, batch_size: int, device: torch.device | str = "cpu") -> TensorDictReplayBuffer:
    """A uniform replay buffer of ``capacity`` transitions, preallocated lazily on first write."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(capacity, device=device), sampler=RandomSampler(),
                                  batch_size=batch_size, prefetch=0)
