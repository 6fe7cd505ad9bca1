"""What an algorithm hands to the shared training loop, and the registry of algorithms.

An algorithm is a *builder*: a function ``build(env_info, algo_cfg, model_cfg) -> AlgorithmParts``
that assembles TorchRL pieces (policy modules, a loss module, exploration, target updaters). The
loop in :mod:`warehouse_marl.training` owns everything else: collection, storage, optimisation,
logging, evaluation and checkpoints. Adding an algorithm means one module in this package (imported
automatically) whose builder is decorated with :func:`register`, naming its settings class and
traits, plus one ``conf/algo/<name>.yaml`` extending the schema ``<name>_schema``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.objectives import LossModule

from warehouse_marl.envs.spec_info import EnvInfo


@dataclass
class AlgorithmParts:
    """Everything the training loop needs from one algorithm.

    Attributes:
        loss: the TorchRL loss module; its parameters are optimised by the loop. None for a policy
            that does not learn (``algo=random``): the loop collects, logs and evaluates, and skips updates.
        collection_policy: the exploring policy the collector runs (writes ``("agents", "action")``).
        greedy_policy: the policy evaluated greedily (deterministic exploration type).
        off_policy: True to store transitions in a replay buffer and sample them; False to learn
            from each collected batch (with advantages from ``loss.value_estimator``) and discard it.
        loss_terms: the entries of the loss output that are summed and minimised.
        prepare: maps a collected batch ``[num_envs, T]`` to what the loss expects (e.g. adds a team
            reward); applied before storing (off-policy) or learning (on-policy).
        target_updater: a TorchRL ``SoftUpdate`` / ``HardUpdate``, stepped after every update.
        exploration: a module with ``set_frames(frames)`` (e.g. ``FrameEGreedy``): the loop gives it
            the run's frame count after every batch and after a resume.
        extra_metrics: called after each batch for algorithm-specific scalars (epsilon, alpha, ...).
        sequence_replay: ``(seq_len, sequences_per_update)`` for recurrent agents, which learn from
            replayed sequences instead of single transitions.
        env_transforms: makes the TorchRL transforms every env the policy runs in needs (e.g.
            ``InitTracker`` and a hidden-state primer for recurrent agents); fresh ones per env, since
            a transform adapts its specs to its env's batch size.
        unread_keys: entries of a collected batch the loss never reads; the replay does not store them.
        after_advantages: on-policy only: called with the whole collected batch once the loss's value
            estimator has written advantages and value targets, before the epochs (may rescale the
            advantages in place, or update a running normaliser).
        stochastic_policy: the greedy policy is the mode of a distribution (PPO, SAC actors): the loop
            also evaluates it with sampled actions (``eval_sampled/…``), since a deterministic
            policy can deadlock where the sampled one it was trained as does not.
    """

    loss: LossModule | None
    collection_policy: TensorDictModuleBase
    greedy_policy: TensorDictModuleBase
    off_policy: bool
    loss_terms: tuple[str, ...]
    prepare: Prepare = lambda batch: batch
    target_updater: Any = None
    exploration: Any = None
    extra_metrics: Callable[[], dict[str, float]] = field(default=lambda: {})
    sequence_replay: tuple[int, int] | None = None
    env_transforms: Callable[[], list] = field(default=lambda: [])
    unread_keys: tuple = ()
    stochastic_policy: bool = False
    after_advantages: Callable[[TensorDictBase], None] | None = None


def linear_schedule(frames: int, start: float, end: float, anneal_frames: int) -> float:
    """A coefficient after ``frames`` collected frames: linear from ``start`` (frame 0) to ``end``
    (frame ``anneal_frames``), then ``end``; ``anneal_frames <= 0`` means ``end`` from the start.
    Computed in float64 from the frame count alone, so a resumed run has its frame count's value."""
    if anneal_frames <= 0 or frames >= anneal_frames:
        return end
    return start + (end - start) * frames / anneal_frames


Builder = Callable[[EnvInfo, Any, Any], AlgorithmParts]
Prepare = Callable[[TensorDictBase], TensorDictBase]

class Choice(StrEnum):
    """A setting's valid values, each member's name equal to its value (OmegaConf reads YAML values by
    name). A member is a ``str``: it compares, hashes and formats as its value."""


class Reward(Choice):
    """``algo.reward``: what the agents are trained on, the env family's team reward or each agent's own."""

    individual = "individual"
    team = "team"


REWARDS = tuple(reward.value for reward in Reward)


@dataclass(frozen=True)
class Algorithm:
    """One registered algorithm: what ``algo=<name>`` builds, and what the rest of the code asks about it.

    Attributes:
        name: the name ``algo.name`` (and ``conf/algo/<name>.yaml``) gives it.
        settings_class: its settings dataclass (an :class:`~warehouse_marl.algorithms.settings.AlgoSettings`);
            the Hydra app stores it as the schema ``<name>_schema`` of the ``algo`` group.
        build: ``build(env_info, settings, model_settings) -> AlgorithmParts``.
        needs_state: True when every configuration reads the env's global ``"state"``, or a predicate of
            the settings for an algorithm that reads it only in some (MASAC's local critics read none).
        without_state: with a predicate, the override that runs it without a state, e.g. ``algo.critic=local``.
        rewards: the ``algo.reward`` values it can learn from, its default first.
        rewards_reason: why it allows only these (for the error message), when it does not allow all.
        recurrent: whether it has recurrent agents (``model=gru``); otherwise it needs ``model=mlp``.
    """

    name: str
    settings_class: type
    build: Builder
    needs_state: bool | Callable[[Any], bool] = False
    without_state: str = ""
    rewards: tuple[str, ...] = REWARDS
    rewards_reason: str = ""
    recurrent: bool = False

    def reads_state(self, settings: Any) -> bool:
        """Whether this algorithm with ``settings`` reads the global ``"state"``."""
        return bool(self.needs_state(settings)) if callable(self.needs_state) else bool(self.needs_state)


ALGORITHMS: dict[str, Algorithm] = {}


def register(name: str, settings_class: type, *, needs_state: bool | Callable[[Any], bool] = False,
             without_state: str = "", rewards: tuple[str, ...] = REWARDS, rewards_reason: str = "",
             recurrent: bool = False) -> Callable[[Builder], Builder]:
    """Register the decorated builder as algorithm ``name`` (``algo=<name>``); see :class:`Algorithm`.

    This is the only place an algorithm is named: settings validation, the Hydra schemas, checkpoint
    loading and the trainer all read :data:`ALGORITHMS`. Raises ValueError for a name registered twice
    or an unknown reward.
    """
    unknown = set(rewards) - set(REWARDS)
    if not rewards or unknown:
        raise ValueError(f"rewards of {name!r} must be a non-empty subset of {list(REWARDS)}, got {rewards}")

    def decorator(builder: Builder) -> Builder:
        known = ALGORITHMS.get(name)
        if known and (known.build.__module__, known.build.__qualname__) != (builder.__module__, builder.__qualname__):
            raise ValueError(f"algorithm {name!r} is registered twice ({ALGORITHMS[name].build.__module__} and "
                             f"{builder.__module__})")
        ALGORITHMS[name] = Algorithm(name, settings_class, builder, needs_state, without_state, tuple(rewards),
                                     rewards_reason, recurrent)
        return builder

    return decorator


def get_algorithm(name: str) -> Algorithm:
    """The registered algorithm ``name``; a ValueError lists the valid names."""
    if name not in ALGORITHMS:
        raise ValueError(f"Unknown algorithm {name!r}; valid choices: {sorted(ALGORITHMS)}")
    return ALGORITHMS[name]


def needs_state(name: str, algo_cfg: Any) -> bool:
    """Whether algorithm ``name`` with settings ``algo_cfg`` reads the global ``"state"``."""
    return get_algorithm(name).reads_state(algo_cfg)


def default_reward(name: str) -> str:
    """The ``algo.reward`` algorithm ``name`` learns from unless told otherwise (the first it allows)."""
    return get_algorithm(name).rewards[0]


def check_reward(name: str, reward: str) -> None:
    """Raise a ValueError naming the choices unless ``reward`` is valid for algorithm ``name``."""
    reward = str(reward)  # a settings Choice member formats as its value
    if reward not in REWARDS:
        raise ValueError(f"algo.reward={reward!r} is not valid; valid choices: {sorted(REWARDS)}")
    algorithm = get_algorithm(name)
    if reward not in algorithm.rewards:
        others = sorted(other.name for other in ALGORITHMS.values() if reward in other.rewards)
        allowed = " or ".join(f"algo.reward={choice}" for choice in algorithm.rewards)
        reason = algorithm.rewards_reason or f"it learns from {' and '.join(algorithm.rewards)} rewards only"
        raise ValueError(f"algo.reward={reward!r} is not possible for {name}: {reason}, so it needs {allowed} "
                         f"({', '.join(others)} learn from {reward} rewards)")


def check_model(name: str, model_name: str) -> None:
    """Raise a ValueError unless algorithm ``name`` supports ``model=<model_name>`` (``gru``: recurrent agents)."""
    if model_name == "gru" and not get_algorithm(name).recurrent:
        recurrent = sorted(algorithm.name for algorithm in ALGORITHMS.values() if algorithm.recurrent)
        raise ValueError(f"model=gru is supported by {', '.join(recurrent)}; {name} uses model=mlp")


def build_algorithm(name: str, env_info: EnvInfo, algo_cfg: Any, model_cfg: Any) -> AlgorithmParts:
    """The :class:`AlgorithmParts` of the registered algorithm ``name`` for an env described by ``env_info``.

    ``algo_cfg`` / ``model_cfg`` are the algorithm's settings (its ``settings_class``) and a
    ``ModelSettings``. Raises ValueError for an unknown name (listing the valid ones), a reward the
    algorithm cannot learn from, or a centralised algorithm on an env without a ``"state"``.
    """
    algorithm = get_algorithm(name)
    check_reward(name, algo_cfg.reward)
    if algorithm.reads_state(algo_cfg) and env_info.state_shape is None:
        hint = f", or {algorithm.without_state}" if algorithm.without_state else ""
        state_free = sorted(other.name for other in ALGORITHMS.values() if other.needs_state is False)
        raise ValueError(f"{name} needs a global 'state', and this environment has none: set env.state=concat to "
                         f"give it the agents' observations concatenated (EPyMARL's state){hint}, or use an "
                         f"algorithm without a centralised part ({state_free})")
    return algorithm.build(env_info, algo_cfg, model_cfg)


def team_reward_step(env: EnvInfo) -> Callable[[TensorDictBase], TensorDictBase]:
    """A ``prepare`` step adding the team reward ``("next", "reward")`` ``[*B, 1]`` (the env family's
    reduction of the agents' rewards: their sum, or one copy of a shared reward)."""
    reward_key = ("next",) + env.keys.reward

    def add_team_reward(batch: TensorDictBase) -> TensorDictBase:
        batch.set(("next", "reward"), env.team_reward(batch.get(reward_key)))
        return batch

    return add_team_reward


def per_agent_done_step(env: EnvInfo) -> Callable[[TensorDictBase], TensorDictBase]:
    """A ``prepare`` step giving every agent ``(group, "done" | "terminated")`` ``[*B, n, 1]``.

    Envs with per-agent flags keep their own; otherwise the root flags are copied to every agent
    (for per-agent TD targets).
    """
    if env.per_agent_done:
        return lambda batch: batch
    keys = env.keys

    def copy_root_done(batch: TensorDictBase) -> TensorDictBase:
        for name, key in (("done", keys.done), ("terminated", keys.terminated)):
            value = batch.get(("next", name))
            batch.set(("next",) + key, value.unsqueeze(-2).expand(*value.shape[:-1], env.n_agents, 1))
        return batch

    return copy_root_done


def broadcast_team_reward_step(env: EnvInfo) -> Prepare:
    """A ``prepare`` step replacing every agent's ``("next", group, "reward")`` ``[*B, n, 1]`` by the
    team reward (``env.team_reward`` of the agents' rewards, ``[*B, 1]``), copied to each agent."""
    reward_key = ("next",) + env.keys.reward

    def broadcast(batch: TensorDictBase) -> TensorDictBase:
        team = env.team_reward(batch.get(reward_key))  # [*B, 1]
        # clone: in a stride-0 view, an in-place write to one agent's reward would change them all
        batch.set(reward_key, team.unsqueeze(-2).expand(*team.shape[:-1], env.n_agents, 1).clone())
        return batch

    return broadcast


def reward_step(env: EnvInfo, reward: str, per_agent: bool = True) -> Prepare:
    """The ``prepare`` step that puts ``algo.reward`` where the loss reads it.

    * ``per_agent=False`` (a mixer regressing one team value: qmix, vdn; ``team`` only): the team
      reward ``("next", "reward")`` ``[*B, 1]`` is added.
    * ``per_agent=True`` (iql, ippo, mappo, masac read ``("next", group, "reward")`` ``[*B, n, 1]``):
      ``individual`` keeps the env's per-agent rewards, ``team`` gives every agent the team reward.
    """
    reward = str(reward)
    if reward not in REWARDS:
        raise ValueError(f"algo.reward={reward!r} is not valid; valid choices: {sorted(REWARDS)}")
    if not per_agent:
        if reward != "team":
            raise ValueError(f"algo.reward={reward!r}: a team value is regressed onto the team reward only")
        return team_reward_step(env)
    return broadcast_team_reward_step(env) if reward == "team" else (lambda batch: batch)


def chain(*steps: Prepare) -> Prepare:
    """One ``prepare`` step running ``steps`` in order."""

    def prepare(batch: TensorDictBase) -> TensorDictBase:
        for step in steps:
            batch = step(batch)
        return batch

    return prepare


# Where an n-step transition records how many steps its ("next", ...) entries lie ahead (TorchRL's
# TD(0) estimator raises its gamma to this power).
STEPS_TO_NEXT = "steps_to_next_obs"


def n_step_return_step(env: EnvInfo, n_steps: int, gamma: float, reward_key: tuple | str,
                       loss: LossModule) -> Prepare:
    """A ``prepare`` step turning transitions into ``n_steps``-step ones (TorchRL's ``MultiStepTransform``).

    Each stored transition ``t`` then holds the discounted sum of the rewards ``r_t … r_{t+k-1}``
    at ``("next",) + reward_key``, the observations, state and done flags of step ``t+k-1`` under
    ``"next"``, and ``k`` (``n_steps``, or fewer where the episode ends first) at
    ``STEPS_TO_NEXT``, so the loss's TD(0) target becomes ``Σ γ^i r_{t+i} + γ^k (1 - terminated)
    V(s_{t+k})``. The done flags are gathered too (``done_keys=[]``): a window that ends in a
    termination does not bootstrap, one that ends in a truncation does.

    The transform keeps the last ``n_steps`` steps of every env between batches, so a batch is
    stored ``n_steps`` steps late (the first one shorter); that memory is not checkpointed, so a
    resumed run loses the ``n_steps`` steps that straddle the interruption. ``n_steps == 1`` is the
    identity. For per-agent rewards ``[*B, n, 1]``, ``k`` is also written per agent at
    ``(group, STEPS_TO_NEXT)`` and ``loss``'s value estimator told to read it there.
    """
    if n_steps == 1:
        return lambda batch: batch
    from torchrl.envs.transforms import MultiStepTransform

    reward_key = (reward_key,) if isinstance(reward_key, str) else tuple(reward_key)
    per_agent = reward_key == tuple(env.keys.reward)
    steps_key = tuple(env.keys.group) + (STEPS_TO_NEXT,) if per_agent else STEPS_TO_NEXT
    loss.value_estimator.set_keys(steps_to_next_obs=steps_key)
    multi_step = MultiStepTransform(n_steps, gamma, reward_keys=[reward_key], done_key="done", done_keys=[])

    def n_step_returns(batch: TensorDictBase) -> TensorDictBase:
        out = multi_step.inv(batch)
        if out is None:  # the first batch is not longer than n_steps: everything waits for the next
            return batch[..., :0]
        # what the loss never reads (the 1-step reward, gamma^k and MultiStep's own flag)
        out = out.exclude(("next", "original_reward"), "gamma", "nonterminal")
        if per_agent:
            steps = out.get(STEPS_TO_NEXT)
            out.set(steps_key, steps.reshape(*steps.shape, 1, 1).expand(*steps.shape, env.n_agents, 1))
        return out

    return n_step_returns
