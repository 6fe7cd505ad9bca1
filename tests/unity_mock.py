"""A scripted stand-in for a Unity build, spoken to through mlagents-envs' real ``UnityEnvironment``.

As TorchRL's own Unity tests do, :func:`patched_unity` replaces the two places where
``UnityEnvironment`` touches the outside world — ``env_utils.launch_executable`` (starting the
build) and ``UnityEnvironment._get_communicator`` (its gRPC channel) — with a record of the launch
and :class:`WarehouseMockCommunicator`, a subclass of ``mlagents_envs.mock_communicator.MockCommunicator``
shaped like the paper's scene. Everything in between (protobuf messages, ``DecisionSteps`` /
``TerminalSteps``, side channels, TorchRL's ``UnityMLAgentsWrapper``, our adapter) is the real code.

The scripted scene makes every output a known function of the inputs, so tests can check the
plumbing: agent ``i`` of the copy with worker id ``w`` observes, after ``t`` decisions,

    obs[0] = t, obs[1] = w, obs[2] = i, obs[3:3 + A] = one-hot of the action it was last sent,
    obs[3 + A:] = 0.01 * (i + 1) (filler up to ``vec_obs_size``)

and is paid ``reward = action / 10`` and ``group_reward = 0.5``. With ``mask_pickup``, action ``A - 1``
(pick up / drop) is masked for agent ``i`` whenever ``t + i`` is odd. With ``record_stats``, each
step records through the stats side channel ``deliveries`` (Sum: 1 per agent that chose action
``A - 1``) and ``speed`` (Average of the agents' action indices). Every agent's episode ends after
``episode_steps`` decisions (reported as ``max_step_reached``, i.e. a truncation), or as a
termination at ``terminate_at`` if given; a RESET command starts a new episode.

Run as a script, it is the training (or evaluation) app over this scene:
``python tests/unity_mock.py train env=unity_warehouse env.file_name=mock-build algo=qmix ...`` or
``python tests/unity_mock.py evaluate checkpoint=<run dir> ...``; the environment variable
``UNITY_MOCK_SCENE`` (JSON) passes keyword arguments to the communicator, e.g. ``{"mask_pickup": true}``.
"""

from __future__ import annotations

import contextlib
import json
import os
import struct
import sys
import uuid
from unittest import mock

import numpy as np
from mlagents_envs.communicator_objects.agent_info_pb2 import AgentInfoProto
from mlagents_envs.communicator_objects.brain_parameters_pb2 import ActionSpecProto, BrainParametersProto
from mlagents_envs.communicator_objects.command_pb2 import RESET
from mlagents_envs.communicator_objects.observation_pb2 import NONE as COMPRESSION_NONE
from mlagents_envs.communicator_objects.observation_pb2 import ObservationProto
from mlagents_envs.communicator_objects.unity_output_pb2 import UnityOutputProto
from mlagents_envs.communicator_objects.unity_rl_initialization_output_pb2 import UnityRLInitializationOutputProto
from mlagents_envs.communicator_objects.unity_rl_output_pb2 import UnityRLOutputProto
from mlagents_envs.environment import UnityEnvironment
from mlagents_envs.mock_communicator import MockCommunicator
from mlagents_envs.side_channel import OutgoingMessage

BEHAVIOR = "QMIXWarehouse?team=0"


class WarehouseMockCommunicator(MockCommunicator):
    """The paper's scene shape: ``num_agents`` robots, ``vec_obs_size`` values, one branch of ``n_actions``."""

    def __init__(self, worker_id: int = 0, num_agents: int = 3, vec_obs_size: int = 36, n_actions: int = 6,
                 brain_name: str = BEHAVIOR, episode_steps: int = 200, terminate_at: int | None = None,
                 discrete_branches: tuple[int, ...] | None = None, continuous_size: int = 0,
                 extra_behavior: str | None = None, mask_pickup: bool = False, record_stats: bool = False):
        super().__init__(discrete_action=True, visual_inputs=0, num_agents=num_agents, brain_name=brain_name,
                         vec_obs_size=vec_obs_size)
        self.worker_id, self.n_actions = worker_id, n_actions
        self.branches = tuple(discrete_branches) if discrete_branches is not None else (n_actions,)
        self.continuous_size = continuous_size
        self.episode_steps, self.terminate_at = episode_steps, terminate_at
        self.extra_behavior = extra_behavior
        self.mask_pickup = mask_pickup
        self.record_stats = record_stats
        self.steps = 0
        self.last_actions = np.zeros(num_agents, dtype=np.int64)
        self.received: list[list[int]] = []  # every STEP's discrete actions, by agent id
        self.side_channel_bytes: list[bytes] = []

    def _brain(self, name: str) -> BrainParametersProto:
        action_spec = ActionSpecProto(num_discrete_actions=len(self.branches), discrete_branch_sizes=list(self.branches),
                                      num_continuous_actions=self.continuous_size)
        return BrainParametersProto(brain_name=name, is_training=True, action_spec=action_spec)

    def initialize(self, inputs, poll_callback=None) -> UnityOutputProto:
        brains = [self._brain(self.brain_name)] + ([self._brain(self.extra_behavior)] if self.extra_behavior else [])
        rl_init = UnityRLInitializationOutputProto(name="MockWarehouseAcademy",
                                                   communication_version=UnityEnvironment.API_VERSION,
                                                   package_version="mock", log_path="", brain_parameters=brains)
        return UnityOutputProto(rl_initialization_output=rl_init,
                                rl_output=UnityRLOutputProto(agentInfos=self._get_agent_infos()))

    def _observation(self, agent: int) -> list[float]:
        values = np.full(self.vec_obs_size, 0.01 * (agent + 1), dtype=np.float32)
        values[:3] = (self.steps, self.worker_id, agent)
        values[3:3 + self.n_actions] = 0.0
        values[3 + self.last_actions[agent]] = 1.0
        return values.tolist()

    def _agent_infos(self, first_id: int, brain: str) -> UnityRLOutputProto.ListAgentInfoProto:
        ended = self.steps >= self.episode_steps or (self.terminate_at is not None and self.steps >= self.terminate_at)
        interrupted = ended and not (self.terminate_at is not None and self.steps >= self.terminate_at)
        infos = []
        for agent in range(self.num_agents):
            observation = ObservationProto(float_data=ObservationProto.FloatData(data=self._observation(agent)),
                                           shape=[self.vec_obs_size], compression_type=COMPRESSION_NONE)
            reward = float(self.last_actions[agent]) / 10 if self.steps > 0 else 0.0
            masked = [False] * sum(self.branches)  # ML-Agents' proto: True = not available
            if self.mask_pickup and (self.steps + agent) % 2 == 1:
                masked[self.n_actions - 1] = True
            infos.append(AgentInfoProto(reward=reward, group_reward=0.5 if self.steps > 0 else 0.0, group_id=1,
                                        done=ended, max_step_reached=interrupted, id=first_id + agent,
                                        observations=[observation], action_mask=masked if self.mask_pickup else []))
        return UnityRLOutputProto.ListAgentInfoProto(value=infos)

    def _get_agent_infos(self):
        infos = {self.brain_name: self._agent_infos(0, self.brain_name)}
        if self.extra_behavior:
            infos[self.extra_behavior] = self._agent_infos(100, self.extra_behavior)
        return infos

    def exchange(self, inputs, poll_callback=None) -> UnityOutputProto:
        rl_input = inputs.rl_input
        self.side_channel_bytes.append(bytes(rl_input.side_channel))
        if rl_input.command == RESET:
            self.steps = 0
            self.last_actions[:] = 0
        else:
            actions = rl_input.agent_actions[self.brain_name].value
            sent = [int(action.discrete_actions[0]) for action in actions]
            self.received.append(sent)
            self.last_actions[:len(sent)] = sent
            # ML-Agents restarts an agent's episode by itself once it has ended
            self.steps = 1 if self.steps >= self.episode_steps else self.steps + 1
            if self.record_stats:
                delivered = [1.0 for action in sent if action == self.n_actions - 1]
                return UnityOutputProto(rl_output=UnityRLOutputProto(
                    agentInfos=self._get_agent_infos(),
                    side_channel=stats_messages([("deliveries", value, SUM) for value in delivered]
                                                + [("speed", float(action), AVERAGE) for action in sent])))
        return UnityOutputProto(rl_output=UnityRLOutputProto(agentInfos=self._get_agent_infos()))


SUM, AVERAGE = 2, 0  # ML-Agents' StatsAggregationMethod values
STATS_CHANNEL = uuid.UUID("a1d8f7b7-cec8-50f9-b78b-d3e165a78520")


def stats_messages(records) -> bytes:
    """What a scene's ``StatsRecorder.Add(key, value, method)`` calls send: side-channel messages
    (channel id, length, then key, value, method) for the stats channel."""
    data = b""
    for key, value, method in records:
        message = OutgoingMessage()
        message.write_string(key)
        message.write_float32(value)
        message.write_int32(method)
        data += STATS_CHANNEL.bytes_le + struct.pack("<i", len(message.buffer)) + bytes(message.buffer)
    return data


class MockUnity:
    """What :func:`patched_unity` saw: launches ``(file_name, args)`` and the communicators it made."""

    def __init__(self):
        self.launches: list[tuple[str, list[str]]] = []
        self.communicators: dict[int, WarehouseMockCommunicator] = {}


@contextlib.contextmanager
def patched_unity(**scene):
    """Within the block, ``UnityEnvironment(file_name=...)`` talks to a :class:`WarehouseMockCommunicator`
    built with ``scene`` (keyword arguments of the communicator) instead of launching a build."""
    seen = MockUnity()

    def launch(file_name, args):
        seen.launches.append((file_name, list(args)))
        return None  # no process: UnityEnvironment then has nothing to wait for at close

    def communicator(worker_id, base_port, timeout_wait):
        seen.communicators[worker_id] = WarehouseMockCommunicator(worker_id=worker_id, **scene)
        return seen.communicators[worker_id]

    with mock.patch("mlagents_envs.env_utils.launch_executable", side_effect=launch), \
            mock.patch.object(UnityEnvironment, "_get_communicator", side_effect=communicator):
        yield seen


if __name__ == "__main__":
    APPS = ("train", "evaluate")
    if len(sys.argv) < 2 or sys.argv[1] not in APPS:
        sys.exit(f"usage: python {sys.argv[0]} {{{'|'.join(APPS)}}} [hydra overrides ...]")
    app = sys.argv.pop(1)
    if app == "train":
        from warehouse_marl.train import main
    else:
        from warehouse_marl.evaluate import main
    with patched_unity(**json.loads(os.environ.get("UNITY_MOCK_SCENE", "{}"))):
        sys.exit(main())
