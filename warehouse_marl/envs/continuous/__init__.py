"""A continuous-physics warehouse with LIDAR robots, batched in torch (the paper's Unity stage).

:class:`ContinuousWarehouseEnv` is the TorchRL env; the rules are pure tensor functions in
:mod:`~warehouse_marl.envs.continuous.dynamics`; :class:`ContinuousWarehouseParallelEnv` (PettingZoo)
is loaded on first use.
"""

from warehouse_marl.envs.continuous.config import PARAMETER_NAMES, TASKS, ContinuousWarehouseConfig, make_config
from warehouse_marl.envs.continuous.env import STAT_KEYS, ContinuousWarehouseEnv
from warehouse_marl.envs.continuous.layout import Layout, make_layout
from warehouse_marl.envs.continuous.types import N_ACTIONS, Action, ContinuousState

__all__ = ["Action", "ContinuousState", "ContinuousWarehouseConfig", "ContinuousWarehouseEnv",
           "ContinuousWarehouseParallelEnv", "Layout", "N_ACTIONS", "PARAMETER_NAMES", "STAT_KEYS", "TASKS",
           "make_config", "make_layout"]


def __getattr__(name: str):
    if name == "ContinuousWarehouseParallelEnv":  # needs pettingzoo + gymnasium
        from warehouse_marl.envs.continuous.pettingzoo_env import ContinuousWarehouseParallelEnv

        return ContinuousWarehouseParallelEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
