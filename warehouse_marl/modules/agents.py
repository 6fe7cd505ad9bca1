"""Parameter-shared per-agent networks (agents share weights; an optional one-hot id tells them apart).

All modules take and return ``[*B, n_agents, features]`` tensors, so they drop into TorchRL's
multi-agent conventions (``MultiAgentMLP``, ``QValueModule``, ``ProbabilisticActor``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torchrl.modules import MultiAgentMLP

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}


class ObservationFlattener(nn.Module):
    """``[*B, n, *obs_shape]`` (any dtype) -> ``[*B, n, prod(obs_shape)]`` float32.

    Image observations become vectors, and compactly stored (uint8) observations become floats.
    """

    def __init__(self, obs_dims: int):
        super().__init__()
        self.obs_dims = obs_dims  # number of trailing observation dims (1 for vectors, 3 for images)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        flat = observation.flatten(-self.obs_dims) if self.obs_dims > 1 else observation
        return flat.to(torch.float32)


class AgentIdAppender(nn.Module):
    """Appends a one-hot agent id: ``[*B, n, D]`` -> ``[*B, n, D + n]``."""

    def __init__(self, n_agents: int):
        super().__init__()
        self.n_agents = n_agents
        self.register_buffer("ids", torch.eye(n_agents), persistent=False)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        ids = self.ids.to(features.device).expand(*features.shape[:-1], self.n_agents)
        return torch.cat([features, ids], dim=-1)


def make_agent_network(obs_shape: Sequence[int], n_outputs: int, n_agents: int, hidden: Sequence[int] = (64, 64),
                       activation: str = "relu", agent_id: bool = True, device: torch.device | str = "cpu") -> nn.Module:
    """A shared MLP from each agent's observation to ``n_outputs`` values: ``[*B, n, n_outputs]``.

    Args:
        obs_shape: one agent's observation shape (``(71,)`` or ``(C, k, k)``).
        n_outputs: Q-values or logits per agent (5 actions), or 1 for a value head.
        hidden: hidden layer widths.
        agent_id: append a one-hot agent id to the input (shared weights, distinguishable agents).
    """
    if activation not in ACTIVATIONS:
        raise ValueError(f"Unknown activation {activation!r}; valid choices: {sorted(ACTIVATIONS)}")
    in_features = int(torch.Size(obs_shape).numel()) + (n_agents if agent_id else 0)
    layers: list[nn.Module] = [ObservationFlattener(len(obs_shape))]
    if agent_id:
        layers.append(AgentIdAppender(n_agents))
    layers.append(MultiAgentMLP(n_agent_inputs=in_features, n_agent_outputs=n_outputs, n_agents=n_agents,
                                centralized=False, share_params=True, num_cells=list(hidden),
                                activation_class=ACTIVATIONS[activation], device=device))
    return nn.Sequential(*layers)
