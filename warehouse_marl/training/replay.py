"""Replay storage for off-policy algorithms, with compact observations where that is lossless.

Which dtype an entry is stored in follows its spec: a float observation or state whose spec is
bounded within 0..255, from an env family that declares its observations integer-valued (RWARE's
flags, one-hots and coordinates), is stored as uint8 — 4x less memory than float32 — and every
write checks that the values survive the cast exactly; anything else keeps its dtype. Networks
cast to float on input.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import unravel_key
from torchrl.data import Bounded, LazyTensorStorage, RandomSampler, TensorDictReplayBuffer

from warehouse_marl.envs.keys import STATE, STATS
from warehouse_marl.envs.spec_info import EnvInfo


def compact_dtype(spec, integer_valued: bool) -> torch.dtype:
    """uint8 for a float spec bounded within [0, 255] when the values are known to be integers, else the spec's dtype."""
    if not spec.dtype.is_floating_point or not integer_valued or not isinstance(spec, Bounded):
        return spec.dtype
    low, high = spec.space.low, spec.space.high
    if float(low.min()) >= 0 and float(high.max()) <= 255:
        return torch.uint8
    return spec.dtype


class Compactor:
    """Turns collected ``[num_envs, T]`` batches into flat ``[num_envs * T]`` transitions to store.

    Drops what learning never reads (statistics, logits, action values) and stores observation and
    state entries (and their ``"next"`` copies) in the dtypes chosen by :func:`compact_dtype`.

    Args:
        env: the env's :class:`EnvInfo`.
        observation_spec: the env's observation spec (bounds decide the storage dtype).
        integer_valued: the env family's promise that observation values are integers; checked on
            every write (a ValueError names the key and the offending values).
        unread: further keys to drop, which the algorithm's loss never reads.
    """

    def __init__(self, env: EnvInfo, observation_spec, integer_valued: bool, unread: tuple = ()):
        keys = env.keys
        self.dtypes: dict = {}
        for key in (keys.observation, STATE):
            if key in observation_spec.keys(include_nested=True):
                dtype = compact_dtype(observation_spec[key], integer_valued)
                if dtype != observation_spec[key].dtype:
                    self.dtypes[key] = self.dtypes[unravel_key(("next", key))] = dtype
        self.dropped = (STATS, ("next", STATS), "collector", keys.logits, keys.action_value, keys.chosen_action_value,
                        ("next",) + keys.agent("episode_reward"), *unread)

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        flat = batch.reshape(-1).exclude(*self.dropped)
        present = flat.keys(include_nested=True)
        for key, dtype in self.dtypes.items():
            if key in present:
                flat.set(key, lossless_cast(flat.get(key), dtype, key))
        return flat


def lossless_cast(values: torch.Tensor, dtype: torch.dtype, key) -> torch.Tensor:
    """``values.to(dtype)``, or a ValueError when that would change a value (never a silent cast)."""
    cast = values.to(dtype)
    if not torch.equal(cast.to(values.dtype), values):
        bad = values[cast.to(values.dtype) != values][:5].tolist()
        info = torch.iinfo(dtype) if not dtype.is_floating_point else torch.finfo(dtype)
        raise ValueError(f"cannot store {key} as {dtype} without loss: values {bad} are not integers in "
                         f"{int(info.min)}..{int(info.max)}, although the environment family declares integer "
                         f"observations (fix its integer_observations() or its observation spec bounds)")
    return cast


def make_replay_buffer(capacity: int, batch_size: int, device: torch.device | str = "cpu") -> TensorDictReplayBuffer:
    """A uniform replay buffer of ``capacity`` transitions, preallocated lazily on first write."""
    return TensorDictReplayBuffer(storage=LazyTensorStorage(capacity, device=device), sampler=RandomSampler(),
                                  batch_size=batch_size, prefetch=0)
