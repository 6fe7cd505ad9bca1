"""IPPO: independent PPO (de Witt et al. 2020), decentralised actors and critics.

Every agent's actor and critic read only its own observation (and its one-hot id); the networks are
shared by the agents. TorchRL's ``IPPOLoss`` with ``MultiAgentGAE``; the settings, the actor and
the rest of the assembly are the PPO family's (:mod:`warehouse_marl.algorithms.ppo`).
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule
from torchrl.objectives.multiagent import IPPOLoss

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, register
from warehouse_marl.algorithms.ppo import PPOSettings, build_ppo, make_categorical_actor
from warehouse_marl.modules import make_agent_network


@register("ippo", PPOSettings)
def build_ippo(env: EnvInfo, algo: PPOSettings, model) -> AlgorithmParts:
    """Independent PPO: decentralised actors and critics."""
    actor = make_categorical_actor(env, model)
    critic_net = make_agent_network(env.obs_shape, 1, env.n_agents, model.critic_hidden, model.activation,
                                    model.agent_id, device=env.device)
    critic = TensorDictModule(critic_net, in_keys=[env.keys.observation], out_keys=[env.keys.state_value])
    return build_ppo(env, algo, actor, critic, IPPOLoss)
