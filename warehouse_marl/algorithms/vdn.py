"""VDN (Sunehag et al. 2018): the team value is the sum of the agents' values.

Shared per-agent Q networks (an MLP, or a GRU with ``model=gru``); their chosen-action values are
summed by TorchRL's ``VDNMixer`` and the sum is regressed onto the team reward's TD target. No
global state is read. Settings, exploration and the rest of the assembly are the
value-decomposition family's (:mod:`warehouse_marl.algorithms.value_decomposition`).
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule
from torchrl.modules import VDNMixer

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, register
from warehouse_marl.algorithms.value_decomposition import (
    TEAM_VALUE,
    ValueDecompositionSettings,
    agent_q_network,
    build_value_decomposition,
)


@register("vdn", ValueDecompositionSettings, rewards=("team",), rewards_reason=TEAM_VALUE, recurrent=True)
def build_vdn(env: EnvInfo, algo: ValueDecompositionSettings, model) -> AlgorithmParts:
    """VDN: the team value is the sum of the agents' values."""
    q_network = agent_q_network(env, algo, model)
    mixer_module = TensorDictModule(VDNMixer(n_agents=env.n_agents, device=env.device),
                                    in_keys=[env.keys.chosen_action_value], out_keys=["chosen_action_value"])
    return build_value_decomposition(env, algo, model, q_network, mixer_module, per_agent=False)
