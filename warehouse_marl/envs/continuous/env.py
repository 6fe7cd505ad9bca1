"""The continuous LIDAR warehouse as a natively batched TorchRL environment.

Keys (``B = num_envs``, ``n`` robots, ``D`` per-robot observation size, see
:mod:`~warehouse_marl.envs.continuous.observations` for the offsets):

==============================  ======================  ==========================================
key                             shape / dtype           meaning
==============================  ======================  ==========================================
("agents", "observation")       [B, n, D] float32       LIDAR + own state + target (D = 48), or the
                                                        paper's 36 values
("agents", "action")            [B, n] int64            NOOP, FORWARD, BACKWARD, TURN_LEFT,
                                                        TURN_RIGHT, PICKUP_DROP
("agents", "action_mask")       [B, n, 6] bool          only with ``action_mask=True``
("agents", "reward")            [B, n, 1] float32
"done"/"terminated"/"truncated" [B, 1] bool             the decision limit is a *truncation*
"state"                         [B, 8n + 4P] float32    robots and packages (``include_state=True``)
("stats", "deliveries")         [B, 1] int64            requested packages delivered this step
("stats", "collisions")         [B, 1] int64            robots whose move was blocked this step
==============================  ======================  ==========================================
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from warehouse_marl.envs.arguments import batch_size
from warehouse_marl.envs.continuous import dynamics
from warehouse_marl.envs.continuous.config import ContinuousWarehouseConfig, make_config
from warehouse_marl.envs.continuous.layout import make_layout
from warehouse_marl.envs.continuous.observations import Observer
from warehouse_marl.envs.continuous.state_io import state_from_tensordict, state_to_tensordict
from warehouse_marl.envs.continuous.types import N_ACTIONS, Action, ContinuousState

STAT_KEYS = ("deliveries", "collisions")


def _private_code(fn: Callable) -> Callable:
    """A copy of ``fn`` with its own code object, so each env instance gets its own torch.compile cache
    (instances differ in layout and batch size; a shared code object would exhaust the recompile budget)."""
    return types.FunctionType(fn.__code__.replace(), fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)


class ContinuousWarehouseEnv(EnvBase):
    """A batch of ``num_envs`` continuous warehouses with LIDAR robots, stepped together as tensors.

    Args:
        task: ``"default"``, ``"paper-observations"``, ``"large-16"`` or None (default).
        num_envs: batch size ``B``.
        device: where state and outputs live.
        seed: seed of the env's own generator (default: drawn from torch's global RNG).
        include_state: emit the global ``"state"``.
        action_mask: emit ``("agents", "action_mask")`` (PICKUP_DROP only when it can do something).
        compile_dynamics: ``torch.compile`` the pure step (faster at large batches; compiles for a while).
        **overrides: any :class:`~warehouse_marl.envs.continuous.config.ContinuousWarehouseConfig` field.

    Example:
        >>> env = ContinuousWarehouseEnv(num_envs=1024, seed=0)
        >>> td = env.reset()
        >>> td["agents", "action"] = torch.randint(0, 6, (1024, 3))
        >>> td = env.step(td)
    """

    def __init__(self, task: str | None = "default", *, num_envs: int = 1, device: str | torch.device = "cpu",
                 seed: int | None = None, include_state: bool = True, action_mask: bool = False,
                 compile_dynamics: bool = False, **overrides: Any):
        config = make_config(task, **overrides)
        super().__init__(device=device, batch_size=batch_size(num_envs))
        self.task = task or "default"
        self.config: ContinuousWarehouseConfig = config
        self.num_envs, self.n_agents = num_envs, config.n_robots
        self.include_state, self.emit_action_mask = include_state, action_mask
        self.layout = make_layout(config, self.device)
        self.rules = dynamics.Rules.from_config(config)
        self.observer = Observer(config, self.layout, self.rules)
        self._generator = torch.Generator(device=self.device)
        self._state: ContinuousState | None = None
        self._transition = self._make_transition()
        if compile_dynamics:
            options = {"cpp.simdlen": None} if self.device.type == "cpu" else None
            self._transition = torch.compile(_private_code(self._transition), dynamic=False, options=options)
        self._make_specs()
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_())
        self.set_seed(seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        B, n, device = self.num_envs, self.n_agents, self.device
        low, high = self.observer.observation_bounds()
        agents: dict[str, Any] = {"observation": Bounded(low.expand(B, n, -1).clone(), high.expand(B, n, -1).clone(),
                                                         shape=(B, n, low.numel()), device=device)}
        if self.emit_action_mask:
            agents["action_mask"] = Categorical(n=2, shape=(B, n, N_ACTIONS), dtype=torch.bool, device=device)
        observation: dict[str, Any] = {"agents": Composite(agents, shape=(B, n), device=device)}
        if self.include_state:
            observation["state"] = Bounded(-1.0, 1.0, shape=(B, self.observer.state_size), device=device)
        observation["stats"] = Composite({key: Unbounded(shape=(B, 1), dtype=torch.int64, device=device)
                                          for key in STAT_KEYS}, shape=(B,), device=device)
        self.full_observation_spec = Composite(observation, shape=(B,), device=device)
        self.full_action_spec = Composite({"agents": Composite(
            {"action": Categorical(n=N_ACTIONS, shape=(B, n), dtype=torch.int64, device=device)},
            shape=(B, n), device=device)}, shape=(B,), device=device)
        self.full_reward_spec = Composite({"agents": Composite(
            {"reward": Unbounded(shape=(B, n, 1), device=device)}, shape=(B, n), device=device)},
            shape=(B,), device=device)
        self.full_done_spec = Composite({key: Categorical(n=2, shape=(B, 1), dtype=torch.bool, device=device)
                                         for key in ("done", "terminated", "truncated")}, shape=(B,), device=device)

    # ------------------------------------------------------------------ dynamics
    def _make_observe(self) -> Callable[[ContinuousState], dict]:
        observer, include_state, action_mask = self.observer, self.include_state, self.emit_action_mask

        def observe(state: ContinuousState) -> dict:
            out = {"observation": observer.observe(state)}
            if action_mask:
                out["action_mask"] = observer.action_mask(state)
            if include_state:
                out["state"] = observer.global_state(state)
            return out

        return observe

    def _make_transition(self) -> Callable:
        layout, rules, observe = self.layout, self.rules, self._make_observe()

        def transition(state: ContinuousState, actions: torch.Tensor, draw: torch.Tensor):
            state, info = dynamics.transition(layout, rules, state, actions, draw)
            return state, info, observe(state)

        return transition

    def _output(self, observed: dict, info: dynamics.StepInfo | None = None) -> TensorDict:
        B, n, device = self.num_envs, self.n_agents, self.device
        agents = {"observation": observed["observation"]}
        if "action_mask" in observed:
            agents["action_mask"] = observed["action_mask"]
        if info is not None:
            agents["reward"] = info.reward.unsqueeze(-1)
            truncated = info.truncated.unsqueeze(-1)
            stats = {"deliveries": info.deliveries.unsqueeze(-1), "collisions": info.collisions.unsqueeze(-1)}
        else:
            truncated = torch.zeros(B, 1, dtype=torch.bool, device=device)
            stats = {key: torch.zeros(B, 1, dtype=torch.int64, device=device) for key in STAT_KEYS}
        out = {"agents": TensorDict(agents, batch_size=(B, n), device=device), "done": truncated,
               "terminated": torch.zeros_like(truncated), "truncated": truncated.clone(),
               "stats": TensorDict(stats, batch_size=(B,), device=device)}
        if "state" in observed:
            out["state"] = observed["state"]
        return TensorDict(out, batch_size=(B,), device=device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        if self._state is None or reset is None or bool(reset.all()):
            self._state = dynamics.initial_state(self.layout, self.rules, self.num_envs, self._generator)
        else:
            env_ids = reset.view(-1).nonzero().squeeze(-1)
            if env_ids.numel():
                fresh = dynamics.initial_state(self.layout, self.rules, env_ids.numel(), self._generator)
                self._state = ContinuousState(*(old.index_copy(0, env_ids, new) for old, new in zip(self._state, fresh)))
        return self._output(self._make_observe()(self._state))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = self._checked_actions(tensordict.get(("agents", "action"), None))
        draw = torch.rand(self.num_envs, self.config.n_packages, generator=self._generator, device=self.device)
        self._state, info, observed = self._transition(self._state, actions, draw)
        return self._output(observed, info)

    def _checked_actions(self, actions: Any) -> torch.Tensor:
        expected = (self.num_envs, self.n_agents)
        if not isinstance(actions, torch.Tensor):
            raise ValueError(f"('agents', 'action') must be a tensor of shape {list(expected)}, got "
                             f"{type(actions).__name__}")
        if tuple(actions.shape) != expected:
            hint = " (one-hot actions are not accepted: pass action indices)" if actions.shape[-1:] == (N_ACTIONS,) \
                else ""
            raise ValueError(f"('agents', 'action') must have shape {list(expected)} = [num_envs, n_robots], got "
                             f"{list(actions.shape)}{hint}")
        if actions.dtype == torch.bool or actions.is_floating_point() or actions.is_complex():
            raise ValueError(f"('agents', 'action') must hold integers (int64), got dtype {actions.dtype}")
        actions = actions.to(device=self.device, dtype=torch.int64)
        bad = (actions < 0) | (actions >= N_ACTIONS)
        if bool(bad.any()):
            names = ", ".join(f"{action.value}={action.name}" for action in Action)
            raise ValueError(f"('agents', 'action') out of range: got values {actions[bad][:5].tolist()}; valid "
                             f"actions are 0..{N_ACTIONS - 1} ({names})")
        return actions

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_())
        self._generator.manual_seed(int(seed) % (2**63))

    # ------------------------------------------------------------------ state access
    def get_state(self) -> TensorDict:
        """The full simulator state as a TensorDict of batch ``[B]`` (copies).

        Fields: ``robot_pos`` [B, n, 2] (metres); ``robot_heading`` [B, n] (radians, counter-clockwise
        from +x, in [-pi, pi)); ``robot_velocity`` [B, n, 2] (m/s); ``robot_carrying`` [B, n] (package
        index, -1 if none); ``package_pos`` [B, P, 2]; ``request_queue`` [B, R]; ``step_count`` [B].
        """
        if self._state is None:
            raise RuntimeError("get_state() needs a state: call reset() first")
        return state_to_tensordict(self._state)

    def set_state(self, state: TensorDictBase) -> TensorDict:
        """Replace the state of all ``B`` environments and return their observations (as ``reset`` does).

        ``state`` holds the fields of :meth:`get_state` (``robot_velocity`` optional, default zero).
        Raises ValueError naming the problem for inconsistent states (robots overlapping, off the
        floor or inside a shelf, a carried package away from its carrier, a repeated request, ...).
        """
        self._state = state_from_tensordict(self.layout, self.rules, state, self.num_envs, self.device)
        return self._output(self._make_observe()(self._state))

    # ------------------------------------------------------------------ rendering
    def render(self, env_index: int = 0, pixels_per_metre: int = 32, lidar: bool = True):
        """A top-down RGB image ``[H, W, 3]`` uint8 of environment ``env_index`` (numpy, no display);
        ``lidar=True`` draws the LIDAR rays."""
        from warehouse_marl.envs.continuous.render import render_state

        if self._state is None:
            raise RuntimeError("render() needs a state: call reset() first")
        if not -self.num_envs <= env_index < self.num_envs:
            raise ValueError(f"env_index must be in 0..{self.num_envs - 1}, got {env_index}")
        env_index %= self.num_envs
        one = ContinuousState(*(field[env_index:env_index + 1] for field in self._state))
        return render_state(self.config, self.layout, self.observer, one, pixels_per_metre=pixels_per_metre,
                            lidar_rays=lidar)

    def __repr__(self) -> str:
        config = self.config
        return (f"{type(self).__name__}(task={self.task!r}, num_envs={self.num_envs}, n_robots={config.n_robots}, "
                f"floor={config.width}x{config.height}, device={self.device})")
