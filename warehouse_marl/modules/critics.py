"""Centralised networks that read the global ``"state"`` grid ``[*B, 6, H, W]`` (uint8)."""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn
from torchrl.modules import MLP

from warehouse_marl.modules.agents import ACTIVATIONS


class StateEncoder(nn.Module):
    """``[*B, *state_shape]`` (uint8 grid) -> ``[*B, prod(state_shape)]`` float32."""

    def __init__(self, state_shape: Sequence[int]):
        super().__init__()
        self.state_dims = len(state_shape)
        self.state_dim = int(torch.Size(state_shape).numel())

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return state.flatten(-self.state_dims).to(torch.float32)


class StateCritic(nn.Module):
    """A centralised critic: one value per agent from the global state, ``[*B, n, 1]``.

    MAPPO's critic: it sees the whole warehouse, while the actors see only their own windows.
    """

    def __init__(self, state_shape: Sequence[int], n_agents: int, hidden: Sequence[int] = (128, 128),
                 activation: str = "relu", device: torch.device | str = "cpu"):
        super().__init__()
        self.n_agents = n_agents
        self.encoder = StateEncoder(state_shape)
        self.mlp = MLP(in_features=self.encoder.state_dim, out_features=n_agents, num_cells=list(hidden),
                       activation_class=ACTIVATIONS[activation], device=device)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.encoder(state)).unsqueeze(-1)


class CentralisedQNetwork(nn.Module):
    """Per-agent action values from the agent's own observation, the global state and its id.

    ``observation [*B, n, *obs_shape]``, ``state [*B, *state_shape]`` -> ``[*B, n, n_actions]``.
    MASAC's critic: centralised in what it reads, shared across agents in its weights.
    """

    def __init__(self, obs_shape: Sequence[int], state_shape: Sequence[int], n_agents: int, n_actions: int,
                 hidden: Sequence[int] = (128, 128), activation: str = "relu", device: torch.device | str = "cpu"):
        super().__init__()
        self.obs_dims = len(obs_shape)
        self.state_encoder = StateEncoder(state_shape)
        self.register_buffer("ids", torch.eye(n_agents, device=device), persistent=False)
        in_features = int(torch.Size(obs_shape).numel()) + self.state_encoder.state_dim + n_agents
        self.mlp = MLP(in_features=in_features, out_features=n_actions, num_cells=list(hidden),
                       activation_class=ACTIVATIONS[activation], device=device)

    def forward(self, observation: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        own = observation.flatten(-self.obs_dims).to(torch.float32) if self.obs_dims > 1 else observation.float()
        shared = self.state_encoder(state).unsqueeze(-2).expand(*own.shape[:-1], self.state_encoder.state_dim)
        ids = self.ids.expand(*own.shape[:-1], self.ids.shape[-1])
        return self.mlp(torch.cat([own, shared, ids], dim=-1))
