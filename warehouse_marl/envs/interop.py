"""What other TorchRL-based code reads from a multi-agent env besides its specs, defined once.

TorchRL's own multi-agent wrappers (``VmasEnv``, ``PettingZooWrapper``) and the libraries built on
them (BenchMARL's ``TaskClass``: ``group_map(env)``, ``max_steps(env)``, ``render_callback``) read
a few attributes from an env; every env family of this package offers them:

- ``env.group_map``: ``{"agents": ["agent_0", "agent_1", ...]}``, what
  ``MarlGroupMapType.ALL_IN_ONE_GROUP.get_group_map(agent_names)`` gives (our one group, its agents
  in the order of the group's ``n`` dimension); a fresh dict each call (:func:`all_in_one_group`).
- ``env.max_steps``: the episode's step limit, read-only (a property over the env's config).
- ``env.render(mode="rgb_array")``: gym/VMAS-style callers pass ``mode``; ``"rgb_array"`` (the only
  mode: the envs draw numpy frames and open no window) is accepted beside the family's own
  arguments, anything else is refused naming it (:func:`check_render_mode`).
- ``state_format``: the global ``"state"`` as the family lays it out (RWARE: the ``[6, H, W]`` uint8
  grid, ``grid``) or as one float32 vector (``flat``), which an MLP mixer or critic from another
  library takes as it is (:class:`StateFormat`, :func:`check_state_format`).
- ``env.info_keys``: the keys of the observation spec that are counters, not observations
  (``("stats", name)``).

Why the ``("stats", name)`` counters stay in the observation spec. TorchRL 0.14 has no spec for
info-like outputs: an ``EnvBase``'s output spec is only its observation, reward and done specs
(``EnvBase.register_gym``'s note: "TorchRL's environments do not have the concept of an info
dictionary"), and every TorchRL source of such entries puts them in the observation spec:
``VmasEnv`` and ``PettingZooWrapper`` under ``(group, "info")``, ``RewardSum``'s ``episode_reward``
by default (``reward_spec=False``; it also registers it in the state spec), the gym wrappers'
info-dict reader. An entry outside every spec fails ``check_env_specs`` and is not part of what
the collector preallocates; in the reward spec it would be a second reward (``env.reward_key``
raises with several), in the done spec a done flag. So the counters stay where TorchRL's
conventions put them and where this package's trainer, evaluation and reports read them
(``("next", "stats", name)``), and a consumer excludes them by key:

- from a model's inputs: ``[key for key in env.observation_keys if key not in env.info_keys]``
  (TorchRL's modules take explicit ``in_keys``: ``(group, "observation")`` and ``"state"`` are
  unaffected);
- from the data: ``TransformedEnv(env, Compose(ExcludeTransform(*env.info_keys), RemoveEmptySpecs()))``
  (its specs still pass ``check_env_specs``; without ``RemoveEmptySpecs`` an empty ``"stats"``
  stays behind, and TorchRL 0.14's ``ExcludeTransform`` takes leaves only, not ``"stats"`` whole);
- in BenchMARL's ``TaskClass``: delete ``"stats"`` from ``observation_spec(env)`` and return it from
  ``info_spec(env)``, as its VMAS task does with ``(group, "info")``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from enum import StrEnum

from warehouse_marl.envs.keys import STATS

RENDER_MODES = ("rgb_array",)


class StateFormat(StrEnum):
    """``state_format`` (``env.state_format``): the layout of the global ``"state"``.

    ``grid``: channels x height x width as the family draws its floor (RWARE: ``[B, 6, H, W]`` uint8);
    ``flat``: one float32 vector per env ``[B, D]`` (RWARE: the grid flattened and cast, ``D = 6HW``;
    the other families' states are such vectors already). Each member's name equals its value, so
    Hydra reads ``env.state_format=flat`` and refuses any other word naming the valid ones.
    """

    grid = "grid"
    flat = "flat"


def check_state_format(value: object, valid: Sequence[StateFormat], owner: str) -> StateFormat:
    """``value`` (a :class:`StateFormat` or its name) if ``owner``'s state can take that layout, else a
    ValueError naming the valid ones."""
    names = [choice.value for choice in valid]
    shown = repr(str(value)) if isinstance(value, str) else repr(value)  # 'grid', not <StateFormat.grid: ...>
    if isinstance(value, str) and value in names:
        return StateFormat(value)
    if isinstance(value, str) and value in StateFormat.__members__:
        why = ": its state is a flat vector already" if names == [StateFormat.flat.value] else ""
        raise ValueError(f"state_format={shown} is not available for {owner}{why}; valid choices: {names}")
    raise ValueError(f"state_format={shown} is not valid for {owner}; valid choices: {names}")


def check_render_mode(mode: object) -> str:
    """``mode`` if it is a render mode the envs support (``"rgb_array"``), else a ValueError naming them."""
    if mode not in RENDER_MODES:
        raise ValueError(f"render mode {mode!r} is not supported: the envs draw numpy RGB frames and open no "
                         f"window; valid choices: {list(RENDER_MODES)}")
    return str(mode)


def numbered_agents(n_agents: int) -> list[str]:
    """``["agent_0", ..., "agent_<n-1>"]``: the names VMAS and PettingZoo's MPE give their agents."""
    return [f"agent_{index}" for index in range(n_agents)]


def all_in_one_group(group: str, agent_names: Iterable[str]) -> dict[str, list[str]]:
    """``{group: [agent names]}``: TorchRL's ``MarlGroupMapType.ALL_IN_ONE_GROUP`` map (whose group is
    ``"agents"``, this package's group), a new dict so that a caller's edits change nothing here."""
    return {group: list(agent_names)}


def stats_keys(names: Iterable[str]) -> tuple[tuple[str, str], ...]:
    """``(("stats", name), ...)``: the observation-spec keys of an env's per-step counters."""
    return tuple((STATS, name) for name in names)


def read_only(name: str, how: str) -> AttributeError:
    """The error for an assignment to one of these read-only attributes, saying how to set it instead."""
    return AttributeError(f"{name} is read-only: {how}")
