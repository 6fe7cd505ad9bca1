"""Value mixers for value decomposition (TorchRL ``Mixer`` subclasses).

VDN is TorchRL's :class:`~torchrl.modules.VDNMixer`. :class:`MonotonicMixer` is QMIX's mixer with
hypernetworks of one layer (TorchRL's :class:`~torchrl.modules.QMixer`) or two layers (as in the
QMIX paper and EPyMARL, which the paper we reproduce uses), reading the uint8 state grid directly.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torchrl.modules.models.multiagent import Mixer

from warehouse_marl.modules.critics import StateEncoder


def _hypernet(in_features: int, out_features: int, layers: int, hidden: int, device) -> nn.Module:
    if layers == 1:
        return nn.Linear(in_features, out_features, device=device)
    if layers == 2:
        return nn.Sequential(nn.Linear(in_features, hidden, device=device), nn.ReLU(),
                             nn.Linear(hidden, out_features, device=device))
    raise ValueError(f"hypernet_layers must be 1 or 2, got {layers}")


class MonotonicMixer(Mixer):
    """QMIX: ``Q_tot = w2(s)^T elu(W1(s)^T q + b1(s)) + V(s)`` with ``W1, w2 >= 0``.

    Args:
        state_shape: shape of the ``"state"`` entry (e.g. ``(6, 11, 10)``).
        n_agents: number of agents mixed.
        mixing_embed_dim: width of the mixing layer (32 in QMIX).
        hypernet_layers: 1 (TorchRL's QMixer) or 2 (QMIX paper / EPyMARL).
        hypernet_embed: hidden width of 2-layer hypernetworks (64 in EPyMARL).
        shared_trunk: with 2-layer hypernetworks, compute their first layer (state -> hypernet_embed)
            once and share it between the weight, bias and value heads. EPyMARL gives each head its
            own; sharing cuts the mixer's cost about 4x on large state grids.

    Input ``[*B, n, 1]`` chosen-action values and ``[*B, *state_shape]`` state; output ``[*B, 1]``.
    """

    def __init__(self, state_shape: Sequence[int], n_agents: int, mixing_embed_dim: int = 32,
                 hypernet_layers: int = 2, hypernet_embed: int = 64, shared_trunk: bool = False,
                 device: torch.device | str = "cpu"):
        super().__init__(n_agents=n_agents, needs_state=True, state_shape=torch.Size(state_shape), device=device)
        encoder = StateEncoder(state_shape)
        state_dim, embed = encoder.state_dim, mixing_embed_dim
        self.embed_dim = embed
        if shared_trunk and hypernet_layers == 2:
            # The heads below then read the shared embedding: one layer each completes the 2 layers.
            self.encoder = nn.Sequential(encoder, nn.Linear(state_dim, hypernet_embed, device=device), nn.ReLU())
            state_dim, hypernet_layers = hypernet_embed, 1
        else:
            self.encoder = encoder
        self.state_dim = state_dim
        self.hyper_w1 = _hypernet(state_dim, embed * n_agents, hypernet_layers, hypernet_embed, device)
        self.hyper_w2 = _hypernet(state_dim, embed, hypernet_layers, hypernet_embed, device)
        self.hyper_b1 = nn.Linear(state_dim, embed, device=device)
        self.value = nn.Sequential(nn.Linear(state_dim, embed, device=device), nn.ReLU(),
                                   nn.Linear(embed, 1, device=device))

    def mix(self, chosen_action_value: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        batch = chosen_action_value.shape[:-2]
        s = self.encoder(state).reshape(-1, self.state_dim)
        q = chosen_action_value.reshape(-1, self.n_agents, 1)
        w1 = self.hyper_w1(s).abs().view(-1, self.n_agents, self.embed_dim)
        # Per-sample products of [n] x [n, embed] and [embed] x [embed]: multiply-and-sum instead of
        # torch.bmm, whose tiny per-sample matrices cost twice as much on CPU (forward and backward).
        hidden = nn.functional.elu((q * w1).sum(-2) + self.hyper_b1(s))
        w2 = self.hyper_w2(s).abs()
        total = (hidden * w2).sum(-1, keepdim=True) + self.value(s)
        return total.view(*batch, 1)
