"""What an algorithm hands to the shared training loop, and the registry of algorithms.

An algorithm is a *builder*: a function ``build(env_info, algo_cfg, model_cfg) -> AlgorithmParts``
that assembles TorchRL pieces (policy modules, a loss module, exploration, target updaters). The
loop in :mod:`warehouse_marl.training` owns everything else: collection, storage, optimisation,
logging, evaluation and checkpoints. Adding an algorithm means writing one builder and
decorating it with :func:`register`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Composite
from torchrl.objectives import LossModule

from warehouse_marl.envs import RwareEnv


@dataclass(frozen=True)
class EnvInfo:
    """The facts about the environment that networks are sized from."""

    n_agents: int
    n_actions: int
    obs_shape: tuple[int, ...]  # one agent's observation
    state_shape: tuple[int, ...] | None  # the global "state" grid, if the env emits it
    action_mask: bool
    device: torch.device

    @classmethod
    def from_env(cls, env: RwareEnv) -> EnvInfo:
        obs_spec = env.observation_spec["agents", "observation"]
        if isinstance(obs_spec, Composite):
            raise ValueError("training needs tensor observations: use observation_type 'flattened' or 'image' "
                             f"(got {env.config.observation_type.name.lower()})")
        state_shape = tuple(env.observation_spec["state"].shape[1:]) if env.include_state else None
        return cls(n_agents=env.n_agents, n_actions=5, obs_shape=tuple(obs_spec.shape[2:]), state_shape=state_shape,
                   action_mask=env.emit_action_mask, device=env.device)


@dataclass
class AlgorithmParts:
    """Everything the training loop needs from one algorithm.

    Attributes:
        loss: the TorchRL loss module; its parameters are optimised by the loop.
        collection_policy: the exploring policy the collector runs (writes ``("agents", "action")``).
        greedy_policy: the policy evaluated greedily (deterministic exploration type).
        off_policy: True to store transitions in a replay buffer and sample them; False to learn
            from each collected batch (with advantages from ``loss.value_estimator``) and discard it.
        loss_terms: the entries of the loss output that are summed and minimised.
        prepare: maps a collected batch ``[num_envs, T]`` to what the loss expects (e.g. adds a team
            reward); applied before storing (off-policy) or learning (on-policy).
        target_updater: a TorchRL ``SoftUpdate`` / ``HardUpdate``, stepped after every update.
        exploration: a module with ``step(frames)`` (e.g. ``EGreedyModule``), stepped per batch.
        extra_metrics: called after each batch for algorithm-specific scalars (epsilon, alpha, ...).
        sequence_replay: ``(seq_len, sequences_per_update)`` for recurrent agents, which learn from
            replayed sequences instead of single transitions.
        env_transforms: makes the TorchRL transforms every env the policy runs in needs (e.g.
            ``InitTracker`` and a hidden-state primer for recurrent agents); fresh ones per env, since
            a transform adapts its specs to its env's batch size.
    """

    loss: LossModule
    collection_policy: TensorDictModuleBase
    greedy_policy: TensorDictModuleBase
    off_policy: bool
    loss_terms: tuple[str, ...]
    prepare: Callable[[TensorDictBase], TensorDictBase] = lambda batch: batch
    target_updater: Any = None
    exploration: Any = None
    extra_metrics: Callable[[], dict[str, float]] = field(default=lambda: {})
    sequence_replay: tuple[int, int] | None = None
    env_transforms: Callable[[], list] = field(default=lambda: [])


Builder = Callable[[EnvInfo, Any, Any], AlgorithmParts]
ALGORITHMS: dict[str, Builder] = {}
NEEDS_STATE: set[str] = set()


def register(name: str, needs_state: bool = False) -> Callable[[Builder], Builder]:
    """Register a builder under ``name`` (used by ``algo=<name>`` in the Hydra config)."""

    def decorator(builder: Builder) -> Builder:
        ALGORITHMS[name] = builder
        if needs_state:
            NEEDS_STATE.add(name)
        return builder

    return decorator


def build_algorithm(name: str, env_info: EnvInfo, algo_cfg: Any, model_cfg: Any) -> AlgorithmParts:
    if name not in ALGORITHMS:
        raise ValueError(f"Unknown algorithm {name!r}; valid choices: {sorted(ALGORITHMS)}")
    if name in NEEDS_STATE and env_info.state_shape is None:
        raise ValueError(f"{name} needs the global 'state' (set env.include_state=true)")
    return ALGORITHMS[name](env_info, algo_cfg, model_cfg)


def team_reward(batch: TensorDictBase) -> TensorDictBase:
    """Adds the team reward ``("next", "reward")`` = sum of the agents' rewards, ``[*B, 1]``."""
    batch.set(("next", "reward"), batch.get(("next", "agents", "reward")).sum(-2))
    return batch


def per_agent_done(batch: TensorDictBase) -> TensorDictBase:
    """Copies the root ``done``/``terminated`` to every agent, ``[*B, n, 1]`` (for per-agent TD targets)."""
    n = batch.get(("next", "agents", "reward")).shape[-2]
    for key in ("done", "terminated"):
        value = batch.get(("next", key))
        batch.set(("next", "agents", key), value.unsqueeze(-2).expand(*value.shape[:-1], n, 1))
    return batch
