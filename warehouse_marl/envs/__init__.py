"""The Robotic Warehouse (RWARE) as batched tensors: dynamics, TorchRL env, PettingZoo adapter."""

from warehouse_marl.envs.config import PARAMETER_NAMES, WarehouseConfig, make_config
from warehouse_marl.envs.layout import Layout
from warehouse_marl.envs.pettingzoo_env import RwareParallelEnv
from warehouse_marl.envs.rware_env import RwareEnv
from warehouse_marl.envs.tasks import task_parameters
from warehouse_marl.envs.types import Action, Direction, ImageLayer, ObservationType, RewardType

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
