"""The Robotic Warehouse (RWARE) as batched tensors: pure rules, the TorchRL env, rendering.

The rules (``dynamics``, ``movement``, ``observations``) are pure tensor functions of a typed
:class:`~warehouse_marl.envs.rware.types.WarehouseState`; :class:`RwareEnv` wraps them as a TorchRL
``EnvBase``. The PettingZoo adapter lives in ``pettingzoo_env`` (imported on demand: it needs
pettingzoo and gymnasium).
"""

from warehouse_marl.envs.rware.config import PARAMETER_NAMES, WarehouseConfig, make_config
from warehouse_marl.envs.rware.layout import Layout
from warehouse_marl.envs.rware.rware_env import RwareEnv
from warehouse_marl.envs.rware.tasks import task_parameters
from warehouse_marl.envs.rware.types import Action, Direction, ImageLayer, ObservationType, RewardType

__all__ = [
    "Action",
    "Direction",
    "ImageLayer",
    "Layout",
    "ObservationType",
    "PARAMETER_NAMES",
    "RewardType",
    "RwareEnv",
    "RwareParallelEnv",
    "WarehouseConfig",
    "make_config",
    "task_parameters",
]


def __getattr__(name: str):
    if name == "RwareParallelEnv":  # needs pettingzoo + gymnasium: loaded on first use
        from warehouse_marl.envs.rware.pettingzoo_env import RwareParallelEnv

        return RwareParallelEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
