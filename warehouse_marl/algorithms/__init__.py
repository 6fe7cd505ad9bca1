"""The algorithms: one module each, registered with their settings and traits; importing this package
imports every module in it, so that each registers itself.

An algorithm is one module here (``ippo.py``, ``mappo.py``, ``qmix.py``, ``vdn.py``, ``iql.py``,
``masac.py``, ``random.py``) plus one ``conf/algo/<name>.yaml``: the module decorates its builder
with :func:`register`, naming its settings class (a dataclass extending :class:`AlgoSettings`) and
the traits the rest of the code asks about (whether it needs the env's global state, which rewards
it learns from, whether it has recurrent agents). :data:`ALGORITHMS` maps names to the registered
:class:`Algorithm` records; settings validation, the Hydra schemas (``<name>_schema`` in the
``algo`` group) and checkpoint loading all read it, and no other list of names exists. What
algorithms share lives in family modules: :mod:`~warehouse_marl.algorithms.ppo` (IPPO, MAPPO),
:mod:`~warehouse_marl.algorithms.value_decomposition` (QMIX, VDN, IQL), with the recurrent agents
of :mod:`~warehouse_marl.algorithms.recurrent`.

A builder ``build_<name>(env_info, algo_settings, model_settings) -> AlgorithmParts`` assembles
TorchRL parts for one algorithm: ``env_info`` is an :class:`EnvInfo` read from any TorchRL
multi-agent env (``EnvInfo.from_env(env)``: group, ``n_agents``, observation shape, ``n_actions``,
``state_shape``, action mask); ``algo_settings`` is the algorithm's settings (:class:`PPOSettings`,
:class:`ValueDecompositionSettings`, :class:`SACSettings`, :class:`RandomSettings`) and
``model_settings`` a ``warehouse_marl.training.settings.ModelSettings``. The :class:`AlgorithmParts`
hold the TorchRL loss, the exploring and greedy policies (TensorDict modules writing
``(group, "action")``), the target updater and the ``prepare`` step a collected batch goes through;
any loop can use them, the project's :class:`~warehouse_marl.training.Trainer` being one
(:func:`build_algorithm` builds a registered algorithm by name).

- ``build_ippo``, ``build_mappo``: ``IPPOLoss`` / ``MAPPOLoss`` with ``MultiAgentGAE``;
- ``build_qmix``, ``build_vdn``, ``build_iql``: ``QMixerLoss`` (double Q) with
  :class:`~warehouse_marl.modules.MonotonicMixer`, ``VDNMixer`` or no mixer; ``model.name="gru"``
  gives recurrent agents trained on sequences (:class:`RecurrentDecompositionLoss`);
- ``build_masac``: ``DiscreteSACLoss`` with a centralised critic;
- ``build_random``: uniform actions, nothing learned.

The policy pieces are public too: :func:`make_categorical_actor` (``ProbabilisticActor``,
observation -> ``(group, "action")`` + ``(group, "action_log_prob")``), :func:`make_q_network`
(observation -> ``(group, "action_value")`` -> greedy ``(group, "action")``),
:func:`make_recurrent_q_network` (also reads ``"rnn_hidden"`` ``[*B, n, H]`` and ``"is_init"``,
writes ``("next", "rnn_hidden")``) with :func:`recurrent_env_transforms` (``InitTracker`` and the
hidden-state primer), and :class:`FrameEGreedy` (ε-greedy with ε a function of the frame count; :class:`EntropySchedule`
is PPO's counterpart for the entropy bonus, both through :func:`linear_schedule`).
"""

import importlib
import pkgutil

from warehouse_marl.algorithms.base import (
    ALGORITHMS,
    Algorithm,
    AlgorithmParts,
    EnvInfo,
    build_algorithm,
    get_algorithm,
    linear_schedule,
    needs_state,
    register,
)
from warehouse_marl.algorithms.decomposition_loss import DecompositionLoss
from warehouse_marl.algorithms.ippo import build_ippo
from warehouse_marl.algorithms.iql import build_iql
from warehouse_marl.algorithms.mappo import build_mappo
from warehouse_marl.algorithms.masac import SACSettings, build_masac
from warehouse_marl.algorithms.ppo import EntropySchedule, PPOSettings, build_ppo, make_categorical_actor
from warehouse_marl.algorithms.qmix import build_qmix
from warehouse_marl.algorithms.random import RandomSettings, build_random
from warehouse_marl.algorithms.recurrent import (
    RecurrentDecompositionLoss,
    make_recurrent_q_network,
    recurrent_env_transforms,
)
from warehouse_marl.algorithms.settings import AlgoSettings, OffPolicySettings
from warehouse_marl.algorithms.value_decomposition import (
    FrameEGreedy,
    ValueDecompositionSettings,
    build_value_decomposition,
    epsilon_at,
    make_q_network,
)
from warehouse_marl.algorithms.vdn import build_vdn


def import_algorithm_modules() -> list[str]:
    """Import every module of this package (``pkgutil`` over its ``__path__``), so that each module
    registers the algorithms it defines; returns the modules' names.

    Runs when the package is imported: a new algorithm is a new module here, listed nowhere else.
    """
    names = [module.name for module in pkgutil.iter_modules(__path__, prefix=f"{__name__}.")
             if not module.name.rpartition(".")[2].startswith("_")]
    for name in names:
        importlib.import_module(name)
    return names


import_algorithm_modules()

__all__ = [
    "ALGORITHMS",
    "AlgoSettings",
    "Algorithm",
    "AlgorithmParts",
    "DecompositionLoss",
    "EntropySchedule",
    "EnvInfo",
    "FrameEGreedy",
    "OffPolicySettings",
    "PPOSettings",
    "RandomSettings",
    "RecurrentDecompositionLoss",
    "SACSettings",
    "ValueDecompositionSettings",
    "build_algorithm",
    "build_iql",
    "build_ippo",
    "build_mappo",
    "build_masac",
    "build_ppo",
    "build_qmix",
    "build_random",
    "build_value_decomposition",
    "build_vdn",
    "epsilon_at",
    "get_algorithm",
    "import_algorithm_modules",
    "linear_schedule",
    "make_categorical_actor",
    "make_q_network",
    "make_recurrent_q_network",
    "needs_state",
    "recurrent_env_transforms",
    "register",
]
