"""RWARE as a natively batched TorchRL environment.

Keys (``B = num_envs``, ``n`` agents):

==============================  ======================  ==========================================
key                             shape / dtype           meaning
==============================  ======================  ==========================================
("agents", "observation")       [B, n, D] float32       FLATTENED (D = 71 for sensor_range 1);
                                                        IMAGE [B, n, C, k, k]; IMAGE_DICT and DICT
                                                        are nested (see ``observation_spec``)
("agents", "action")            [B, n] int64            NOOP, FORWARD, LEFT, RIGHT, TOGGLE_LOAD;
                                                        [B, n, 1 + msg_bits] with message bits
("agents", "action_mask")       [B, n, 5] bool          only with ``action_mask=True``
("agents", "reward")            [B, n, 1] float32
"done"/"terminated"/"truncated" [B, 1] bool             time/inactivity limits are *truncations*
"state"                         [B, 6, H, W] uint8      shelves, requests, agents, heading + 1,
                                                        load, goals (``include_state=True``);
                                [B, 6HW] float32        the same, flattened (``state_format="flat"``)
("stats", ...)                  [B, 1] int64            per-step deliveries, blocked_moves,
                                                        idle_agents, chain_ties
==============================  ======================  ==========================================

The reference reports the time limit as ``terminated``; here it is ``truncated`` (RWARE has no
terminal states), so value bootstrapping through the limit is correct by default.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, MultiCategorical, TensorSpec, Unbounded

from warehouse_marl.envs.batched import BatchedWarehouseEnv, private_code
from warehouse_marl.envs.interop import StateFormat, check_render_mode, check_state_format
from warehouse_marl.envs.rware import dynamics
from warehouse_marl.envs.rware.config import WarehouseConfig, make_config
from warehouse_marl.envs.rware.geometry import Geometry
from warehouse_marl.envs.rware.observations import FlatStateObservationBuilder, ObservationBuilder
from warehouse_marl.envs.rware.one_env import MAX_AGENTS, OneEnvFlatObservation, OneEnvGlobalState, OneEnvStep
from warehouse_marl.envs.rware.render import render_state
from warehouse_marl.envs.rware.state_io import state_from_tensordict, state_to_tensordict
from warehouse_marl.envs.rware.types import (
    N_ACTIONS,
    STATE_CHANNELS,
    Action,
    ImageLayer,
    ObservationType,
    WarehouseState,
)

STAT_KEYS = ("deliveries", "blocked_moves", "idle_agents", "chain_ties")
# Up to this many envs ``compile_dynamics`` compiles the whole step as one graph: measured faster than
# the two-graph form at 16 and 64 envs (1.9x, 1.5x; at 256 the loaded VM could not tell them apart).
WHOLE_STEP_MAX_BATCH = 64


class RwareEnv(BatchedWarehouseEnv):
    """A batch of ``num_envs`` robotic warehouses stepped together as tensors.

    Args:
        task: an rware task id (``"tiny-2ag"``, ``"rware-small-4ag-hard-v2"``, ...) or None for the
            default parameters (tiny-2ag).
        num_envs: batch size ``B``.
        device: where state and outputs live (``"cpu"`` or ``"cuda"``).
        seed: seed of the environment's own generator (default: drawn from torch's global RNG).
        include_state: emit the global ``"state"`` grid (for mixers / centralised critics).
        action_mask: emit ``("agents", "action_mask")``.
        compile_dynamics: ``torch.compile`` the pure step. Up to ``WHOLE_STEP_MAX_BATCH`` (64) envs the
            whole step and its observation are one graph; above, the move planning and the observation
            are two graphs with the grid writes and deliveries eager between them (in place, which
            large batches need). Off by default, because the first step compiles: at 16 envs on the
            loaded 2-core VM the compiled step ran ~2.5x the eager one's rate (saving ~1.5 ms a step at
            the quiet machine's rates) after a first step of 23-74 s cold and 5-7 s warm (inductor's
            on-disk cache), so it pays for itself after ~1.5-5 x 10^4 steps cold and ~4 x 10^3 warm:
            long training runs, not an evaluation, a GIF or a debug session (``benchmarks/README.md``).
            Without it, one warehouse on the CPU (``num_envs=1``, at most ``one_env.MAX_AGENTS``
            agents) steps on Python ints (:mod:`~warehouse_marl.envs.rware.one_env`), which is faster
            there than any compiled graph.
        state_format: ``"grid"`` (the ``[B, 6, H, W]`` uint8 channels) or ``"flat"`` (the same values as one
            float32 vector ``[B, 6HW]``, what an MLP mixer or critic takes as it is):
            :class:`~warehouse_marl.envs.interop.StateFormat`.

    Attributes:
        replacement_draws: optional callable returning ``[B, G]`` uniforms in ``[0, 1)`` for the
            next step's request replacements (the ``k``-th delivery uses column ``k``); None uses
            the env's own generator. Lets another simulator's random stream be replayed, as the
            parity tests do with rware's numpy RNG.
        **overrides: any reference parameter (``n_agents``, ``layout``, ``reward_type="global"``,
            ``observation_type="image"``, ...), see :class:`~warehouse_marl.envs.rware.config.WarehouseConfig`.

    Example:
        >>> env = RwareEnv("tiny-2ag", num_envs=1024, seed=0)
        >>> td = env.reset()
        >>> td["agents", "action"] = torch.randint(0, 5, (1024, 2))
        >>> td = env.step(td)
    """

    stat_keys = STAT_KEYS
    action_enum = Action
    state_formats = (StateFormat.grid, StateFormat.flat)

    def __init__(self, task: str | None = "tiny-2ag", *, num_envs: int = 1, device: str | torch.device = "cpu",
                 seed: int | None = None, include_state: bool = True, action_mask: bool = False,
                 compile_dynamics: bool = False, state_format: StateFormat | str = StateFormat.grid,
                 **overrides: Any):
        state_format = check_state_format(state_format, self.state_formats, "RWARE")
        config = make_config(task, **overrides)
        super().__init__(num_envs=num_envs, device=device, include_state=include_state, action_mask=action_mask)
        self.state_format = state_format
        self.task = task
        self.config: WarehouseConfig = config
        self.layout = config.floor_plan
        self.n_agents = config.n_agents
        self.geometry = Geometry(self.layout, config.sensor_range, self.device)
        self.rules = dynamics.Rules(
            n_agents=config.n_agents, n_shelves=self.layout.n_shelves,
            request_queue_size=config.request_queue_size, msg_bits=config.msg_bits,
            reward_type=config.reward_type, max_steps=config.max_steps,
            max_inactivity_steps=config.max_inactivity_steps,
        )
        builder = FlatStateObservationBuilder if self.state_format == StateFormat.flat else ObservationBuilder
        self.observer = builder(
            self.geometry, config.n_agents, self.layout.n_shelves, config.msg_bits,
            config.normalised_coordinates, config.image_observation_layers, config.image_observation_directional,
        )
        self.replacement_draws: Callable[[], torch.Tensor] | None = None
        # One warehouse, eager, on the CPU: the rules on Python ints (one_env.py says why, measured).
        self._one_env_step = OneEnvStep(self.geometry, self.rules) if (
            num_envs == 1 and self.device.type == "cpu" and not compile_dynamics
            and config.n_agents <= MAX_AGENTS) else None
        self._plan, self._observe_step = self._make_phases()
        self._whole_step: Callable | None = None
        if compile_dynamics:
            # Inner loops over n_agents (often 2) vectorise badly; the kernels are gather-bound.
            # Indices are valid by construction, so the per-gather bounds checks are dropped.
            options = {"cpp.simdlen": 1, "assert_indirect_indexing": False} if self.device.type == "cpu" else None
            if num_envs <= WHOLE_STEP_MAX_BATCH:
                # A small batch pays the graph's per-call wrapper, not its arithmetic: one graph, and
                # without inductor's input size asserts and dynamo's non-tensor guards. Both are safe
                # here: the graph is private to this env, its tensor inputs (the env's own state, checked
                # actions, draws) keep their guards on shape, stride and dtype, and what else it reads
                # (the closure's tables and rules) never changes.
                small = dict(options or {}, size_asserts=False, alignment_asserts=False, scalar_asserts=False,
                             guard_filter_fn=torch.compiler.keep_tensor_guards_unsafe)
                self._whole_step = torch.compile(private_code(self._make_whole_step()), dynamic=False,
                                                 fullgraph=True, options=small)
            else:
                self._plan = torch.compile(private_code(self._plan), dynamic=False, options=options)
                self._observe_step = torch.compile(private_code(self._observe_step), dynamic=False, options=options)
        self._finish_setup(seed)

    @property
    def episode_limit(self) -> int | None:
        """The step at which every episode is cut (``max_steps``, else ``max_inactivity_steps`` as the
        longest an episode without deliveries lasts); None when neither limit is set."""
        return self.config.max_steps or self.config.max_inactivity_steps

    # ------------------------------------------------------------------ specs
    def _state_spec(self) -> TensorSpec:
        if self.state_format == StateFormat.flat:
            size = len(STATE_CHANNELS) * self.layout.height * self.layout.width
            return Bounded(0.0, 4.0, shape=(self.num_envs, size), dtype=torch.float32, device=self.device)
        return Bounded(0, 4, shape=(self.num_envs, len(STATE_CHANNELS), self.layout.height, self.layout.width),
                       dtype=torch.uint8, device=self.device)

    def _agent_action_spec(self) -> TensorSpec:
        msg_bits = self.config.msg_bits
        if not msg_bits:
            return super()._agent_action_spec()
        return MultiCategorical(nvec=[N_ACTIONS] + [2] * msg_bits, shape=(self.num_envs, self.n_agents, 1 + msg_bits),
                                dtype=torch.int64, device=self.device)

    def _agent_observation_spec(self) -> TensorSpec:
        B, n, device = self.num_envs, self.n_agents, self.device
        config, observer = self.config, self.observer
        obs_type = config.observation_type
        if obs_type == ObservationType.FLATTENED:
            # Coordinates (or 0..1 when normalised), flags and one-hots: bounded, so replay can store
            # them compactly when they are integers.
            high = 1.0 if config.normalised_coordinates else float(max(self.layout.height, self.layout.width, 2) - 1)
            return Bounded(0.0, high, shape=(B, n, observer.flat_size), device=device)
        side, k = observer.side, observer.window_size
        layers = config.image_observation_layers
        high = torch.tensor([4.0 if layer == ImageLayer.AGENT_DIRECTION else 1.0 for layer in layers])
        high = high.view(-1, 1, 1).expand(len(layers), side, side).expand(B, n, len(layers), side, side)
        image = Bounded(torch.zeros_like(high), high.clone(), shape=high.shape, device=device)
        if obs_type == ObservationType.IMAGE:
            return image
        if obs_type == ObservationType.IMAGE_DICT:
            return Composite({"image": image, "features": Unbounded(shape=(B, n, 6), device=device)},
                             shape=(B, n), device=device)
        location_dtype = torch.float32 if config.normalised_coordinates else torch.int64
        long = torch.int64
        own = Composite({
            "location": Unbounded(shape=(B, n, 2), dtype=location_dtype, device=device),
            "carrying_shelf": Categorical(2, shape=(B, n, 1), dtype=long, device=device),
            "direction": Categorical(4, shape=(B, n), dtype=long, device=device),
            "on_highway": Categorical(2, shape=(B, n, 1), dtype=long, device=device),
        }, shape=(B, n), device=device)
        sensors = {
            "has_agent": Categorical(2, shape=(B, n, k), dtype=long, device=device),
            "direction": Categorical(4, shape=(B, n, k), dtype=long, device=device),
            "has_shelf": Categorical(2, shape=(B, n, k), dtype=long, device=device),
            "shelf_requested": Categorical(2, shape=(B, n, k), dtype=long, device=device),
        }
        if config.msg_bits:
            sensors["local_message"] = Bounded(0.0, 1.0, shape=(B, n, k, config.msg_bits), device=device)
        return Composite({"self": own, "sensors": Composite(sensors, shape=(B, n), device=device)},
                         shape=(B, n), device=device)

    # ------------------------------------------------------------------ dynamics
    def _make_phases(self) -> tuple[Callable, Callable]:
        """The two phases that ``compile_dynamics`` compiles above ``WHOLE_STEP_MAX_BATCH`` envs: the move
        planning and the observation. The deliveries in between (:func:`~warehouse_marl.envs.rware.dynamics.settle`) stay eager: their
        number of rounds depends on the data, and their tensors are ``[B, goals]`` and ``[B, requests]``."""
        geometry, rules = self.geometry, self.rules

        def plan(state: WarehouseState, actions: torch.Tensor) -> dynamics.MovePlan:
            return dynamics.plan_moves(geometry, rules, state, actions)

        return plan, self._make_observe()

    def _make_whole_step(self) -> Callable:
        """The whole step as one pure function for one compiled graph (``compile_dynamics`` at small
        batches): planning, the grid update on copies of the grid caches, the deliveries in their static
        number of rounds and the observation."""
        geometry, rules, observe = self.geometry, self.rules, self._make_observe()

        def whole_step(state: WarehouseState, actions: torch.Tensor, draw: torch.Tensor):
            plan = dynamics.plan_moves(geometry, rules, state, actions)
            state = state._replace(agent_grid=state.agent_grid.clone(), shelf_grid=state.shelf_grid.clone(),
                                   shelf_cell=state.shelf_cell.clone())
            state = dynamics.apply_moves(geometry, rules, state, plan)
            state, info = dynamics.settle(geometry, rules, state, plan, draw)
            return state, info, observe(state)

        return whole_step

    def _transition(self, state: WarehouseState, actions: torch.Tensor, draw: torch.Tensor,
                    observe: Callable | None = None):
        """One step: the pure planning phase, the in-place grid update, the settling phase, the observation
        (``observe``, e.g. the adapters' one without the global state, else the env's own)."""
        if self._whole_step is not None:
            return self._whole_step(state, actions, draw)
        if self._one_env_step is not None:
            state, info = self._one_env_step(state, actions, draw)
            return state, info, (observe or self._observe_step)(state)
        plan = self._plan(state, actions)
        state = dynamics.apply_moves(self.geometry, self.rules, state, plan)
        state, info = dynamics.settle(self.geometry, self.rules, state, plan, draw)
        return state, info, (observe or self._observe_step)(state)

    def _make_observation(self) -> Callable[[WarehouseState], Any]:
        observer, obs_type = self.observer, self.config.observation_type
        if obs_type == ObservationType.FLATTENED:
            return observer.flattened if self._one_env_step is None else OneEnvFlatObservation(observer)
        if obs_type == ObservationType.IMAGE:
            return observer.image
        if obs_type == ObservationType.IMAGE_DICT:
            return lambda state: {"image": observer.image(state), "features": observer.image_features(state)}
        return observer.dictionary

    def _make_global_state(self) -> Callable[[WarehouseState], torch.Tensor]:
        if self._one_env_step is None:
            return self.observer.global_state
        grid = OneEnvGlobalState(self.observer)
        if self.state_format == StateFormat.flat:
            return lambda state: FlatStateObservationBuilder.flatten_grid(grid(state))
        return grid

    def _initial_state(self, batch: int) -> WarehouseState:
        # Draw in chunks so that huge layouts at large batch sizes stay within memory.
        per_env = self.geometry.map_cells.numel() + self.layout.n_shelves
        chunk = max(1, (1 << 24) // per_env)
        parts = [dynamics.initial_state(self.geometry, self.rules, min(chunk, batch - start), self._generator)
                 for start in range(0, batch, chunk)]
        if len(parts) == 1:
            return parts[0]
        return WarehouseState(*(torch.cat(fields) for fields in zip(*parts)))

    def _step_draws(self) -> torch.Tensor:
        if self.replacement_draws is not None:
            return self.replacement_draws().to(self.device)
        return torch.rand(self.num_envs, self.geometry.goal_cells.numel(), generator=self._generator,
                          device=self.device)

    # ------------------------------------------------------------------ state access
    def get_state(self) -> TensorDict:
        """The full simulator state as a TensorDict of batch ``[B]`` (copies).

        Fields: ``agent_pos`` [B, n, 2] (x, y); ``agent_dir`` [B, n] (UP=0, DOWN=1, LEFT=2,
        RIGHT=3); ``agent_carrying`` [B, n] (shelf index in the reference's order, -1 if none);
        ``shelf_pos`` [B, S, 2] (x, y); ``request_queue`` [B, R]; ``step_count`` [B];
        ``inactive_steps`` [B]; ``agent_has_delivered`` [B, n]; ``agent_message`` [B, n, msg_bits].
        """
        return super().get_state()

    def set_state(self, state: TensorDictBase) -> TensorDict:
        """Replace the state of all ``B`` environments and return their observations.

        ``state`` holds at least the fields documented in :meth:`get_state` except
        ``inactive_steps``, ``agent_has_delivered`` and ``agent_message``, which default to zero.
        Raises ValueError for inconsistent states (agents sharing a cell, a carried shelf away from
        its carrier, a repeated request, coordinates outside the map, ...).
        """
        return super().set_state(state)

    def _state_to_tensordict(self, state: WarehouseState) -> TensorDict:
        return state_to_tensordict(self.geometry, self.rules, state)

    def _state_from_tensordict(self, state: TensorDictBase) -> WarehouseState:
        return state_from_tensordict(self.geometry, self.rules, state, self.device)

    # ------------------------------------------------------------------ rendering
    def render(self, env_index: int = 0, cell_size: int = 24, *, mode: str = "rgb_array") -> np.ndarray:
        """An RGB image ``[H * cell_size + 1, W * cell_size + 1, 3]`` uint8 of environment ``env_index``
        (pure numpy: no pyglet, no display); ``mode`` is for gym/VMAS-style callers: ``"rgb_array"`` only."""
        check_render_mode(mode)
        one = self._one_env_state(env_index)
        return render_state(self.layout, state_to_tensordict(self.geometry, self.rules, one)[0], cell_size=cell_size)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(task={self.task!r}, num_envs={self.num_envs}, n_agents={self.n_agents}, "
                f"grid={self.layout.height}x{self.layout.width}, device={self.device})")
