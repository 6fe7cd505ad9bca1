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

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, TensorSpec

from warehouse_marl.envs.batched import BatchedWarehouseEnv, private_code
from warehouse_marl.envs.continuous import dynamics
from warehouse_marl.envs.continuous.config import ContinuousWarehouseConfig, make_config
from warehouse_marl.envs.continuous.layout import make_layout
from warehouse_marl.envs.continuous.observations import Observer
from warehouse_marl.envs.continuous.render import render_state
from warehouse_marl.envs.continuous.state_io import state_from_tensordict, state_to_tensordict
from warehouse_marl.envs.continuous.types import Action, ContinuousState
from warehouse_marl.envs.interop import StateFormat, check_render_mode, check_state_format

STAT_KEYS = ("deliveries", "collisions")


class ContinuousWarehouseEnv(BatchedWarehouseEnv):
    """A batch of ``num_envs`` continuous warehouses with LIDAR robots, stepped together as tensors.

    Args:
        task: ``"default"``, ``"paper-observations"``, ``"large-16"`` or None (default).
        num_envs: batch size ``B``.
        device: where state and outputs live.
        seed: seed of the env's own generator (default: drawn from torch's global RNG).
        include_state: emit the global ``"state"``.
        action_mask: emit ``("agents", "action_mask")`` (PICKUP_DROP only when it can do something).
        compile_dynamics: ``torch.compile`` the pure step (faster at large batches; compiles for a while).
        state_format: ``"flat"``, the only one: the state is one float32 vector already (accepted so that
            code written for RWARE's ``state_format="flat"`` runs here too).
        **overrides: any :class:`~warehouse_marl.envs.continuous.config.ContinuousWarehouseConfig` field.

    Example:
        >>> env = ContinuousWarehouseEnv(num_envs=1024, seed=0)
        >>> td = env.reset()
        >>> td["agents", "action"] = torch.randint(0, 6, (1024, 3))
        >>> td = env.step(td)
    """

    stat_keys = STAT_KEYS
    action_enum = Action

    def __init__(self, task: str | None = "default", *, num_envs: int = 1, device: str | torch.device = "cpu",
                 seed: int | None = None, include_state: bool = True, action_mask: bool = False,
                 compile_dynamics: bool = False, state_format: StateFormat | str = StateFormat.flat,
                 **overrides: Any):
        state_format = check_state_format(state_format, self.state_formats, "the continuous warehouse")
        config = make_config(task, **overrides)
        super().__init__(num_envs=num_envs, device=device, include_state=include_state, action_mask=action_mask)
        self.state_format = state_format
        self.task = task or "default"
        self.config: ContinuousWarehouseConfig = config
        self.n_agents = config.n_robots
        self.layout = make_layout(config, self.device)
        self.rules = dynamics.Rules.from_config(config)
        self.observer = Observer(config, self.layout, self.rules)
        self._rules_step = self._make_rules_step()
        self._compiled = compile_dynamics
        if compile_dynamics:
            options = {"cpp.simdlen": None} if self.device.type == "cpu" else None
            self._rules_step = torch.compile(private_code(self._rules_step), dynamic=False, options=options)
        self._finish_setup(seed)

    @property
    def episode_limit(self) -> int:
        """The decision at which every episode is cut (``max_steps``)."""
        return self.config.max_steps

    # ------------------------------------------------------------------ specs
    def _agent_observation_spec(self) -> TensorSpec:
        B, n = self.num_envs, self.n_agents
        low, high = self.observer.observation_bounds()
        return Bounded(low.expand(B, n, -1).clone(), high.expand(B, n, -1).clone(), shape=(B, n, low.numel()),
                       device=self.device)

    def _state_spec(self) -> TensorSpec:
        return Bounded(-1.0, 1.0, shape=(self.num_envs, self.observer.state_size), device=self.device)

    # ------------------------------------------------------------------ dynamics
    def _make_observation(self) -> Callable[[ContinuousState], torch.Tensor]:
        return self.observer.observe

    def _make_rules_step(self) -> Callable:
        layout, rules, observe = self.layout, self.rules, self._make_observe()

        def rules_step(state: ContinuousState, actions: torch.Tensor, draw: torch.Tensor):
            state, info = dynamics.transition(layout, rules, state, actions, draw)
            return state, info, observe(state)

        return rules_step

    def _transition(self, state: ContinuousState, actions: torch.Tensor, draws: torch.Tensor,
                    observe: Callable | None = None):
        if observe is not None and not self._compiled:
            state, info = dynamics.transition(self.layout, self.rules, state, actions, draws)
            return state, info, observe(state)
        return self._rules_step(state, actions, draws)

    def _initial_state(self, batch: int) -> ContinuousState:
        return dynamics.initial_state(self.layout, self.rules, batch, self._generator)

    def _step_draws(self) -> torch.Tensor:
        return torch.rand(self.num_envs, self.config.n_packages, generator=self._generator, device=self.device)

    # ------------------------------------------------------------------ state access
    def get_state(self) -> TensorDict:
        """The full simulator state as a TensorDict of batch ``[B]`` (copies).

        Fields: ``robot_pos`` [B, n, 2] (metres); ``robot_heading`` [B, n] (radians, counter-clockwise
        from +x, in [-pi, pi)); ``robot_velocity`` [B, n, 2] (m/s); ``robot_carrying`` [B, n] (package
        index, -1 if none); ``package_pos`` [B, P, 2]; ``request_queue`` [B, R]; ``step_count`` [B].
        """
        return super().get_state()

    def set_state(self, state: TensorDictBase) -> TensorDict:
        """Replace the state of all ``B`` environments and return their observations (as ``reset`` does).

        ``state`` holds the fields of :meth:`get_state` (``robot_velocity`` optional, default zero).
        Raises ValueError naming the problem for inconsistent states (robots overlapping, off the
        floor or inside a shelf, a carried package away from its carrier, a repeated request, ...).
        """
        return super().set_state(state)

    def _state_to_tensordict(self, state: ContinuousState) -> TensorDict:
        return state_to_tensordict(state)

    def _state_from_tensordict(self, state: TensorDictBase) -> ContinuousState:
        return state_from_tensordict(self.layout, self.rules, state, self.num_envs, self.device)

    # ------------------------------------------------------------------ rendering
    def render(self, env_index: int = 0, pixels_per_metre: int = 32, lidar: bool = True, *,
               mode: str = "rgb_array") -> np.ndarray:
        """A top-down RGB image ``[H, W, 3]`` uint8 of environment ``env_index`` (numpy, no display);
        ``lidar=True`` draws the LIDAR rays; ``mode`` is for gym/VMAS-style callers: ``"rgb_array"`` only."""
        check_render_mode(mode)
        return render_state(self.config, self.layout, self.observer, self._one_env_state(env_index),
                            pixels_per_metre=pixels_per_metre, lidar_rays=lidar)

    def __repr__(self) -> str:
        config = self.config
        return (f"{type(self).__name__}(task={self.task!r}, num_envs={self.num_envs}, n_robots={config.n_robots}, "
                f"floor={config.width}x{config.height}, device={self.device})")
