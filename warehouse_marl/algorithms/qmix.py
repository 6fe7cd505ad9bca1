"""QMIX (Rashid et al. 2018): the team value is a monotonic, state-conditioned mix of the agents' values.

Shared per-agent Q networks (an MLP, or a GRU with ``model=gru``); their chosen-action values are
mixed by :class:`~warehouse_marl.modules.MonotonicMixer`, whose weights hypernetworks compute from
the env's global ``"state"`` (``algo.hypernet_layers``, ``algo.hypernet_embed``,
``algo.mixing_embed_dim``, ``algo.hypernet_shared_trunk``), and the mix is regressed onto the team
reward's TD target. Settings, exploration and the rest of the assembly are the value-decomposition
family's (:mod:`warehouse_marl.algorithms.value_decomposition`).
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, register
from warehouse_marl.algorithms.value_decomposition import (
    TEAM_VALUE,
    ValueDecompositionSettings,
    agent_q_network,
    build_value_decomposition,
)
from warehouse_marl.envs.keys import STATE
from warehouse_marl.modules import MonotonicMixer


@register("qmix", ValueDecompositionSettings, needs_state=True, rewards=("team",), rewards_reason=TEAM_VALUE,
          recurrent=True)
def build_qmix(env: EnvInfo, algo: ValueDecompositionSettings, model) -> AlgorithmParts:
    """QMIX: monotonic state-conditioned mixing of the agents' values."""
    q_network = agent_q_network(env, algo, model)
    mixer = MonotonicMixer(env.state_shape, env.n_agents, algo.mixing_embed_dim, algo.hypernet_layers,
                           algo.hypernet_embed, shared_trunk=algo.hypernet_shared_trunk, device=env.device)
    mixer_module = TensorDictModule(mixer, in_keys=[env.keys.chosen_action_value, STATE],
                                    out_keys=["chosen_action_value"])
    return build_value_decomposition(env, algo, model, q_network, mixer_module, per_agent=False)
