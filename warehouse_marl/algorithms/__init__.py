"""Algorithm builders (one file per family); importing this package registers them all.

A builder ``build_<name>(env_info, algo_settings, model_settings) -> AlgorithmParts`` assembles
TorchRL parts for one algorithm: ``env_info`` is an :class:`EnvInfo` read from any TorchRL
multi-agent env (``EnvInfo.from_env(env)``: group, ``n_agents``, observation shape, ``n_actions``,
``state_shape``, action mask); ``algo_settings`` / ``model_settings`` are the dataclasses of
:mod:`warehouse_marl.training.settings` (``PPOSettings``, ``ValueDecompositionSettings``,
``SACSettings``; ``ModelSettings``). The :class:`AlgorithmParts` hold the TorchRL loss, the
exploring and greedy policies (TensorDict modules writing ``(group, "action")``), the target
updater and the ``prepare`` step a collected batch goes through; any loop can use them, the
project's :class:`~warehouse_marl.training.Trainer` being one.

- ``build_ippo``, ``build_mappo``: ``IPPOLoss`` / ``MAPPOLoss`` with ``MultiAgentGAE``;
- ``build_qmix``, ``build_vdn``, ``build_iql``: ``QMixerLoss`` (double Q) with
  :class:`~warehouse_marl.modules.MonotonicMixer`, ``VDNMixer`` or no mixer; ``model.name="gru"``
  gives recurrent agents trained on sequences (:class:`RecurrentDecompositionLoss`);
- ``build_masac``: ``DiscreteSACLoss`` with a centralised critic.

The policy pieces are public too: :func:`make_categorical_actor` (``ProbabilisticActor``,
observation -> ``(group, "action")`` + ``(group, "action_log_prob")``), :func:`make_q_network`
(observation -> ``(group, "action_value")`` -> greedy ``(group, "action")``),
:func:`make_recurrent_q_network` (also reads ``"rnn_hidden"`` ``[*B, n, H]`` and ``"is_init"``,
writes ``("next", "rnn_hidden")``) with :func:`recurrent_env_transforms` (``InitTracker`` and the
hidden-state primer), and :class:`FrameEGreedy` (ε-greedy with ε a function of the frame count; :class:`EntropySchedule`
is PPO's counterpart for the entropy bonus, both through :func:`linear_schedule`).
"""

from warehouse_marl.algorithms import ppo, random, sac, value_decomposition  # noqa: F401  (registration)
from warehouse_marl.algorithms.base import (
    ALGORITHMS,
    NEEDS_STATE,
    AlgorithmParts,
    EnvInfo,
    build_algorithm,
    linear_schedule,
    needs_state,
    register,
)
from warehouse_marl.algorithms.ppo import EntropySchedule, build_ippo, build_mappo, make_categorical_actor
from warehouse_marl.algorithms.recurrent import (
    RecurrentDecompositionLoss,
    make_recurrent_q_network,
    recurrent_env_transforms,
)
from warehouse_marl.algorithms.sac import build_masac
from warehouse_marl.algorithms.value_decomposition import (
    DecompositionLoss,
    FrameEGreedy,
    build_iql,
    build_qmix,
    build_vdn,
    epsilon_at,
    make_q_network,
)

__all__ = [
    "ALGORITHMS",
    "NEEDS_STATE",
    "AlgorithmParts",
    "DecompositionLoss",
    "EntropySchedule",
    "EnvInfo",
    "FrameEGreedy",
    "RecurrentDecompositionLoss",
    "build_algorithm",
    "build_iql",
    "build_ippo",
    "build_mappo",
    "build_masac",
    "build_qmix",
    "build_vdn",
    "epsilon_at",
    "linear_schedule",
    "make_categorical_actor",
    "make_q_network",
    "make_recurrent_q_network",
    "needs_state",
    "recurrent_env_transforms",
    "register",
]
