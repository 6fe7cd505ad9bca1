"""Where metrics go: TorchRL loggers (CSV / wandb / tensorboard), the run's metrics.csv, a progress
bar and a learning-curve plot."""

from __future__ import annotations

import csv
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from torchrl.record.loggers import Logger
from tqdm.auto import tqdm

LOGGERS = ("csv", "wandb", "tensorboard")


def make_torchrl_loggers(backends: Iterable[str], run_dir: Path, exp_name: str, wandb_cfg: Any) -> list[Logger]:
    """Instantiate the configured TorchRL loggers, writing under ``run_dir``.

    wandb runs offline (files in ``run_dir/wandb``) unless ``wandb_cfg.mode == "online"``.
    """
    loggers: list[Logger] = []
    for backend in backends:
        if backend == "csv":
            from torchrl.record.loggers import CSVLogger

            loggers.append(CSVLogger(exp_name="torchrl_csv", log_dir=str(run_dir)))
        elif backend == "tensorboard":
            from torchrl.record.loggers import TensorboardLogger

            loggers.append(TensorboardLogger(exp_name="tensorboard", log_dir=str(run_dir)))
        elif backend == "wandb":
            from torchrl.record.loggers import WandbLogger

            os.environ.setdefault("WANDB_SILENT", "true")
            loggers.append(WandbLogger(exp_name=exp_name, offline=wandb_cfg.mode != "online", save_dir=str(run_dir),
                                       project=wandb_cfg.project, log_env_packages=False))
        else:
            raise ValueError(f"Unknown logger backend {backend!r}; valid choices: {list(LOGGERS)}")
    return loggers


def _number(text: str) -> int | float:
    """A CSV cell back as the number it was written from (counters stay integers)."""
    try:
        return int(text)
    except ValueError:
        return float(text)


class MetricsTable:
    """One row per log step in ``metrics.csv`` (columns grow as new metrics appear)."""

    def __init__(self, path: Path):
        self.path = path
        self.rows: list[dict[str, float]] = []
        if path.is_file():  # a resumed run continues its table
            with open(path, newline="") as handle:
                self.rows = [{k: _number(v) for k, v in row.items() if v != ""} for row in csv.DictReader(handle)]

    def append(self, row: dict[str, float]) -> None:
        self.rows.append(row)
        self._write()

    def truncate_after(self, frames: int) -> None:
        """Drop rows logged after ``frames`` (a resumed run repeats them)."""
        self.rows = [row for row in self.rows if row.get("frames", 0) <= frames]
        self._write()

    def _write(self) -> None:
        columns = list(dict.fromkeys(key for row in self.rows for key in row))
        handle, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=".metrics.", suffix=".csv")
        with os.fdopen(handle, "w", newline="") as out:
            writer = csv.DictWriter(out, fieldnames=columns)
            writer.writeheader()
            writer.writerows(self.rows)
        os.replace(tmp, self.path)


class RunMetrics:
    """Fans each metrics dict out to the table, the TorchRL loggers and the progress bar."""

    def __init__(self, run_dir: Path, total_frames: int, start_frames: int, loggers: list[Logger],
                 progress_bar: bool = True):
        self.table = MetricsTable(run_dir / "metrics.csv")
        self.loggers = loggers
        self.bar = tqdm(total=total_frames, initial=start_frames, unit="frames", unit_scale=True,
                        dynamic_ncols=True, disable=not progress_bar)
        self.latest: dict[str, float] = {}

    def log(self, metrics: dict[str, float], frames: int) -> None:
        self.latest.update(metrics)
        self.table.append({"frames": frames, **metrics})
        for logger in self.loggers:
            for name, value in metrics.items():
                logger.log_scalar(name, value, step=frames)
        postfix = {"fps": f"{self.latest.get('train/fps', 0):,.0f}"}
        for key, label in (("train/team_return", "return"), ("eval/team_return", "eval")):
            if key in self.latest:
                postfix[label] = f"{self.latest[key]:.2f}"
        self.bar.set_postfix(postfix, refresh=False)

    def advance(self, frames: int) -> None:
        self.bar.update(frames)

    def close(self) -> None:
        self.bar.close()
        for logger in self.loggers:
            experiment = getattr(logger, "experiment", None)
            if hasattr(experiment, "finish"):
                experiment.finish()


def plot_learning_curve(metrics_csv: Path, png: Path, title: str = "") -> Path | None:
    """Team return (training episodes, greedy and, where logged, sampled evaluation) against frames."""
    # A Figure without pyplot: no display needed, and the caller's backend (a notebook's inline one) is left alone.
    from matplotlib.figure import Figure

    rows = MetricsTable(metrics_csv).rows
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for key, label in (("train/team_return", "training episodes"), ("eval/team_return", "greedy evaluation"),
                       ("eval_sampled/team_return", "sampled evaluation")):
        points = [(row["frames"], row[key]) for row in rows if key in row]
        if points:
            frames, values = zip(*points)
            ax.plot(frames, values, marker="." if key.startswith("eval") else None, label=label)
    ax.set_xlabel("environment frames")
    ax.set_ylabel("team return per episode")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    return png
