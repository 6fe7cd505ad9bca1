"""MAPPO (Yu et al. 2022): decentralised actors, a critic conditioned on the global state.

The actor is IPPO's; the critic reads the env's global ``"state"`` with the agent's own observation
and id (:class:`~warehouse_marl.modules.CentralisedAgentNetwork`), so MAPPO needs a state
(``env.state=concat`` gives one to envs without). TorchRL's ``MAPPOLoss`` with ``MultiAgentGAE``;
the settings and the rest of the assembly are the PPO family's (:mod:`warehouse_marl.algorithms.ppo`).
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule
from torchrl.objectives.multiagent import MAPPOLoss

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, register
from warehouse_marl.algorithms.ppo import PPOSettings, build_ppo, make_categorical_actor
from warehouse_marl.envs.keys import STATE
from warehouse_marl.modules import CentralisedAgentNetwork


@register("mappo", PPOSettings, needs_state=True)
def build_mappo(env: EnvInfo, algo: PPOSettings, model) -> AlgorithmParts:
    """MAPPO: decentralised actors, a critic conditioned on the global state."""
    actor = make_categorical_actor(env, model)
    critic_net = CentralisedAgentNetwork(env.obs_shape, env.state_shape, env.n_agents, 1, model.critic_hidden,
                                         model.activation, env.device)
    critic = TensorDictModule(critic_net, in_keys=[env.keys.observation, STATE], out_keys=[env.keys.state_value])
    return build_ppo(env, algo, actor, critic, MAPPOLoss)
