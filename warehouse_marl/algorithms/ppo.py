"""IPPO and MAPPO: clipped PPO with shared-parameter categorical actors.

* IPPO: each agent's critic sees only its own observation (``IPPOLoss``).
* MAPPO: a centralised critic reads the global ``"state"`` grid with the agent's own observation
  and id (``MAPPOLoss``).

Both use TorchRL's ``MultiAgentGAE`` (per-agent rewards, team-level done flags broadcast to the
agents: a truncated step bootstraps from its next observation's value, a terminated one does not)
and, with an action mask, a ``MaskedCategorical`` actor. ``algo.reward=team`` trains every agent on
the team reward. ``algo.advantage_scaling`` chooses how advantages are scaled before the clipped
objective (:func:`advantage_scaler`, :func:`make_advantage_norm`; default ``batch``), and
``algo.entropy_coef_end`` with ``algo.entropy_anneal_frames`` anneals the entropy bonus linearly
(:class:`EntropySchedule`).
"""

from __future__ import annotations

from collections.abc import Callable

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch.distributions import Categorical
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MaskedCategorical, ProbabilisticActor
from torchrl.modules.value_norm import PercentileValueNorm, RunningValueNorm, ValueNorm
from torchrl.objectives import ValueEstimators
from torchrl.objectives.multiagent import IPPOLoss, MAPPOLoss

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, linear_schedule, register, reward_step
from warehouse_marl.envs.keys import STATE
from warehouse_marl.modules import CentralisedAgentNetwork, make_agent_network


def make_categorical_actor(env: EnvInfo, model, masked_neg_inf: float | None = None) -> ProbabilisticActor:
    """Shared-parameter actor: observation -> logits -> (masked) categorical action + log-prob.

    ``masked_neg_inf`` replaces -inf for masked logits (SAC needs a finite value: 0 * -inf is NaN).
    """
    keys = env.keys
    net = make_agent_network(env.obs_shape, env.n_actions, env.n_agents, model.hidden, model.activation,
                             model.agent_id, device=env.device)
    module = TensorDictModule(net, in_keys=[keys.observation], out_keys=[keys.logits])
    kwargs = {}
    if env.action_mask:
        in_keys, distribution = {"logits": keys.logits, "mask": keys.action_mask}, MaskedCategorical
        if masked_neg_inf is not None:
            kwargs["distribution_kwargs"] = {"neg_inf": masked_neg_inf}
    else:
        in_keys, distribution = [keys.logits], Categorical
    return ProbabilisticActor(module, in_keys=in_keys, out_keys=[keys.action], distribution_class=distribution,
                              return_log_prob=True, log_prob_key=keys.log_prob,
                              default_interaction_type=ExplorationType.RANDOM, **kwargs)


def make_advantage_norm(scaling: str, device) -> ValueNorm | None:
    """The TorchRL normaliser that scales advantages (``algo.advantage_scaling``): ``running`` and
    ``percentile``; None for the others (``minibatch``: the loss standardises each minibatch itself;
    ``batch``: :func:`advantage_scaler` standardises the batch; ``none``).

    Standardising every minibatch makes the advantages unit-sized whatever the batch holds: when a
    batch earns no reward they are the critic's noise blown up to the size of a real signal, which
    walks the policy away from the behaviour that found rewards (an IPPO stall on RWARE). The
    running normalisers divide by statistics of every value target seen so far (updated once per
    collected batch), so a batch without signal stays small next to the entropy bonus.
    """
    if scaling == "running":
        return RunningValueNorm(shape=1, device=device)
    if scaling == "percentile":
        return PercentileValueNorm(shape=1, device=device)
    return None


def advantage_scaler(loss, scaling: str, reward_key) -> Callable[[TensorDictBase], None] | None:
    """What the learner calls on each collected batch after GAE (``AlgorithmParts.after_advantages``).

    ``running`` / ``percentile``: update the loss's normaliser from the batch's value targets (the
    loss only updates it when it computes advantages itself, which the learner's flow does not).
    ``batch``: standardise the advantages over the whole batch (all steps and agents) when the batch
    holds any reward, and leave them as computed when it holds none: a batch without reward carries
    no signal, and standardising it would turn the critic's noise into unit-sized advantages.
    """
    if scaling in ("running", "percentile"):
        def update(batch: TensorDictBase) -> None:
            loss.advantage_norm.update(batch.get(loss.tensor_keys.value_target))
        return update
    if scaling == "batch":
        def standardise(batch: TensorDictBase) -> None:
            if not bool(batch.get(("next",) + reward_key).ne(0).any()):
                return
            advantage = batch.get(loss.tensor_keys.advantage)
            batch.set(loss.tensor_keys.advantage, (advantage - advantage.mean()) / advantage.std().clamp_min(1e-8))
        return standardise
    return None


class EntropySchedule:
    """The entropy bonus as a function of the run's frame count (the loop's ``exploration`` hook).

    Linear from ``start`` to ``end`` over ``anneal_frames`` collected frames, then ``end``
    (:func:`~warehouse_marl.algorithms.base.linear_schedule`), written into the loss's
    ``entropy_coeff`` buffer before each batch's epochs. The coefficient depends on the frame count
    alone, so there is no state to checkpoint: a resumed run gets its frame count's value.
    """

    def __init__(self, loss, start: float, end: float, anneal_frames: int):
        self.loss = loss
        self.schedule = (float(start), float(end), int(anneal_frames))
        self.set_frames(0)

    @property
    def coefficient(self) -> float:
        """The entropy bonus the loss uses now."""
        return float(self.loss.entropy_coeff)

    def set_frames(self, frames: int) -> None:
        """Set the bonus for a run that has collected ``frames`` frames."""
        self.loss.entropy_coeff.fill_(linear_schedule(int(frames), *self.schedule))

    def state_dict(self) -> dict:
        """Nothing: the bonus is a function of the frame count, which the checkpoint holds."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        """Nothing to restore (see :meth:`state_dict`)."""


def _build_ppo(env: EnvInfo, algo, model, centralised: bool) -> AlgorithmParts:
    keys = env.keys
    actor = make_categorical_actor(env, model)
    if centralised:
        critic_net = CentralisedAgentNetwork(env.obs_shape, env.state_shape, env.n_agents, 1, model.critic_hidden,
                                             model.activation, env.device)
        critic = TensorDictModule(critic_net, in_keys=[keys.observation, STATE], out_keys=[keys.state_value])
        loss_cls = MAPPOLoss
    else:
        critic_net = make_agent_network(env.obs_shape, 1, env.n_agents, model.critic_hidden, model.activation,
                                        model.agent_id, device=env.device)
        critic = TensorDictModule(critic_net, in_keys=[keys.observation], out_keys=[keys.state_value])
        loss_cls = IPPOLoss
    loss = loss_cls(actor, critic, clip_epsilon=algo.clip_epsilon, entropy_coeff=algo.entropy_coef,
                    critic_coeff=algo.critic_coef, normalize_advantage=algo.advantage_scaling == "minibatch",
                    advantage_norm=make_advantage_norm(algo.advantage_scaling, env.device),
                    loss_critic_type="smooth_l1")
    # Per-agent rewards; per-agent done flags where the env has them, else the root ones, which
    # MultiAgentGAE broadcasts to the agents.
    done, terminated = (keys.done, keys.terminated) if env.per_agent_done else ("done", "terminated")
    loss.set_keys(reward=keys.reward, action=keys.action, sample_log_prob=keys.log_prob, value=keys.state_value,
                  done=done, terminated=terminated)
    loss.make_value_estimator(ValueEstimators.MAGAE, gamma=algo.gamma, lmbda=algo.gae_lambda)
    # One schedule, constant unless annealed, so that every run logs its entropy_coef (a resume keeps
    # the configured bonus through the learner's CONFIGURED_BUFFERS either way).
    if algo.entropy_coef_end is None:
        schedule = EntropySchedule(loss, algo.entropy_coef, algo.entropy_coef, 0)
    else:
        schedule = EntropySchedule(loss, algo.entropy_coef, algo.entropy_coef_end, algo.entropy_anneal_frames)
    return AlgorithmParts(
        loss=loss,
        collection_policy=actor,
        greedy_policy=actor,
        off_policy=False,
        loss_terms=("loss_objective", "loss_critic", "loss_entropy"),
        prepare=reward_step(env, algo.name, algo.reward),
        stochastic_policy=True,
        after_advantages=advantage_scaler(loss, algo.advantage_scaling, keys.reward),
        exploration=schedule,
        extra_metrics=lambda: {"entropy_coef": schedule.coefficient},
    )


@register("ippo")
def build_ippo(env: EnvInfo, algo, model) -> AlgorithmParts:
    """Independent PPO: decentralised actors and critics."""
    return _build_ppo(env, algo, model, centralised=False)


@register("mappo", needs_state=True)
def build_mappo(env: EnvInfo, algo, model) -> AlgorithmParts:
    """MAPPO: decentralised actors, a critic conditioned on the global state."""
    return _build_ppo(env, algo, model, centralised=True)
