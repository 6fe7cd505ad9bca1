"""MASAC: discrete soft actor-critic with a centralised critic and automatic entropy tuning.

Decentralised categorical actors (shared weights); a twin per-agent Q-network that also reads the
global state (TorchRL's ``DiscreteSACLoss`` with two Q-networks and target copies updated by
``SoftUpdate``); the temperature is learned towards ``target_entropy_weight * log(n_actions)``.
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule
from torchrl.objectives import DiscreteSACLoss, SoftUpdate, ValueEstimators

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, chain, per_agent_done_step, register, reward_step
from warehouse_marl.algorithms.ppo import make_categorical_actor
from warehouse_marl.envs.keys import STATE
from warehouse_marl.modules import CentralisedAgentNetwork


@register("masac", needs_state=True)
def build_masac(env: EnvInfo, algo, model) -> AlgorithmParts:
    """MASAC: decentralised categorical actors, twin state-conditioned Q-networks, learned temperature."""
    keys = env.keys
    actor = make_categorical_actor(env, model, masked_neg_inf=-1e8)
    q_net = CentralisedAgentNetwork(env.obs_shape, env.state_shape, env.n_agents, env.n_actions, model.critic_hidden,
                                    model.activation, env.device)
    qvalue = TensorDictModule(q_net, in_keys=[keys.observation, STATE], out_keys=[keys.action_value])
    loss = DiscreteSACLoss(actor, qvalue, action_space="categorical", num_actions=env.n_actions,
                           num_qvalue_nets=2, alpha_init=algo.alpha_init,
                           target_entropy_weight=algo.target_entropy_weight, delay_qvalue=True,
                           loss_function=algo.loss_function)
    # Per-agent rewards (each agent's own, or the team's: algo.reward) and per-agent copies of the
    # team done flags.
    loss.set_keys(action=keys.action, action_value=keys.action_value, reward=keys.reward, done=keys.done,
                  terminated=keys.terminated)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=algo.gamma)
    return AlgorithmParts(
        loss=loss,
        collection_policy=actor,
        greedy_policy=actor,
        off_policy=True,
        loss_terms=("loss_actor", "loss_qvalue", "loss_alpha"),
        prepare=chain(per_agent_done_step(env), reward_step(env, "masac", algo.reward)),
        target_updater=SoftUpdate(loss, tau=algo.target_tau),
        extra_metrics=lambda: {"alpha": float(loss.log_alpha.detach().exp())},
    )
