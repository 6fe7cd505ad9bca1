"""The shared training loop and what it needs: learner, replay, metrics, checkpoints, evaluation."""

from warehouse_marl.training.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from warehouse_marl.training.config import TrainConfig, register_schemas, to_settings
from warehouse_marl.training.trainer import Trainer, make_env

__all__ = ["CheckpointError", "TrainConfig", "Trainer", "load_checkpoint", "make_env", "register_schemas",
           "save_checkpoint", "to_settings"]
