"""Centralised networks that read the global ``"state"`` grid ``[*B, 6, H, W]`` (uint8)."""

from __future__ import annotations

from collections.abc import Sequence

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


class CentralisedAgentNetwork(nn.Module):
    """Per-agent outputs from the agent's own observation, the global state and its one-hot id.

    ``observation [*B, n, *obs_shape]``, ``state [*B, *state_shape]`` -> ``[*B, n, n_outputs]``.
    Centralised in what it reads, shared across agents in its weights: MAPPO's critic
    (``n_outputs=1``) and MASAC's Q-network (``n_outputs=n_actions``). The state grid is embedded
    once per environment (its first layer is the costly one) and the embedding shared by the agents.
    """

    def __init__(self, obs_shape: Sequence[int], state_shape: Sequence[int], n_agents: int, n_outputs: int,
                 hidden: Sequence[int] = (64, 64), activation: str = "relu", device: torch.device | str = "cpu"):
        super().__init__()
        hidden = list(hidden)
        self.obs_dims = len(obs_shape)
        encoder = StateEncoder(state_shape)
        self.state_embedding = nn.Sequential(encoder, nn.Linear(encoder.state_dim, hidden[0], device=device),
                                             ACTIVATIONS[activation]())
        self.register_buffer("ids", torch.eye(n_agents, device=device), persistent=False)
        in_features = int(torch.Size(obs_shape).numel()) + hidden[0] + n_agents
        self.mlp = MLP(in_features=in_features, out_features=n_outputs, num_cells=hidden[1:] or hidden[:1],
                       activation_class=ACTIVATIONS[activation], device=device)

    def forward(self, observation: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        own = observation.flatten(-self.obs_dims).to(torch.float32) if self.obs_dims > 1 else observation.float()
        shared = self.state_embedding(state).unsqueeze(-2)
        shared = shared.expand(*own.shape[:-1], shared.shape[-1])
        ids = self.ids.expand(*own.shape[:-1], self.ids.shape[-1])
        return self.mlp(torch.cat([own, shared, ids], dim=-1))


class JointActionCritic(nn.Module):
    """Per-agent Q-values given the global state and the *other* agents' actions (MADDPG-style).

    ``observation [*B, n, *obs_shape]``, ``state [*B, *state_shape]``, ``action [*B, n]`` (int64)
    -> ``[*B, n, n_actions]``: row ``i`` holds ``Q_i(s, a_-i, ·)`` over agent ``i``'s own actions,
    with the others' actions one-hot and agent ``i``'s own slot zeroed (it must not see the action
    whose value it scores). Reading the others' actual actions removes their exploration noise from
    agent ``i``'s value, which a critic of the state alone averages over.
    """

    def __init__(self, obs_shape: Sequence[int], state_shape: Sequence[int], n_agents: int, n_actions: int,
                 hidden: Sequence[int] = (64, 64), activation: str = "relu", device: torch.device | str = "cpu"):
        super().__init__()
        hidden = list(hidden)
        self.n_actions = n_actions
        self.obs_dims = len(obs_shape)
        encoder = StateEncoder(state_shape)
        self.state_embedding = nn.Sequential(encoder, nn.Linear(encoder.state_dim, hidden[0], device=device),
                                             ACTIVATIONS[activation]())
        self.register_buffer("ids", torch.eye(n_agents, device=device), persistent=False)
        # others[i, j] = 1 for j != i: which agents' actions row i reads.
        self.register_buffer("others", 1.0 - torch.eye(n_agents, device=device), persistent=False)
        in_features = int(torch.Size(obs_shape).numel()) + hidden[0] + n_agents + n_agents * n_actions
        self.mlp = MLP(in_features=in_features, out_features=n_actions, num_cells=hidden[1:] or hidden[:1],
                       activation_class=ACTIVATIONS[activation], device=device)

    def forward(self, observation: torch.Tensor, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        own = observation.flatten(-self.obs_dims).to(torch.float32) if self.obs_dims > 1 else observation.float()
        n = own.shape[-2]
        shared = self.state_embedding(state).unsqueeze(-2)
        shared = shared.expand(*own.shape[:-1], shared.shape[-1])
        ids = self.ids.expand(*own.shape[:-1], n)
        one_hot = torch.nn.functional.one_hot(action.long(), self.n_actions).to(own.dtype)  # [*B, n, A]
        others = one_hot.unsqueeze(-3) * self.others.unsqueeze(-1)  # [*B, n (reader), n, A]
        return self.mlp(torch.cat([own, shared, ids, others.flatten(-2)], dim=-1))
