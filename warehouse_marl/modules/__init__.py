"""Networks for RWARE agents: per-agent encoders, Q/policy networks, mixers and critics."""

from warehouse_marl.modules.agents import AgentIdAppender, ObservationFlattener, make_agent_network
from warehouse_marl.modules.critics import CentralisedAgentNetwork, JointActionCritic, StateEncoder
from warehouse_marl.modules.mixers import MonotonicMixer

__all__ = [
    "AgentIdAppender",
    "CentralisedAgentNetwork",
    "JointActionCritic",
    "MonotonicMixer",
    "ObservationFlattener",
    "StateEncoder",
    "make_agent_network",
]
