"""Environments: RWARE (``envs.rware``), adapters for MPE (``envs.mpe``) and VMAS (``envs.vmas``), and
the seam the trainer reaches them through (``envs.seam``, ``envs.spec_info``, ``envs.keys``).

:class:`RwareEnv` is a batch of ``B`` warehouses stepped as tensors (a TorchRL ``EnvBase`` of batch
size ``[B]``, ``n`` agents). Its keys:

- ``("agents", "observation")`` ``[B, n, D]`` float32 (71 values for tiny-2ag; image tasks
  ``[B, n, C, k, k]``), ``("agents", "action")`` ``[B, n]`` int64 (NOOP, FORWARD, LEFT, RIGHT,
  TOGGLE_LOAD: :class:`Action`), ``("agents", "action_mask")`` ``[B, n, 5]`` bool (``action_mask=True``);
- ``("next", "agents", "reward")`` ``[B, n, 1]``; ``"done"`` / ``"terminated"`` / ``"truncated"``
  ``[B, 1]`` bool (time and inactivity limits are truncations);
- ``"state"`` ``[B, 6, H, W]`` uint8 (``include_state=True``) and ``("stats", "deliveries" |
  "blocked_moves" | "idle_agents" | "chain_ties")`` ``[B, 1]`` int64.

``get_state()`` / ``set_state(td)`` read and write the whole simulator state (positions ``(x, y)``,
headings :class:`Direction`, carried shelves, the request queue, the step count); ``render(i)``
draws warehouse ``i`` as an RGB array and :func:`record_episode` writes a GIF/MP4 of one episode
(of any env). :class:`BatchedWarehouseEnv` is the TorchRL side RWARE and the continuous warehouse
share (specs, output, partial resets, action checks, seeding, state access, render guards).
:func:`task_parameters` parses the task-id grammar (``tiny-2ag``, ``rware-small-4ag-hard-v2``,
``rware-2x3-8h-4ag-4req-global-v2``, ...) and a :class:`Layout` is a custom floor plan
(``RwareEnv(layout="x.x\\n...\\n.g.")``). :class:`RwareParallelEnv` is the PettingZoo
``ParallelEnv`` view.

:class:`EnvInfo` reads what an algorithm needs from any TorchRL multi-agent env's specs (agent
group, ``n_agents``, observation shape, ``n_actions`` and the factors of a factorised action,
``state_shape``, masks); :class:`FlattenFactorisedAction` shows a factorised action (RWARE's
movement and message bits, ``msg_bits``) as one flat categorical action;
:class:`MultiAgentKeys` spells a group's keys; :class:`EnvFamily` / :func:`register_family` /
:func:`make_family` are the seam; :class:`PlanarSymmetry` is the rotations and mirrors a planar family
(MPE's ``simple_spread``) declares for replay augmentation.

Every family's env also offers what other TorchRL code reads besides the specs (``group_map``,
a read-only ``max_steps``, ``render(mode="rgb_array")``, ``state_format``: :class:`StateFormat`, and
``info_keys``, the ``("stats", ...)`` counters to leave out of a model's inputs):
:mod:`~warehouse_marl.envs.interop`.

Importing this package registers the shipped families with the seam (the seam itself imports no
family) and needs only torch, torchrl and tensordict: the PettingZoo adapter (pettingzoo,
gymnasium), mpe2, vmas and mlagents-envs are imported when first used; GIFs need imageio (with
Pillow), MP4s the ``video`` extra.
"""

from warehouse_marl.envs import families  # noqa: F401  (fills the seam's registry: FAMILIES)
from warehouse_marl.envs.batched import BatchedWarehouseEnv
from warehouse_marl.envs.factorised_actions import FlattenFactorisedAction
from warehouse_marl.envs.interop import StateFormat
from warehouse_marl.envs.keys import MultiAgentKeys
from warehouse_marl.envs.rware import (
    PARAMETER_NAMES,
    Action,
    Direction,
    ImageLayer,
    Layout,
    ObservationType,
    RewardType,
    RwareEnv,
    WarehouseConfig,
    make_config,
    task_parameters,
)
from warehouse_marl.envs.rware.allocation import TaskAllocation
from warehouse_marl.envs.rware.render import render_state
from warehouse_marl.envs.seam import FAMILIES, EnvFamily, EnvSettings, make_family, register_family
from warehouse_marl.envs.spec_info import ConcatAgentObservations, EnvInfo
from warehouse_marl.envs.symmetry import PlanarSymmetry
from warehouse_marl.envs.video import record_episode, write_video

__all__ = [
    "Action",
    "BatchedWarehouseEnv",
    "ConcatAgentObservations",
    "Direction",
    "EnvFamily",
    "EnvInfo",
    "EnvSettings",
    "FAMILIES",
    "FlattenFactorisedAction",
    "ImageLayer",
    "Layout",
    "MultiAgentKeys",
    "ObservationType",
    "PARAMETER_NAMES",
    "PlanarSymmetry",
    "RewardType",
    "RwareEnv",
    "RwareParallelEnv",
    "StateFormat",
    "TaskAllocation",
    "WarehouseConfig",
    "make_config",
    "make_family",
    "record_episode",
    "register_family",
    "render_state",
    "task_parameters",
    "write_video",
]


def __getattr__(name: str):
    if name == "RwareParallelEnv":  # needs pettingzoo + gymnasium: loaded on first use
        from warehouse_marl.envs import rware

        return rware.RwareParallelEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
