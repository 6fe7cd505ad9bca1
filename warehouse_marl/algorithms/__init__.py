"""Algorithm builders (one file per family); importing this package registers them all."""

from warehouse_marl.algorithms import ppo, random, sac, value_decomposition  # noqa: F401  (registration)
from warehouse_marl.algorithms.base import ALGORITHMS, NEEDS_STATE, AlgorithmParts, EnvInfo, build_algorithm, register

__all__ = ["ALGORITHMS", "NEEDS_STATE", "AlgorithmParts", "EnvInfo", "build_algorithm", "register"]
