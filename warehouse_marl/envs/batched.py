"""The TorchRL side of a batched warehouse, written once for RWARE and the continuous warehouse.

A warehouse family keeps its rules pure (Jumanji style): a typed state (a NamedTuple of ``[B, ...]``
tensors), ``initial_state`` and a ``transition(state, actions, draws) -> (state, info, observed)``
that take and return tensors only, so that they can be ``torch.compile``-d and tested without
TorchRL. :class:`BatchedWarehouseEnv` is the wrapper around them: specs, the output TensorDict,
partial resets, the action check, seeding and the guards of ``get_state`` / ``set_state`` /
``render``. The keys every such env shares (``B = num_envs``, ``n`` agents):

==============================  ======================  ==========================================
key                             shape / dtype           meaning
==============================  ======================  ==========================================
("agents", "observation")       [B, n, ...]             the family's observation spec
("agents", "action")            [B, n] int64            the family's discrete actions
("agents", "action_mask")       [B, n, A] bool          only with ``action_mask=True``
("agents", "reward")            [B, n, 1] float32
"done"/"terminated"/"truncated" [B, 1] bool             every limit is a *truncation*
"state"                         [B, ...]                the family's global state (``include_state``)
("stats", name)                 [B, 1] int64            per-step counts named by ``stat_keys``
==============================  ======================  ==========================================
"""

from __future__ import annotations

import types
from collections.abc import Callable
from enum import IntEnum
from typing import Any, ClassVar, NamedTuple

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, MultiCategorical, TensorSpec, Unbounded
from torchrl.envs import EnvBase

from warehouse_marl.envs.arguments import batch_size, index_in
from warehouse_marl.envs.interop import StateFormat, all_in_one_group, numbered_agents, read_only, stats_keys
from warehouse_marl.envs.keys import DEFAULT_GROUP, STATE, STATS

DONE_KEYS = ("done", "terminated", "truncated")


def private_code(fn: Callable) -> Callable:
    """A copy of ``fn`` with its own code object.

    torch.compile keeps its cache and recompile budget per code object; without this, every env
    instance (each a different layout or batch size) would recompile the same closure and soon
    exhaust the budget, silently falling back to eager.
    """
    return types.FunctionType(fn.__code__.replace(), fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)


# TensorDict without the per-entry checks (private but what TorchRL's GymLikeEnv uses; the public
# constructor where a tensordict release drops it). Nested plain dicts inside become TensorDicts of
# the same batch size; ``batch_size`` must be a torch.Size.
_new_tensordict = getattr(TensorDict, "_new_unsafe", TensorDict)


def _entry_names(tensordict: TensorDict):
    """The names of a TensorDict's own entries, as a view that compares with a set in C (the public
    ``keys()`` view compares entry by entry in Python: ~5 µs a comparison, five a step)."""
    entries = getattr(tensordict, "_tensordict", None)
    return entries.keys() if isinstance(entries, dict) else set(tensordict.keys())


def draw_seed() -> int:
    """A seed from torch's global RNG (what an env uses when it is given none)."""
    return int(torch.empty((), dtype=torch.int64).random_())


class BatchedWarehouseEnv(EnvBase):
    """A batch of ``num_envs`` warehouses stepped together as tensors; the family supplies its rules.

    A subclass sets ``self.observer`` (with ``action_mask(state)`` ``[B, n, A]`` and
    ``global_state(state)``), ``self.n_agents`` and ``self.config``, calls :meth:`_finish_setup` at the
    end of its ``__init__`` and implements:

    - :meth:`_agent_observation_spec`, :meth:`_state_spec` (and :meth:`_agent_action_spec` when its
      actions are not one categorical in ``[0, len(action_enum))``);
    - :meth:`_make_observation` (the pure ``state -> observation``), :meth:`_initial_state`,
      :meth:`_transition` (the pure step) and :meth:`_step_draws` (its uniform draws for one step);
    - :meth:`_state_to_tensordict` / :meth:`_state_from_tensordict` (the public state).

    Besides TorchRL's ``reset`` / ``step``, :meth:`restart` and :meth:`advance` run the same rules
    without any TensorDict: what a PettingZoo adapter calls once per step (at ``num_envs=1`` the
    TensorDict round trip and TorchRL's step bookkeeping cost about as much as the rules).

    Class attributes:
        stat_keys: the per-step counts of ``info`` written under ``("stats", name)``.
        action_enum: the actions, named in the error for an out-of-range action.
        state_formats: the ``state_format`` values the family's ``"state"`` can take, its default first
            (:class:`~warehouse_marl.envs.interop.StateFormat`); a subclass stores its choice as
            ``self.state_format`` before :meth:`_finish_setup`.

    What other TorchRL code reads besides the specs (:mod:`~warehouse_marl.envs.interop`):
    :attr:`group_map`, :attr:`max_steps`, :attr:`info_keys` and ``render(mode="rgb_array")``.
    """

    stat_keys: ClassVar[tuple[str, ...]] = ()
    action_enum: ClassVar[type[IntEnum]]
    group: ClassVar[str] = DEFAULT_GROUP
    state_formats: ClassVar[tuple[StateFormat, ...]] = (StateFormat.flat,)

    def __init__(self, *, num_envs: int, device: str | torch.device, include_state: bool, action_mask: bool):
        super().__init__(device=device, batch_size=batch_size(num_envs))
        self.num_envs = num_envs
        self.include_state = include_state
        self.emit_action_mask = action_mask
        self._generator = torch.Generator(device=self.device)
        self._state: NamedTuple | None = None
        self._observe: Callable[[NamedTuple], dict] | None = None

    def _finish_setup(self, seed: int | None) -> None:
        """Build the specs and seed the generator (``None``: a seed drawn from torch's global RNG)."""
        self._make_specs()
        self._action_spec_leaf = self.full_action_spec[self.group, "action"]
        self._observe = self._make_observe()
        self._observe_without_state = self._make_observe(include_state=False)
        self.set_seed(draw_seed() if seed is None else seed)

    @property
    def generator(self) -> torch.Generator:
        """The env's own random-number generator (its state is what an exact resume restores)."""
        return self._generator

    # ------------------------------------------------------------------ what a family supplies
    def _agent_observation_spec(self) -> TensorSpec:
        """``("agents", "observation")``'s spec, shape ``[B, n, ...]``."""
        raise NotImplementedError

    def _state_spec(self) -> TensorSpec:
        """The global ``"state"``'s spec, shape ``[B, ...]``."""
        raise NotImplementedError

    def _agent_action_spec(self) -> TensorSpec:
        """``("agents", "action")``'s spec: one categorical action per agent, ``[B, n]`` int64."""
        return Categorical(n=len(self.action_enum), shape=(self.num_envs, self.n_agents), dtype=torch.int64,
                           device=self.device)

    def _make_observation(self) -> Callable[[NamedTuple], Any]:
        """The pure ``state -> ("agents", "observation")`` (a tensor or a dict of them)."""
        raise NotImplementedError

    def _make_global_state(self) -> Callable[[NamedTuple], torch.Tensor]:
        """The pure ``state -> "state"`` (default: ``observer.global_state``)."""
        return self.observer.global_state

    def _initial_state(self, batch: int) -> NamedTuple:
        """``batch`` fresh warehouses drawn with :attr:`generator`."""
        raise NotImplementedError

    def _step_draws(self) -> torch.Tensor:
        """The uniform draws ``[B, k]`` one step of the rules consumes."""
        raise NotImplementedError

    def _transition(self, state: NamedTuple, actions: torch.Tensor, draws: torch.Tensor,
                    observe: Callable[[NamedTuple], dict] | None = None):
        """One step of the pure rules: ``(new state, info, observed)``; ``info`` holds ``reward`` ``[B, n]``,
        ``truncated`` ``[B]`` and each of :attr:`stat_keys` ``[B]``; ``observed`` is :meth:`_make_observe`'s.
        An eager step observes with ``observe`` where given (a compiled one may ignore it: its graph
        holds the env's own observation)."""
        raise NotImplementedError

    def _state_to_tensordict(self, state: NamedTuple) -> TensorDict:
        raise NotImplementedError

    def _state_from_tensordict(self, state: TensorDictBase) -> NamedTuple:
        raise NotImplementedError

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        B, n, device = self.num_envs, self.n_agents, self.device
        agents: dict[str, TensorSpec] = {"observation": self._agent_observation_spec()}
        if self.emit_action_mask:
            n_actions = len(self.action_enum)
            agents["action_mask"] = Categorical(n=2, shape=(B, n, n_actions), dtype=torch.bool, device=device)
        observation: dict[str, TensorSpec] = {self.group: Composite(agents, shape=(B, n), device=device)}
        if self.include_state:
            observation[STATE] = self._state_spec()
        observation[STATS] = Composite(
            {key: Unbounded(shape=(B, 1), dtype=torch.int64, device=device) for key in self.stat_keys},
            shape=(B,), device=device)
        self.full_observation_spec = Composite(observation, shape=(B,), device=device)
        self.full_action_spec = Composite(
            {self.group: Composite({"action": self._agent_action_spec()}, shape=(B, n), device=device)},
            shape=(B,), device=device)
        self.full_reward_spec = Composite(
            {self.group: Composite({"reward": Unbounded(shape=(B, n, 1), device=device)}, shape=(B, n),
                                   device=device)}, shape=(B,), device=device)
        self.full_done_spec = Composite(
            {key: Categorical(n=2, shape=(B, 1), dtype=torch.bool, device=device) for key in DONE_KEYS},
            shape=(B,), device=device)

    # ------------------------------------------------------------------ output
    def _make_observe(self, include_state: bool = True) -> Callable[[NamedTuple], dict]:
        """The pure ``state -> {"observation", "action_mask"?, "state"?}`` (a closure, so it compiles);
        ``include_state=False`` leaves the global state out even where the env emits it."""
        observation, observer, global_state = self._make_observation(), self.observer, self._make_global_state()
        include_state, action_mask = include_state and self.include_state, self.emit_action_mask

        def observe(state: NamedTuple) -> dict:
            out = {"observation": observation(state)}
            if action_mask:
                out["action_mask"] = observer.action_mask(state)
            if include_state:
                out["state"] = global_state(state)
            return out

        return observe

    def _output(self, observed: dict, info: NamedTuple | None = None) -> TensorDict:
        """The TensorDict of one reset (``info=None``: no reward, nothing done, zero stats) or step,
        built in one go (TorchRL's per-call overhead is per TensorDict).

        The three TensorDicts are built with ``_new_unsafe``, as TorchRL's own ``GymLikeEnv`` builds
        its step outputs: it skips re-validating every entry's batch shape and device, which these
        tensors have by construction (``check_env_specs`` in the tests holds them to the specs). At
        ``num_envs=1`` that was ~0.35 of 0.5 ms per call on the 2-core VM (``benchmarks/README.md``).
        """
        B, n, device = self.num_envs, self.n_agents, self.device
        agents = {"observation": observed["observation"]}
        if "action_mask" in observed:
            agents["action_mask"] = observed["action_mask"]
        if info is not None:
            agents["reward"] = info.reward.unsqueeze(-1)
            truncated = info.truncated.unsqueeze(-1)
            stats = {key: getattr(info, key).unsqueeze(-1) for key in self.stat_keys}
        else:
            truncated = torch.zeros(B, 1, dtype=torch.bool, device=device)
            stats = {key: torch.zeros(B, 1, dtype=torch.int64, device=device) for key in self.stat_keys}
        out = {
            self.group: _new_tensordict(agents, batch_size=torch.Size((B, n)), device=device),
            "done": truncated,
            "terminated": torch.zeros_like(truncated),
            "truncated": truncated.clone(),
            STATS: _new_tensordict(stats, batch_size=self.batch_size, device=device),
        }
        if "state" in observed:
            out[STATE] = observed["state"]
        return _new_tensordict(out, batch_size=self.batch_size, device=device)

    # ------------------------------------------------------------------ EnvBase
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        """Fresh warehouses for the envs flagged by ``tensordict["_reset"]`` ``[B, 1]`` (all without it)."""
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        if self._state is None or reset is None or bool(reset.all()):
            return self._output(self.restart())
        env_ids = reset.view(-1).nonzero().squeeze(-1)
        if env_ids.numel():
            fresh = self._initial_state(env_ids.numel())
            self._state = type(self._state)(*(old.index_copy(0, env_ids, new)
                                              for old, new in zip(self._state, fresh)))
        return self._output(self._observe(self._state))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._output(*self.advance(self._checked_actions(tensordict.get((self.group, "action"), None))))

    def _step_proc_data(self, next_tensordict_out: TensorDictBase) -> TensorDictBase:
        """TorchRL's post-``_step`` pass (reshape the rewards, fill in missing done keys, and the type
        checks with ``run_type_checks``) only where it can change something: ``_output`` builds every
        done key and the reward in their specs' shapes (``check_env_specs`` in the tests holds it), so
        without type checks the pass is skipped (~10 % of a step at ``num_envs=1``)."""
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict_out)
        return next_tensordict_out

    @property
    def _step_mdp(self) -> Callable[[TensorDictBase], TensorDictBase]:
        """TorchRL's ``step_mdp`` (what ``step_and_maybe_reset`` and ``rollout`` call), with a lean path for
        the one layout it meets in a plain loop: exactly the keys this env's ``reset`` / ``step`` write
        plus the action. Then the result is built directly: the ``"next"`` observations, stats, global
        state and done flags with the root's action, the same tensors TorchRL's ``_StepMDP`` places in
        new containers (~25 % of a ``step_and_maybe_reset`` at ``num_envs=1``, ``benchmarks/README.md``).
        Any other layout (a policy's extra keys, transforms, lazy stacks) goes to TorchRL's."""
        lean = self.__dict__.get("_lean_step_mdp")
        if lean is None:
            lean = self.__dict__["_lean_step_mdp"] = self._make_lean_step_mdp()
        return lean

    def _make_lean_step_mdp(self) -> Callable[[TensorDictBase], TensorDictBase]:
        group, general = self.group, (lambda: EnvBase._step_mdp.fget(self))
        observed = frozenset({"observation"} | ({"action_mask"} if self.emit_action_mask else set()))
        root_keys = frozenset({group, STATS, *DONE_KEYS} | ({STATE} if self.include_state else set()))
        root_and_next, with_action, with_reward = root_keys | {"next"}, observed | {"action"}, observed | {"reward"}
        stat_keys = frozenset(self.stat_keys)
        other_keys = tuple(key for key in root_keys if key not in (group, STATS))

        def step_mdp(tensordict: TensorDictBase) -> TensorDictBase:
            if (type(tensordict) is TensorDict and not tensordict._has_names()
                    and _entry_names(tensordict) == root_and_next):
                agents, next_td = tensordict._get_str(group, None), tensordict._get_str("next", None)
                stats = tensordict._get_str(STATS, None)
                if (type(agents) is TensorDict and type(next_td) is TensorDict and type(stats) is TensorDict
                        and _entry_names(agents) == with_action and _entry_names(next_td) == root_keys
                        and _entry_names(stats) == stat_keys):
                    next_agents, next_stats = next_td._get_str(group, None), next_td._get_str(STATS, None)
                    if (type(next_agents) is TensorDict and _entry_names(next_agents) == with_reward
                            and type(next_stats) is TensorDict and not next_stats._has_names()):
                        entries = {key: next_agents._get_str(key, None) for key in observed}
                        entries["action"] = agents._get_str("action", None)
                        out = {key: next_td._get_str(key, None) for key in other_keys}
                        # New containers holding the same tensors (what TorchRL's step_mdp gives; the
                        # stats' container must not be next's: a partial reset updates the root in place).
                        out[STATS] = _new_tensordict({key: next_stats._get_str(key, None) for key in next_stats.keys()},
                                                     batch_size=next_stats.batch_size, device=next_stats.device)
                        out[group] = _new_tensordict(entries, batch_size=agents.batch_size, device=agents.device)
                        return _new_tensordict(out, batch_size=tensordict.batch_size, device=tensordict.device)
            return general()(tensordict)

        return step_mdp

    def step_and_maybe_reset(self, tensordict: TensorDictBase) -> tuple[TensorDictBase, TensorDictBase]:
        """TorchRL's ``step_and_maybe_reset`` (what collectors and a plain loop call), with a lean path for
        the plain case: a TensorDict of this env's batch and device without ``"next"`` or ``"_step"``
        entries, no ``env.compile()``, no post-``step_mdp`` hooks, no native auto-reset and no type checks.
        Then it runs what TorchRL's would (``_step``, the ``"next"`` entry, :attr:`_step_mdp`, the done
        test and the partial ``reset``) without its generic per-call checks (~10 % of a step at
        ``num_envs=1``, ``benchmarks/README.md``); anything else goes to TorchRL's. Tested equal to
        TorchRL's through episode ends (``tests/test_small_batch.py``)."""
        if (type(tensordict) is not TensorDict or self.run_type_checks or self._post_step_mdp_hooks is not None
                or "_compiled_step_and_maybe_reset" in self.__dict__
                or self.__dict__.get("_torchrl_native_autoreset", False)
                or tensordict.batch_size != self.batch_size or tensordict.device != self.device):
            return super().step_and_maybe_reset(tensordict)
        names = _entry_names(tensordict)
        if "next" in names or "_step" in names:
            return super().step_and_maybe_reset(tensordict)
        tensordict._set_str("next", self._step(tensordict), validated=True, inplace=False)
        tensordict_ = self._step_mdp(tensordict)
        done = tensordict_._get_str("done", None)
        if done is not None and bool(done.any()):
            tensordict_._set_str("_reset", done.clone(), validated=True, inplace=False)
            tensordict_ = self.reset(tensordict_, select_reset_only=True)
        return tensordict, tensordict_

    # ------------------------------------------------------------------ the lean path (no TensorDict)
    def restart(self) -> dict:
        """Fresh warehouses for all ``B`` envs; returns what :meth:`_make_observe` observes
        (``{"observation", "action_mask"?, "state"?}``, tensors ``[B, ...]``)."""
        self._state = self._initial_state(self.num_envs)
        return self._observe(self._state)

    def advance(self, actions: torch.Tensor, global_state: bool = True) -> tuple[dict, NamedTuple]:
        """One step of all ``B`` envs: ``(observed, info)`` as :meth:`_transition` returns them.

        ``global_state=False``: ``observed`` may lack ``"state"`` (an eager step skips it; what a
        PettingZoo adapter asks for, computing it only when ``state()`` is called).

        ``actions`` must already be valid (int64 on the env's device, the action spec's shape and
        range): this is the unchecked core of ``step``, for callers that checked them (``step`` via
        :meth:`_checked_actions`, the PettingZoo adapters per agent). Needs :meth:`restart` or
        ``reset`` first. No automatic reset: a truncated env keeps counting until it is reset.
        """
        if self._state is None:
            raise RuntimeError("advance() needs a state: call restart() or reset() first")
        observe = None if global_state else self._observe_without_state
        self._state, info, observed = self._transition(self._state, actions, self._step_draws(), observe)
        return observed, info

    def _checked_actions(self, actions: Any) -> torch.Tensor:
        """``actions`` as int64 on the env's device if the action spec holds them, else ValueError naming
        the expected shape, dtype or valid range.

        The valid range is the action spec's (``Categorical.n``, ``MultiCategorical.nvec``), so it is
        defined once. The shape is compared exactly first: the spec's ``is_in`` broadcasts (it lets
        extra leading dimensions through) and raises on a one-hot layout. Integer dtypes other than
        int64 are accepted and converted. For one categorical action per agent the range is checked
        with one ``torch.aminmax`` instead of ``Categorical.is_in``: at ``[4096, 2]`` actions on one CPU
        thread ``is_in`` took ~0.55 ms, a masked compare-and-any ~0.28 ms and ``aminmax`` ~0.10 ms,
        and this check runs every step (~20 ms for tiny-2ag at that batch). With message bits
        (``MultiCategorical``) the spec's ``is_in`` checks each component against its own bound.
        """
        spec = self._action_spec_leaf
        key = f"({self.group!r}, 'action')"
        expected = tuple(spec.shape)
        if not isinstance(actions, torch.Tensor):
            raise ValueError(f"{key} must be a tensor of shape {list(expected)}, got {type(actions).__name__}")
        if tuple(actions.shape) != expected:
            names = "[num_envs, n_agents" + (", 1 + msg_bits]" if len(expected) == 3 else "]")
            hint = " (one-hot actions are not accepted: pass action indices)" \
                if actions.shape[-1:] == (len(self.action_enum),) else ""
            raise ValueError(f"{key} must have shape {list(expected)} = {names}, got {list(actions.shape)}{hint}")
        if actions.dtype == torch.bool or actions.is_floating_point() or actions.is_complex():
            raise ValueError(f"{key} must hold integers (int64), got dtype {actions.dtype}")
        actions = actions.to(device=self.device, dtype=torch.int64)
        if not isinstance(spec, MultiCategorical) and actions.numel() <= 64:
            values = actions.view(-1).tolist()  # a few actions: two tensor ops fewer than aminmax's five
            valid = min(values) >= 0 and max(values) < spec.space.n
        elif not isinstance(spec, MultiCategorical):  # (a MultiCategorical is a Categorical too)
            low, high = torch.aminmax(actions)
            valid = bool((low >= 0) & (high < spec.space.n))
        else:
            valid = bool(spec.is_in(actions))
        if not valid:
            high = spec.nvec if isinstance(spec, MultiCategorical) else spec.space.n
            bad = (actions < 0) | (actions >= high)
            names = ", ".join(f"{action.value}={action.name}" for action in self.action_enum)
            bits = " and message bits 0/1" if isinstance(spec, MultiCategorical) else ""
            raise ValueError(f"{key} out of range: got values {actions[bad][:5].tolist()}; valid actions are "
                             f"0..{len(self.action_enum) - 1} ({names}){bits}")
        return actions

    def _set_seed(self, seed: int | None) -> None:
        self._generator.manual_seed(int(draw_seed() if seed is None else seed) % (2**63))

    # ------------------------------------------------------------------ state access
    def get_state(self) -> TensorDict:
        """The full simulator state as a TensorDict of batch ``[B]`` (copies; the fields are the family's)."""
        return self._state_to_tensordict(self._current_state("get_state()"))

    def set_state(self, state: TensorDictBase) -> TensorDict:
        """Replace the state of all ``B`` environments and return their observations (as ``reset`` does).
        Raises ValueError naming the problem for an inconsistent state."""
        self._state = self._state_from_tensordict(state)
        return self._output(self._observe(self._state))

    def _current_state(self, caller: str) -> NamedTuple:
        if self._state is None:
            raise RuntimeError(f"{caller} needs a state: call reset() first")
        return self._state

    def _one_env_state(self, env_index: int) -> NamedTuple:
        """The state of environment ``env_index`` alone (batch 1; negative indices count from the end):
        what a renderer draws, without converting the whole batch."""
        state = self._current_state("render()")
        env_index = index_in("env_index", env_index, self.num_envs, negative=True)
        return type(state)(*(field[env_index:env_index + 1] for field in state))

    # ------------------------------------------------------------------ what other TorchRL code reads
    @property
    def group_map(self) -> dict[str, list[str]]:
        """``{"agents": ["agent_0", ..., "agent_<n-1>"]}``: TorchRL's ``MarlGroupMapType.ALL_IN_ONE_GROUP``
        map, agent ``i`` being index ``i`` of the group's ``n`` dimension (a new dict each call)."""
        return all_in_one_group(self.group, numbered_agents(self.n_agents))

    @property
    def max_steps(self) -> int | None:
        """The episode's time limit in steps, ``config.max_steps`` (read-only; None: no time limit)."""
        return self.config.max_steps

    @max_steps.setter
    def max_steps(self, value: object) -> None:
        raise read_only("max_steps", f"build a new env with max_steps={value!r} (it is part of env.config)")

    @property
    def info_keys(self) -> tuple[tuple[str, str], ...]:
        """The observation-spec keys that are per-step counters, not observations: ``("stats", name)`` for
        each of :attr:`stat_keys` (why they stay in the observation spec, and how a consumer excludes
        them: :mod:`~warehouse_marl.envs.interop`)."""
        return stats_keys(self.stat_keys)
