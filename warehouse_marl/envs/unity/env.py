"""Unity ML-Agents scenes as batched TorchRL envs with this project's keys (needs the ``unity`` extra).

:class:`UnityWarehouseEnv` launches ``num_envs`` copies of a Unity build (or connects to the
Editor), wraps each ``mlagents_envs.environment.UnityEnvironment`` in TorchRL's
``UnityMLAgentsWrapper`` (all agents in one group, categorical actions) and turns the wrapper's
per-agent layout ``(group, "agent_<id>", <sensor name>)`` into one group ``"agents"`` of stacked
tensors — the same keys and specs as the project's own envs, so every algorithm trains on it.

Keys (``B = num_envs``, ``n`` agents of the behavior, ``D`` their vector observation size, ``A``
the size of their one discrete action branch; the paper's scene: ``n = 3``, ``D = 36``, ``A = 6``):

* ``("agents", "observation")`` ``[B, n, D]`` float32: each agent's vector sensors, flattened and
  concatenated in the behavior's sensor order (e.g. a ray-perception sensor then a vector sensor).
* ``("agents", "action")`` ``[B, n]`` int64 in ``[0, A)`` (the paper's indices: 0 noop, 1 forward,
  2 backward, 3 turn left, 4 turn right, 5 pick up / drop).
* ``("agents", "reward")`` ``[B, n, 1]``: what the scene paid each agent since its last decision:
  its own reward (``Agent.AddReward``), its group's (``SimpleMultiAgentGroup.AddGroupReward``),
  or both added (``reward``).
* ``("agents", "done" | "terminated" | "truncated")`` ``[B, n, 1]`` and their root ``[B, 1]``
  versions (any agent). ML-Agents reports an episode cut by ``MaxStep`` as *interrupted*: that is
  a truncation; ``EndEpisode()`` is a termination. The adapter also truncates every copy after
  ``max_steps`` decisions (the paper: 200), whichever comes first.
* ``"state"`` ``[B, n * D]`` (with ``return_state``): the agents' observations concatenated (the
  scene has no global state of its own).
* ``("stats", name)`` ``[B, 1]`` float32 for each name in ``stats``: what the scene recorded under
  that key during the step through ML-Agents' stats side channel (``Academy.Instance.StatsRecorder
  .Add(name, value, aggregation)``): the values added up for ``Sum`` (the natural choice for counts
  such as deliveries, which the trainer sums per episode), their mean for ``Average`` and
  ``Histogram``, the last for ``MostRecent``; 0 when nothing was recorded.
* ``("agents", "action_mask")`` ``[B, n, A]`` bool, True = allowed (with ``action_mask``): the
  scene's discrete action masks (``WriteDiscreteActionMask`` in the agent's C#); all True where the
  scene writes none, and for an agent that asked for no decision in that step.

Agents are ordered by their ML-Agents id. When any agent of a copy is done, the trainer resets that
copy, and ``UnityEnvironment.reset()`` restarts the whole scene: the adapter fits scenes whose
agents end their episodes together (a shared ``MaxStep``, a group ``EndGroupEpisode``), like the
paper's. Each copy is a separate Unity process talking over gRPC, so a step loops over the copies
(and TorchRL's wrapper over their agents); Unity's physics and the round trip dominate that cost.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from warehouse_marl.envs.arguments import non_negative_int, one_of, positive_int
from warehouse_marl.envs.interop import (
    StateFormat,
    all_in_one_group,
    check_render_mode,
    check_state_format,
    read_only,
    stats_keys,
)

logger = logging.getLogger(__name__)

GROUP = "agents"
REWARD_SIGNALS = ("reward", "group_reward", "both")
PAPER_BEHAVIOR = "QMIXWarehouse"
PAPER_MAX_STEPS = 200  # decisions per episode in the paper's scene


def import_mlagents():
    """``mlagents_envs`` (the ``unity`` extra), or an ImportError that says how to install it."""
    try:
        import mlagents_envs.environment  # noqa: F401
        from mlagents_envs.exception import UnityEnvironmentException  # noqa: F401
    except ImportError as error:
        raise ImportError("Unity environments need mlagents-envs 0.28.0 and protobuf 3.20.x: pip install "
                          "'warehouse-marl[unity]' (pip then resolves wandb 0.25.0, the last release that accepts "
                          "protobuf 3.20; see the README's Unity section)") from error
    except TypeError as error:  # protobuf >= 4 cannot load mlagents-envs' generated files
        raise ImportError(f"mlagents-envs failed to import ({error}); it needs protobuf 3.20.x: "
                          f"pip install 'protobuf>=3.20,<3.21'") from error
    import mlagents_envs

    return mlagents_envs


def base_behavior_name(name: str) -> str:
    """ML-Agents names behaviors ``<name>?team=<id>``; the part before ``?`` is the Behavior Name."""
    return name.split("?", 1)[0]


class UnityWarehouseEnv(EnvBase):
    """``num_envs`` copies of a Unity ML-Agents scene as one TorchRL env (keys in the module docstring).

    Args:
        file_name: path of the Unity build (ML-Agents adds the platform's suffix, e.g. ``.x86_64``);
            None connects to the Unity Editor (press Play), which serves one copy only.
        behavior_name: the Behavior Name of the agents to control (``Behavior Parameters`` in the
            scene), with or without its ``?team=`` suffix. Every agent of the scene must have it.
        num_envs: copies ``B``; copy ``i`` is a process with ML-Agents worker id ``worker_id + i``,
            listening on port ``base_port + worker_id + i``.
        worker_id, base_port: ML-Agents' port choice (``base_port=None``: 5005 for builds, 5004 for the Editor).
        seed: copy ``i`` starts with Unity seed ``seed + i`` (a running scene cannot be reseeded).
        no_graphics: run builds with ``-nographics -batchmode`` (ray and vector sensors need no
            rendering; camera sensors do).
        time_scale: Unity's ``Time.timeScale`` (ML-Agents trains at 20; 1 is real time).
        timeout_wait: seconds to wait for a build to connect.
        max_steps: decisions per episode before the adapter truncates it (the paper: 200).
        reward_signal: ``reward`` (each agent's own), ``group_reward`` (its group's) or ``both`` added.
        additional_args: extra command-line arguments for the build.
        log_folder: absolute folder for the builds' ``Player-<worker>.log`` files.
        environment_parameters: floats sent to the scene before its first episode through
            ML-Agents' ``EnvironmentParametersChannel`` (``Academy.Instance.EnvironmentParameters``).
        return_state: emit ``"state"``, the agents' observations concatenated.
        action_mask: emit ``("agents", "action_mask")`` from the scene's action masks.
        stats: StatsRecorder keys to emit as ``("stats", name)`` per step.
        device: where the output tensors live (Unity's data arrive on the CPU).
        state_format: ``"flat"``, the only one: the state is the observations concatenated, one float32
            vector already (accepted so that code written for RWARE's ``state_format="flat"`` runs here too).

    Besides the specs (:mod:`~warehouse_marl.envs.interop`): :attr:`group_map` (the agents' names from
    TorchRL's ``UnityMLAgentsWrapper``, ``agent_<id>``), :attr:`max_steps`, :attr:`info_keys` (the
    ``("stats", name)`` keys) and ``render(mode="rgb_array")``, which says why it cannot draw.
    """

    state_formats = (StateFormat.flat,)

    def __init__(self, file_name: str | None = None, *, behavior_name: str = PAPER_BEHAVIOR, num_envs: int = 1,
                 worker_id: int = 0, base_port: int | None = None, seed: int = 0, no_graphics: bool = True,
                 time_scale: float = 20.0, timeout_wait: int = 60, max_steps: int = PAPER_MAX_STEPS,
                 reward_signal: str = "both", additional_args: Sequence[str] = (), log_folder: str | None = None,
                 environment_parameters: Mapping[str, float] | None = None, return_state: bool = False,
                 action_mask: bool = False, stats: Sequence[str] = (), device: str | torch.device = "cpu",
                 state_format: StateFormat | str = StateFormat.flat):
        state_format = check_state_format(state_format, self.state_formats, "Unity scenes")
        _check_arguments(file_name=file_name, num_envs=num_envs, worker_id=worker_id, base_port=base_port,
                         time_scale=time_scale, timeout_wait=timeout_wait, max_steps=max_steps,
                         reward_signal=reward_signal)
        mlagents_envs = import_mlagents()
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.file_name, self.behavior_name = file_name, base_behavior_name(behavior_name)
        self.num_envs, self._max_steps, self.reward_signal = num_envs, max_steps, reward_signal
        self.state_format = state_format
        self.return_state, self.use_action_mask = return_state, action_mask
        self.stats = tuple(stats)
        if len(set(self.stats)) != len(self.stats):
            raise ValueError(f"stats names must be distinct, got {list(stats)}")
        self._stats_channels = []
        self.worker_ids = list(range(worker_id, worker_id + num_envs))
        self._launch_seed = seed
        self.wrappers = []
        try:
            from mlagents_envs.side_channel.stats_side_channel import StatsSideChannel

            for index, worker in enumerate(self.worker_ids):
                self._stats_channels.append(StatsSideChannel())
                unity = mlagents_envs.environment.UnityEnvironment(
                    file_name, worker_id=worker, base_port=base_port, seed=seed + index, no_graphics=no_graphics,
                    timeout_wait=timeout_wait, additional_args=list(additional_args), log_folder=log_folder,
                    side_channels=[*_side_channels(time_scale, environment_parameters or {}),
                                   self._stats_channels[-1]])
                self.wrappers.append(_wrap(unity))
            self._read_layout()
        except BaseException:
            self._close_wrappers()
            raise
        self._make_specs()
        self._last = [None] * num_envs  # each copy's last wrapper output: TorchRL's wrapper re-reads it
        self._holders = 1  # users sharing this env (the Editor's one connection); the last close() closes it
        self._step_count = torch.zeros(num_envs, dtype=torch.long)

    # ------------------------------------------------------------------ what other TorchRL code reads
    @property
    def group_map(self) -> dict[str, list[str]]:
        """``{"agents": ["agent_<id>", ...]}`` in ML-Agents id order (the group's ``n`` dimension): TorchRL's
        ``MarlGroupMapType.ALL_IN_ONE_GROUP`` map with the wrapper's agent names (a new dict each call)."""
        return all_in_one_group(GROUP, self.agent_names)

    @property
    def max_steps(self) -> int:
        """Decisions per episode before the adapter truncates it (read-only)."""
        return self._max_steps

    @max_steps.setter
    def max_steps(self, value: object) -> None:
        raise read_only("max_steps", f"build a new env with max_steps={value!r}")

    @property
    def info_keys(self) -> tuple[tuple[str, str], ...]:
        """``("stats", name)`` for each of :attr:`stats`: counters in the observation spec, not observations
        (:mod:`~warehouse_marl.envs.interop`)."""
        return stats_keys(self.stats)

    def render(self, env_index: int = 0, *, mode: str = "rgb_array"):
        """Not available: the adapter reads vector sensors only, and ML-Agents sends no frames of a scene
        (a build run with ``no_graphics=False`` draws in its own window). ``mode`` is checked first."""
        check_render_mode(mode)
        raise NotImplementedError("Unity scenes cannot be rendered through the adapter: ML-Agents sends vector "
                                  "observations only (run the build with no_graphics=False to watch it in its "
                                  "own window)")

    # ------------------------------------------------------------------ layout and specs
    def _read_layout(self) -> None:
        """Agent names, sensor names and sizes from the first copy; every copy must match it."""
        first = self.wrappers[0]
        behaviors = {base_behavior_name(name) for name in first._env.behavior_specs}
        if self.behavior_name not in behaviors:
            raise ValueError(f"the Unity scene has no behavior {self.behavior_name!r}; its behaviors are "
                             f"{sorted(behaviors)} (set env.task=<Behavior Name>)")
        others = sorted({base_behavior_name(b) for b in first.agent_name_to_behavior_map.values()} - {self.behavior_name})
        if others:
            raise ValueError(f"the Unity scene has agents of other behaviors {others} besides {self.behavior_name!r}; "
                             f"the adapter trains one group of alike agents: give them all one Behavior Name")
        (behavior,) = [b for b in first._env.behavior_specs if base_behavior_name(b) == self.behavior_name]
        self._behavior = behavior  # the full name, with its ?team= suffix
        spec = first._env.behavior_specs[behavior]
        branches = tuple(spec.action_spec.discrete_branches)
        if spec.action_spec.continuous_size > 0 or len(branches) != 1:
            raise ValueError(f"behavior {self.behavior_name!r} has {spec.action_spec.continuous_size} continuous "
                             f"actions and discrete branches {list(branches)}; training needs exactly one discrete "
                             f"branch and no continuous actions (the paper's scene: one branch of 6)")
        sensors = []
        for index, observation in enumerate(spec.observation_specs):
            if len(observation.shape) != 1:
                raise ValueError(f"behavior {self.behavior_name!r} has a sensor of shape {tuple(observation.shape)} "
                                 f"(a camera or grid sensor?); the adapter takes vector observations only")
            # TorchRL's wrapper names unnamed sensors observation_<index>
            sensors.append((observation.name or f"observation_{index}", int(observation.shape[0])))
        self.sensors = tuple(sensors)
        self.obs_size = sum(size for _, size in sensors)
        self.n_actions = int(branches[0])
        names = list(first.group_map[GROUP])
        self.agent_names = sorted(names, key=lambda name: int(name.rsplit("_", 1)[1]))
        self._agent_ids = [int(name.rsplit("_", 1)[1]) for name in self.agent_names]
        self.n_agents = len(self.agent_names)
        for worker, wrapper in zip(self.worker_ids[1:], self.wrappers[1:]):
            other = sorted(wrapper.group_map[GROUP], key=lambda name: int(name.rsplit("_", 1)[1]))
            if other != self.agent_names:
                raise ValueError(f"Unity copy with worker id {worker} has agents {other}, the first copy "
                                 f"{self.agent_names}: every copy must run the same scene")

    def _make_specs(self) -> None:
        B, n, device = self.num_envs, self.n_agents, self.device
        flag = lambda *shape: Categorical(2, shape=torch.Size(shape), dtype=torch.bool, device=device)  # noqa: E731
        agents_obs = Composite(observation=Unbounded((B, n, self.obs_size), dtype=torch.float32, device=device),
                               shape=(B, n), device=device)
        observation = Composite({GROUP: agents_obs}, shape=(B,), device=device)
        if self.return_state:
            observation["state"] = Unbounded((B, n * self.obs_size), dtype=torch.float32, device=device)
        if self.use_action_mask:
            observation[GROUP, "action_mask"] = Categorical(2, shape=(B, n, self.n_actions), dtype=torch.bool,
                                                            device=device)
        if self.stats:
            observation["stats"] = Composite({name: Unbounded((B, 1), dtype=torch.float32, device=device)
                                              for name in self.stats}, shape=(B,), device=device)
        self.observation_spec = observation
        self.action_spec = Composite(
            {GROUP: Composite(action=Categorical(self.n_actions, shape=(B, n), dtype=torch.int64, device=device),
                              shape=(B, n), device=device)}, shape=(B,), device=device)
        self.reward_spec = Composite(
            {GROUP: Composite(reward=Unbounded((B, n, 1), dtype=torch.float32, device=device), shape=(B, n),
                              device=device)}, shape=(B,), device=device)
        per_agent = Composite(done=flag(B, n, 1), terminated=flag(B, n, 1), truncated=flag(B, n, 1), shape=(B, n),
                              device=device)
        self.done_spec = Composite({GROUP: per_agent, "done": flag(B, 1), "terminated": flag(B, 1),
                                    "truncated": flag(B, 1)}, shape=(B,), device=device)

    # ------------------------------------------------------------------ TorchRL API
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        which = range(self.num_envs) if reset is None else reset.view(-1).nonzero().view(-1).tolist()
        for index in which:
            self._last[index] = self.wrappers[index]._reset()
            self._stats_channels[index].get_and_reset_stats()  # a new episode: nothing recorded yet
            self._step_count[index] = 0
        observation = self._gather(lambda out: self._observation(out))
        false = torch.zeros(self.num_envs, self.n_agents, 1, dtype=torch.bool)
        return self._output(observation, None, false, false)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get((GROUP, "action"))
        if tuple(actions.shape) != (self.num_envs, self.n_agents) or actions.is_floating_point():
            raise ValueError(f"('agents', 'action') must be integer indices of shape [{self.num_envs}, "
                             f"{self.n_agents}], got {tuple(actions.shape)} {actions.dtype}")
        actions = actions.to("cpu", torch.int32)
        if bool(((actions < 0) | (actions >= self.n_actions)).any()):
            raise ValueError(f"('agents', 'action') must lie in [0, {self.n_actions}), got values "
                             f"{sorted(set(actions.flatten().tolist()))}")
        for index, wrapper in enumerate(self.wrappers):  # one Unity process per copy
            step_input = self._last[index].clone(False)
            for j, name in enumerate(self.agent_names):
                step_input.set((GROUP, name, "discrete_action"), actions[index, j].view(1))
            self._last[index] = wrapper._step(step_input)
        self._step_count += 1
        observation = self._gather(self._observation)
        reward = self._gather(self._reward)
        terminated = self._gather(lambda out: self._flag(out, "terminated"))
        truncated = self._gather(lambda out: self._flag(out, "truncated"))
        out_of_time = (self._step_count >= self._max_steps).view(-1, 1, 1)
        truncated = truncated | (out_of_time & ~terminated.any(1, keepdim=True))
        stats = self._read_stats() if self.stats else None
        return self._output(observation, reward, terminated, truncated, stats)

    def _read_stats(self) -> dict[str, torch.Tensor]:
        """``{name: [B, 1]}``: what each copy recorded under ``name`` during this step."""
        from mlagents_envs.side_channel.stats_side_channel import StatsAggregationMethod

        values = torch.zeros(len(self.stats), self.num_envs, 1)
        for index, channel in enumerate(self._stats_channels):
            recorded = channel.get_and_reset_stats()
            for k, name in enumerate(self.stats):
                entries = recorded.get(name, [])
                if not entries:
                    continue
                numbers = [value for value, _ in entries]
                method = entries[-1][1]
                if method == StatsAggregationMethod.SUM:
                    values[k, index, 0] = sum(numbers)
                elif method == StatsAggregationMethod.MOST_RECENT:
                    values[k, index, 0] = numbers[-1]
                else:  # AVERAGE, HISTOGRAM
                    values[k, index, 0] = sum(numbers) / len(numbers)
        return {name: values[k] for k, name in enumerate(self.stats)}

    def _gather(self, read) -> torch.Tensor:
        """``read(wrapper output)`` ``[n, ...]`` for every copy, stacked ``[B, n, ...]``."""
        return torch.stack([read(out) for out in self._last])

    def _observation(self, out: TensorDictBase) -> torch.Tensor:
        return torch.stack([torch.cat([out[GROUP, name, sensor].reshape(-1) for sensor, _ in self.sensors])
                            for name in self.agent_names])

    def _reward(self, out: TensorDictBase) -> torch.Tensor:
        signals = ("reward", "group_reward") if self.reward_signal == "both" else (self.reward_signal,)
        return torch.stack([sum(out[GROUP, name, signal] for signal in signals) for name in self.agent_names])

    def _flag(self, out: TensorDictBase, key: str) -> torch.Tensor:
        return torch.stack([out[GROUP, name, key].view(1) for name in self.agent_names])

    def _output(self, observation, reward, terminated, truncated, stats=None) -> TensorDict:
        B, n, device = self.num_envs, self.n_agents, self.device
        done = terminated | truncated
        agents = {"observation": observation, "terminated": terminated, "truncated": truncated, "done": done}
        if reward is not None:
            agents["reward"] = reward
        out = {GROUP: TensorDict(agents, batch_size=(B, n)), "terminated": terminated.any(1),
               "truncated": truncated.any(1), "done": done.any(1)}
        if self.return_state:
            out["state"] = observation.reshape(B, n * self.obs_size)
        if self.stats:
            zeros = torch.zeros(B, 1)
            out["stats"] = TensorDict({name: stats[name] if stats is not None else zeros for name in self.stats},
                                      batch_size=(B,))
        if self.use_action_mask:
            out[GROUP]["action_mask"] = torch.stack([self._action_mask(wrapper) for wrapper in self.wrappers])
        return TensorDict(out, batch_size=(B,)).to(device)

    def _action_mask(self, wrapper) -> torch.Tensor:
        """``[n, A]`` allowed actions of one copy, from its latest ``DecisionSteps`` (True = allowed)."""
        allowed = torch.ones(self.n_agents, self.n_actions, dtype=torch.bool)
        decisions = wrapper._env.get_steps(self._behavior)[0]
        if decisions.action_mask is not None and len(decisions) > 0:
            position = {agent_id: j for j, agent_id in enumerate(self._agent_ids)}
            rows = torch.tensor([position[int(agent_id)] for agent_id in decisions.agent_id])
            allowed[rows] = ~torch.as_tensor(decisions.action_mask[0], dtype=torch.bool)  # ML-Agents: True = masked
        return allowed

    def _set_seed(self, seed: int | None) -> None:
        # Unity takes its seed when a process starts (UnityEnvironment(seed=...)); a running scene
        # has no reseed message, so a new seed cannot reach it.
        if seed is not None and seed != self._launch_seed:
            logger.warning("Unity scenes are seeded at launch (seed %s); set_seed(%s) cannot reseed them",
                           self._launch_seed, seed)

    def _close_wrappers(self) -> None:
        for wrapper in self.wrappers:
            wrapper.close()
        self.wrappers = []

    def share(self) -> UnityWarehouseEnv:
        """Count one more user of this env (training and evaluation on the Editor's one copy): each
        user's ``close()`` (a collector's shutdown closes its env) closes the copies only once all have."""
        self._holders += 1
        return self

    def close(self, *, raise_if_closed: bool = True) -> None:
        self._holders -= 1
        if self._holders > 0:
            return
        self._close_wrappers()
        super().close(raise_if_closed=raise_if_closed)


def _check_arguments(*, file_name, num_envs, worker_id, base_port, time_scale, timeout_wait, max_steps,
                     reward_signal) -> None:
    positive_int("num_envs", num_envs)
    positive_int("max_steps", max_steps)
    positive_int("timeout_wait", timeout_wait)
    non_negative_int("worker_id", worker_id)
    if base_port is not None and not 1024 <= base_port <= 65535 - worker_id - num_envs:
        raise ValueError(f"base_port must leave ports base_port + worker_id .. + num_envs - 1 within "
                         f"1024..65535, got {base_port!r}")
    if not time_scale > 0:
        raise ValueError(f"time_scale must be > 0, got {time_scale!r}")
    one_of("reward_signal", reward_signal, REWARD_SIGNALS)
    if file_name is None and (num_envs != 1 or worker_id != 0):
        raise ValueError(f"file_name=None connects to the Unity Editor, which serves one copy on worker id 0; "
                         f"got num_envs={num_envs}, worker_id={worker_id} (build the scene to run several)")


def _side_channels(time_scale: float, environment_parameters: Mapping[str, float]) -> list:
    from mlagents_envs.side_channel.engine_configuration_channel import EngineConfigurationChannel
    from mlagents_envs.side_channel.environment_parameters_channel import EnvironmentParametersChannel

    engine = EngineConfigurationChannel()
    engine.set_configuration_parameters(time_scale=float(time_scale))
    parameters = EnvironmentParametersChannel()
    for key, value in environment_parameters.items():
        parameters.set_float_parameter(str(key), float(value))
    return [engine, parameters]


def _wrap(unity):
    """TorchRL's wrapper over one ``UnityEnvironment``: every agent in group ``"agents"``, categorical actions."""
    from torchrl.envs import UnityMLAgentsWrapper
    from torchrl.envs.utils import MarlGroupMapType

    return UnityMLAgentsWrapper(env=unity, group_map=MarlGroupMapType.ALL_IN_ONE_GROUP, categorical_actions=True)
