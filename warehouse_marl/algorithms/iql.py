"""IQL: independent Q-learning, every agent regresses its own Q-value onto its own TD target.

Shared per-agent Q networks (an MLP, or a GRU with ``model=gru``) and no mixer: each agent's
chosen-action value is its own prediction, with its own reward (``algo.reward=individual``, the
default) or the team's (``team``) and per-agent done flags. Settings, exploration and the rest of
the assembly are the value-decomposition family's (:mod:`warehouse_marl.algorithms.value_decomposition`).
"""

from __future__ import annotations

from tensordict.nn import TensorDictModule
from torch import nn

from warehouse_marl.algorithms.base import AlgorithmParts, EnvInfo, register
from warehouse_marl.algorithms.value_decomposition import (
    ValueDecompositionSettings,
    agent_q_network,
    build_value_decomposition,
)


@register("iql", ValueDecompositionSettings, recurrent=True)
def build_iql(env: EnvInfo, algo: ValueDecompositionSettings, model) -> AlgorithmParts:
    """Independent Q-learning: each agent learns its own Q-function from its own reward."""
    q_network = agent_q_network(env, algo, model)
    local_value = env.keys.chosen_action_value
    no_mixer = TensorDictModule(nn.Identity(), in_keys=[local_value], out_keys=[local_value])
    return build_value_decomposition(env, algo, model, q_network, no_mixer, per_agent=True)
