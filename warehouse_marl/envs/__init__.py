"""Environments: RWARE (``envs.rware``), adapters for MPE (``envs.mpe``) and VMAS (``envs.vmas``), and
the seam the trainer reaches them through (``envs.seam``, ``envs.spec_info``, ``envs.keys``).

Importing this package needs only torch, torchrl and tensordict: the PettingZoo adapter, mpe2 and
vmas are imported when first used.
"""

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
from warehouse_marl.envs.seam import FAMILIES, EnvFamily, EnvSettings, make_family, register_family
from warehouse_marl.envs.spec_info import ConcatAgentObservations, EnvInfo

__all__ = [
    "Action",
    "ConcatAgentObservations",
    "Direction",
    "EnvFamily",
    "EnvInfo",
    "EnvSettings",
    "FAMILIES",
    "ImageLayer",
    "Layout",
    "MultiAgentKeys",
    "ObservationType",
    "PARAMETER_NAMES",
    "RewardType",
    "RwareEnv",
    "RwareParallelEnv",
    "WarehouseConfig",
    "make_config",
    "make_family",
    "register_family",
    "task_parameters",
]


def __getattr__(name: str):
    if name == "RwareParallelEnv":  # needs pettingzoo + gymnasium: loaded on first use
        from warehouse_marl.envs import rware

        return rware.RwareParallelEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
