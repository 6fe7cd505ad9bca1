"""Run the training app's work in this process: compose the config as ``warehouse-marl-train`` does
(Hydra's compose API over ``warehouse_marl.conf``), turn it into settings and run the ``Trainer``.

A subprocess launch pays a fresh interpreter and a torch import (~5 s, several times that on a busy
machine) before it trains for a second; the few tests that need the real entry point (its argv
handling, its exit codes, a kill) stay in tests/test_training_cli.py. Imported as a plain module,
as ``training_app`` is.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from training_app import compose_app_config, hydra_runtime

from warehouse_marl.training import TrainConfig, Trainer, to_settings


@dataclass
class TrainedRun:
    """A finished in-process run: its ``settings``, the ``trainer`` (family, frames, run_dir) and the
    ``final`` greedy evaluation (``{"eval/team_return": ..., "eval/agent_return": ..., ...}``)."""

    settings: TrainConfig
    trainer: Trainer
    final: dict[str, float]

    @property
    def summary(self) -> str:
        """The start of the app's closing line: ``<algo> on <env name> (<family> <task>, ...)``."""
        return f"{self.settings.algo.name} on {self.trainer.family.describe()}"


def compose_settings(*overrides: str, run_dir: Path) -> TrainConfig:
    """The settings ``warehouse-marl-train *overrides`` would train with, in ``run_dir``: composed as the
    app's job composes them (``training_app.compose_app_config``, Hydra's runtime set while resolving).

    Raises what composition raises (``hydra.errors.ConfigCompositionException`` for an unknown key)
    and ``ValueError`` for a bad value, where the app prints the message and exits non-zero.
    """
    cfg, full = compose_app_config(*overrides, f"run_dir={run_dir}")
    with hydra_runtime(full):
        return to_settings(cfg)


def train(*overrides: str, run_dir: Path) -> TrainedRun:
    """Train as ``warehouse-marl-train *overrides hydra.run.dir=run_dir`` does, in this process.

    The run may set torch's thread count (``threads``) and seeds torch's global generator; both are
    put back afterwards so that the tests after it see the process as it was.
    """
    settings = compose_settings(*overrides, run_dir=run_dir)
    threads = torch.get_num_threads()
    try:
        with torch.random.fork_rng(devices=[]):
            trainer = Trainer(settings)
            final = trainer.run()
    finally:
        torch.set_num_threads(threads)
    return TrainedRun(settings, trainer, final)
