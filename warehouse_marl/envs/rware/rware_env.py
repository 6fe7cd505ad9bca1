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
                                                        load, goals (``include_state=True``)
("stats", ...)                  [B, 1] int64            per-step deliveries, blocked_moves,
                                                        idle_agents, chain_ties
==============================  ======================  ==========================================

The reference reports the time limit as ``terminated``; here it is ``truncated`` (RWARE has no
terminal states), so value bootstrapping through the limit is correct by default.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, MultiCategorical, Unbounded
from torchrl.envs import EnvBase

from warehouse_marl.envs.arguments import batch_size
from warehouse_marl.envs.rware import dynamics
from warehouse_marl.envs.rware.config import WarehouseConfig, make_config
from warehouse_marl.envs.rware.geometry import Geometry
from warehouse_marl.envs.rware.observations import ObservationBuilder
from warehouse_marl.envs.rware.state_io import state_from_tensordict, state_to_tensordict
from warehouse_marl.envs.rware.types import N_ACTIONS, STATE_CHANNELS, ImageLayer, ObservationType, WarehouseState

STAT_KEYS = ("deliveries", "blocked_moves", "idle_agents", "chain_ties")


def _private_code(fn: Callable) -> Callable:
    """A copy of ``fn`` with its own code object.

    torch.compile keeps its cache and recompile budget per code object; without this, every env
    instance (each a different layout or batch size) would recompile the same closure and soon
    exhaust the budget, silently falling back to eager.
    """
    return types.FunctionType(fn.__code__.replace(), fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)


class RwareEnv(EnvBase):
    """A batch of ``num_envs`` robotic warehouses stepped together as tensors.

    Args:
        task: an rware task id (``"tiny-2ag"``, ``"rware-small-4ag-hard-v2"``, ...) or None for the
            default parameters (tiny-2ag).
        num_envs: batch size ``B``.
        device: where state and outputs live (``"cpu"`` or ``"cuda"``).
        seed: seed of the environment's own generator (default: drawn from torch's global RNG).
        include_state: emit the global ``"state"`` grid (for mixers / centralised critics).
        action_mask: emit ``("agents", "action_mask")``.
        compile_dynamics: ``torch.compile`` the pure step (faster; a few seconds to compile).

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

    def __init__(self, task: str | None = "tiny-2ag", *, num_envs: int = 1, device: str | torch.device = "cpu",
                 seed: int | None = None, include_state: bool = True, action_mask: bool = False,
                 compile_dynamics: bool = False, **overrides: Any):
        config = make_config(task, **overrides)
        super().__init__(device=device, batch_size=batch_size(num_envs))
        self.task = task
        self.config: WarehouseConfig = config
        self.layout = config.floor_plan
        self.n_agents = config.n_agents
        self.num_envs = num_envs
        self.include_state = include_state
        self.emit_action_mask = action_mask
        self.geometry = Geometry(self.layout, config.sensor_range, self.device)
        self.rules = dynamics.Rules(
            n_agents=config.n_agents, n_shelves=self.layout.n_shelves,
            request_queue_size=config.request_queue_size, msg_bits=config.msg_bits,
            reward_type=config.reward_type, max_steps=config.max_steps,
            max_inactivity_steps=config.max_inactivity_steps,
        )
        self.observer = ObservationBuilder(
            self.geometry, config.n_agents, self.layout.n_shelves, config.msg_bits,
            config.normalised_coordinates, config.image_observation_layers, config.image_observation_directional,
        )
        self._generator = torch.Generator(device=self.device)
        self.replacement_draws: Callable[[], torch.Tensor] | None = None
        self._state: WarehouseState | None = None
        self._plan, self._settle_and_observe = self._make_phases()
        if compile_dynamics:
            # Inner loops over n_agents (often 2) vectorise badly; the kernels are gather-bound.
            # Indices are valid by construction, so the per-gather bounds checks are dropped.
            options = {"cpp.simdlen": 1, "assert_indirect_indexing": False} if self.device.type == "cpu" else None
            self._plan = torch.compile(_private_code(self._plan), dynamic=False, options=options)
            self._settle_and_observe = torch.compile(_private_code(self._settle_and_observe), dynamic=False,
                                                     options=options)
        self._make_specs()
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_())
        self.set_seed(seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        B, n, device = self.num_envs, self.n_agents, self.device
        agents: dict[str, Any] = {"observation": self._observation_spec()}
        if self.emit_action_mask:
            agents["action_mask"] = Categorical(n=2, shape=(B, n, N_ACTIONS), dtype=torch.bool, device=device)
        observation = {"agents": Composite(agents, shape=(B, n), device=device)}
        if self.include_state:
            observation["state"] = Bounded(0, 4, shape=(B, len(STATE_CHANNELS), self.layout.height,
                                                          self.layout.width), dtype=torch.uint8, device=device)
        observation["stats"] = Composite(
            {key: Unbounded(shape=(B, 1), dtype=torch.int64, device=device) for key in STAT_KEYS},
            shape=(B,), device=device)
        self.full_observation_spec = Composite(observation, shape=(B,), device=device)
        msg_bits = self.config.msg_bits
        if msg_bits:
            action = MultiCategorical(nvec=[N_ACTIONS] + [2] * msg_bits, shape=(B, n, 1 + msg_bits),
                                      dtype=torch.int64, device=device)
        else:
            action = Categorical(n=N_ACTIONS, shape=(B, n), dtype=torch.int64, device=device)
        self.full_action_spec = Composite(
            {"agents": Composite({"action": action}, shape=(B, n), device=device)}, shape=(B,), device=device)
        self.full_reward_spec = Composite(
            {"agents": Composite({"reward": Unbounded(shape=(B, n, 1), device=device)}, shape=(B, n),
                                 device=device)}, shape=(B,), device=device)
        self.full_done_spec = Composite(
            {key: Categorical(n=2, shape=(B, 1), dtype=torch.bool, device=device)
             for key in ("done", "terminated", "truncated")}, shape=(B,), device=device)

    def _observation_spec(self):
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
        geometry, rules = self.geometry, self.rules
        observe = self._make_observe()

        def plan(state: WarehouseState, actions: torch.Tensor) -> dynamics.MovePlan:
            return dynamics.plan_moves(geometry, rules, state, actions)

        def settle_and_observe(state: WarehouseState, plan: dynamics.MovePlan, draw: torch.Tensor):
            state, info = dynamics.settle(geometry, rules, state, plan, draw)
            return state, info, observe(state)

        return plan, settle_and_observe

    def _transition(self, state: WarehouseState, actions: torch.Tensor, draw: torch.Tensor):
        """One step: the pure planning phase, the in-place grid update, the pure settling phase."""
        plan = self._plan(state, actions)
        state = dynamics.apply_moves(self.geometry, self.rules, state, plan)
        return self._settle_and_observe(state, plan, draw)

    def _make_observe(self) -> Callable[[WarehouseState], dict]:
        observer, obs_type = self.observer, self.config.observation_type
        include_state, action_mask = self.include_state, self.emit_action_mask

        def observe(state: WarehouseState) -> dict:
            if obs_type == ObservationType.FLATTENED:
                observation = observer.flattened(state)
            elif obs_type == ObservationType.IMAGE:
                observation = observer.image(state)
            elif obs_type == ObservationType.IMAGE_DICT:
                observation = {"image": observer.image(state), "features": observer.image_features(state)}
            else:
                observation = observer.dictionary(state)
            out = {"observation": observation}
            if action_mask:
                out["action_mask"] = observer.action_mask(state)
            if include_state:
                out["state"] = observer.global_state(state)
            return out

        return observe

    def _output(self, observed: dict, info=None) -> TensorDict:
        B, n, device = self.num_envs, self.n_agents, self.device
        agents = {"observation": observed["observation"]}
        if "action_mask" in observed:
            agents["action_mask"] = observed["action_mask"]
        if info is not None:
            agents["reward"] = info.reward.unsqueeze(-1)
            truncated = info.truncated.unsqueeze(-1)
            stats = {key: getattr(info, key).unsqueeze(-1) for key in STAT_KEYS}
        else:
            truncated = torch.zeros(B, 1, dtype=torch.bool, device=device)
            stats = {key: torch.zeros(B, 1, dtype=torch.int64, device=device) for key in STAT_KEYS}
        out = {
            "agents": TensorDict(agents, batch_size=(B, n), device=device),
            "done": truncated,
            "terminated": torch.zeros_like(truncated),
            "truncated": truncated.clone(),
            "stats": TensorDict(stats, batch_size=(B,), device=device),
        }
        if "state" in observed:
            out["state"] = observed["state"]
        return TensorDict(out, batch_size=(B,), device=device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        if self._state is None or reset is None or bool(reset.all()):
            self._state = self._initial_state(self.num_envs)
        else:
            env_ids = reset.view(-1).nonzero().squeeze(-1)
            if env_ids.numel():
                fresh = self._initial_state(env_ids.numel())
                self._state = WarehouseState(*(old.index_copy(0, env_ids, new) for old, new in zip(self._state, fresh)))
        return self._output(self._make_observe()(self._state))

    def _initial_state(self, batch: int) -> WarehouseState:
        # Draw in chunks so that huge layouts at large batch sizes stay within memory.
        per_env = self.geometry.map_cells.numel() + self.layout.n_shelves
        chunk = max(1, (1 << 24) // per_env)
        parts = [dynamics.initial_state(self.geometry, self.rules, min(chunk, batch - start), self._generator)
                 for start in range(0, batch, chunk)]
        if len(parts) == 1:
            return parts[0]
        return WarehouseState(*(torch.cat(fields) for fields in zip(*parts)))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = self._checked_actions(tensordict.get(("agents", "action"), None))
        if self.replacement_draws is not None:
            draw = self.replacement_draws().to(self.device)
        else:
            draw = torch.rand(self.num_envs, self.geometry.goal_cells.numel(), generator=self._generator,
                              device=self.device)
        self._state, info, observed = self._transition(self._state, actions, draw)
        return self._output(observed, info)

    def _checked_actions(self, actions: Any) -> torch.Tensor:
        B, n, msg_bits = self.num_envs, self.n_agents, self.config.msg_bits
        expected = (B, n, 1 + msg_bits) if msg_bits else (B, n)
        if not isinstance(actions, torch.Tensor):
            raise ValueError(f"('agents', 'action') must be a tensor of shape {list(expected)}, got {type(actions).__name__}")
        if tuple(actions.shape) != expected:
            hint = " (one-hot actions are not accepted: pass action indices)" if actions.shape[-1:] == (N_ACTIONS,) else ""
            raise ValueError(f"('agents', 'action') must have shape {list(expected)} = [num_envs, n_agents"
                             f"{', 1 + msg_bits' if msg_bits else ''}], got {list(actions.shape)}{hint}")
        if actions.dtype == torch.bool or actions.is_floating_point() or actions.is_complex():
            raise ValueError(f"('agents', 'action') must hold integers (int64), got dtype {actions.dtype}")
        actions = actions.to(device=self.device, dtype=torch.int64)
        high = torch.tensor([N_ACTIONS] + [2] * msg_bits, device=self.device) if msg_bits else N_ACTIONS
        bad = (actions < 0) | (actions >= high)
        if bool(bad.any()):
            first = actions[bad][:5].tolist()
            raise ValueError(f"('agents', 'action') out of range: got values {first}; valid actions are "
                             f"0..{N_ACTIONS - 1} (NOOP, FORWARD, LEFT, RIGHT, TOGGLE_LOAD)"
                             f"{' and message bits 0/1' if msg_bits else ''}")
        return actions

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_())
        self._generator.manual_seed(int(seed) % (2**63))

    # ------------------------------------------------------------------ state access
    def get_state(self) -> TensorDict:
        """The full simulator state as a TensorDict of batch ``[B]`` (copies).

        Fields: ``agent_pos`` [B, n, 2] (x, y); ``agent_dir`` [B, n] (UP=0, DOWN=1, LEFT=2,
        RIGHT=3); ``agent_carrying`` [B, n] (shelf index in the reference's order, -1 if none);
        ``shelf_pos`` [B, S, 2] (x, y); ``request_queue`` [B, R]; ``step_count`` [B];
        ``inactive_steps`` [B]; ``agent_has_delivered`` [B, n]; ``agent_message`` [B, n, msg_bits].
        """
        if self._state is None:
            raise RuntimeError("get_state() needs a state: call reset() first")
        return state_to_tensordict(self.geometry, self.rules, self._state)

    def set_state(self, state: TensorDictBase) -> TensorDict:
        """Replace the state of all ``B`` environments and return their observations.

        ``state`` holds at least the fields documented in :meth:`get_state` except
        ``inactive_steps``, ``agent_has_delivered`` and ``agent_message``, which default to zero.
        Raises ValueError for inconsistent states (agents sharing a cell, a carried shelf away from
        its carrier, a repeated request, coordinates outside the map, ...).
        """
        self._state = state_from_tensordict(self.geometry, self.rules, state, self.device)
        return self._output(self._make_observe()(self._state))

    # ------------------------------------------------------------------ rendering
    def render(self, env_index: int = 0, cell_size: int = 24):
        """An RGB image ``[H * cell_size + 1, W * cell_size + 1, 3]`` uint8 of environment ``env_index``
        (pure numpy: no pyglet, no display)."""
        from warehouse_marl.envs.rware.render import render_state

        if self._state is None:
            raise RuntimeError("render() needs a state: call reset() first")
        if not -self.num_envs <= env_index < self.num_envs:
            raise ValueError(f"env_index must be in 0..{self.num_envs - 1}, got {env_index}")
        env_index %= self.num_envs
        # Convert only the rendered environment's state, not the whole batch.
        one = WarehouseState(*(field[env_index:env_index + 1] for field in self._state))
        return render_state(self.layout, state_to_tensordict(self.geometry, self.rules, one)[0], cell_size=cell_size)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(task={self.task!r}, num_envs={self.num_envs}, n_agents={self.n_agents}, "
                f"grid={self.layout.height}x{self.layout.width}, device={self.device})")
