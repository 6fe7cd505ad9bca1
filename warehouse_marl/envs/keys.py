"""The TensorDict keys of a multi-agent environment, defined once.

TorchRL's multi-agent convention nests per-agent entries under a *group* (``"agents"`` in our
environments, ``"agent"`` for PettingZoo's MPE with one group, any name elsewhere). Code that
reads or writes an environment's data asks a :class:`MultiAgentKeys` for the key instead of
spelling the tuple, so the group name comes from the environment's specs.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_GROUP = "agents"
STATE = "state"  # the global state, at the root
STATS = "stats"  # per-step statistics (deliveries, collisions, ...), at the root, [*B, 1] each


@dataclass(frozen=True)
class MultiAgentKeys:
    """Keys of one agent group: ``keys.observation == (group, "observation")`` and so on.

    Per-agent entries are ``[*B, n_agents, ...]``; ``state``, ``done``, ``terminated`` and
    ``truncated`` at the root are ``[*B, ...]`` / ``[*B, 1]``.
    """

    group: str = DEFAULT_GROUP

    def agent(self, name: str) -> tuple[str, str]:
        return (self.group, name)

    @property
    def observation(self) -> tuple[str, str]:
        return (self.group, "observation")

    @property
    def action(self) -> tuple[str, str]:
        return (self.group, "action")

    @property
    def action_mask(self) -> tuple[str, str]:
        return (self.group, "action_mask")

    @property
    def reward(self) -> tuple[str, str]:
        return (self.group, "reward")

    @property
    def done(self) -> tuple[str, str]:
        return (self.group, "done")

    @property
    def terminated(self) -> tuple[str, str]:
        return (self.group, "terminated")

    @property
    def action_value(self) -> tuple[str, str]:
        return (self.group, "action_value")

    @property
    def chosen_action_value(self) -> tuple[str, str]:
        return (self.group, "chosen_action_value")

    @property
    def logits(self) -> tuple[str, str]:
        return (self.group, "logits")

    @property
    def log_prob(self) -> tuple[str, str]:
        return (self.group, "action_log_prob")

    @property
    def state_value(self) -> tuple[str, str]:
        return (self.group, "state_value")

    state: str = STATE
