"""The shared training loop and what it needs: settings, learner, replay, metrics, checkpoints, evaluation.

Public names (each imported on first use, so that ``from warehouse_marl.training.settings import
TrainConfig`` needs neither Hydra nor OmegaConf):

- :class:`Trainer` (``training.trainer``): builds env, algorithm and learner from a
  :class:`TrainConfig` and runs collect -> learn -> log -> evaluate -> checkpoint;
  ``Trainer(config).run()`` returns the final greedy evaluation (``{"eval/team_return": ..., ...}``)
  and writes ``config.yaml``, ``metrics.csv``, ``checkpoints/last.pt`` and ``learning_curve.png``
  into ``config.run_dir``. Needs OmegaConf (to write ``config.yaml``) and matplotlib (the curve).
- Settings (``training.settings``, plain dataclasses with value checks): :class:`TrainConfig`,
  :class:`ModelSettings`, :class:`PPOSettings`, :class:`ValueDecompositionSettings`,
  :class:`SACSettings`, :class:`RandomSettings`, :class:`TrainSettings`, :class:`StudySettings`,
  :class:`LoggerSettings`, :class:`WandbSettings`.
- Hydra glue (``training.config``, needs hydra-core): :func:`register_schemas` registers the
  settings as the ``conf/`` app's schemas, :func:`to_settings` turns a composed config into a
  :class:`TrainConfig`.
- :func:`make_env` (the configured env through the env seam), :func:`save_checkpoint`,
  :func:`load_checkpoint`, :class:`CheckpointError`.
- :func:`read_metrics` (``training.metrics``): a run's ``metrics.csv`` as a pandas DataFrame;
  :class:`TorchThreads` (``training.threads``): the ``threads`` setting (``auto``: the cores this
  process may use and other processes leave free, re-checked at every log row).
"""

from __future__ import annotations

import importlib

_HOMES = {
    "CheckpointError": "checkpoint", "load_checkpoint": "checkpoint", "save_checkpoint": "checkpoint",
    "register_schemas": "config", "to_settings": "config",
    "Trainer": "trainer", "make_env": "trainer", "read_metrics": "metrics", "TorchThreads": "threads",
    "AlgoSettings": "settings", "LoggerSettings": "settings", "ModelSettings": "settings",
    "OffPolicySettings": "settings", "PPOSettings": "settings", "SACSettings": "settings",
    "RandomSettings": "settings", "StudySettings": "settings",
    "TrainConfig": "settings", "TrainSettings": "settings", "ValueDecompositionSettings": "settings",
    "WandbSettings": "settings", "algo_schema_for": "settings",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
