"""Where metrics go: the run's ``metrics.csv`` (:class:`MetricsTable`, the one CSV), optional TorchRL
loggers (tensorboard / wandb), a progress bar and a learning-curve plot."""

from __future__ import annotations

import csv
import io
import os
import sys
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from torchrl.record.loggers import Logger
from tqdm.auto import tqdm

if TYPE_CHECKING:
    import pandas as pd

# "csv" is metrics.csv, which every run writes (the backend name stays valid for saved configs).
LOGGERS = ("csv", "wandb", "tensorboard")
# A log step slower than this fraction of the run's best frames/s (after the first, warm-up, row) warns.
SLOW_FRACTION = 1 / 3


def make_torchrl_loggers(backends: Iterable[str], run_dir: Path, exp_name: str, wandb_cfg: Any) -> list[Logger]:
    """Instantiate the configured TorchRL loggers besides ``metrics.csv``, writing under ``run_dir``.

    ``csv`` adds none (metrics.csv is the run's CSV); wandb runs offline (files in ``run_dir/wandb``)
    unless ``wandb_cfg.mode == "online"``.
    """
    loggers: list[Logger] = []
    for backend in backends:
        if backend == "csv":
            continue
        if backend == "tensorboard":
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


def read_metrics(path: str | Path) -> pd.DataFrame:
    """A run's ``metrics.csv``: one row per log step, a ``frames`` column, NaN where a row has no value."""
    import pandas as pd  # on use: the settings and the Trainer's import need no pandas

    return pd.read_csv(path)


class MetricsTable:
    """The run's ``metrics.csv``, the one metrics writer: one row per log step, appended.

    The header is every column in the order it first appeared (``frames``, the ``train/...`` and
    ``loss/...`` scalars, then ``eval/...``), a cell is empty where a row has no value. Rows are
    appended to the file, one ``write`` each; a row that brings a column the header lacks (the loss
    names are known only after the first update, evaluation columns at the first evaluation: a few
    rows per run) rewrites the file once with the widened header, atomically. The text of earlier
    rows is kept as written.
    """

    def __init__(self, path: Path):
        self.path = path
        self.columns: list[str] = []
        if path.is_file() and path.stat().st_size:  # a resumed run continues its table
            self.columns = list(self._read_text().columns)

    def _read_text(self) -> pd.DataFrame:
        """The table as written (strings, empty cells as ""), so that a rewrite keeps every cell's text."""
        import pandas as pd

        return pd.read_csv(self.path, dtype=str, keep_default_na=False)

    def append(self, row: dict[str, float]) -> None:
        new = [key for key in row if key not in self.columns]
        if new:
            import pandas as pd

            line = pd.DataFrame([{key: str(value) for key, value in row.items()}], dtype=str)
            table = pd.concat([self._read_text(), line], ignore_index=True) if self.columns else line
            self.columns += new
            self._rewrite(table)
            return
        text = io.StringIO()
        csv.DictWriter(text, fieldnames=self.columns).writerow(row)
        with open(self.path, "a", newline="") as handle:
            handle.write(text.getvalue())

    def truncate_after(self, frames: int) -> None:
        """Drop rows logged after ``frames`` (a resumed run repeats them)."""
        if not self.columns:
            return
        import pandas as pd

        table = self._read_text()
        self._rewrite(table[pd.to_numeric(table["frames"]) <= frames])

    def _rewrite(self, table: pd.DataFrame) -> None:
        table = table.reindex(columns=self.columns).fillna("")
        handle, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=".metrics.", suffix=".csv")
        with os.fdopen(handle, "w", newline="") as out:
            table.to_csv(out, index=False, lineterminator="\r\n")
        os.replace(tmp, self.path)


def slowdown_warning(fps: float, best_fps: float, cause: str) -> str | None:
    """A warning when ``fps`` fell below :data:`SLOW_FRACTION` of the run's best, naming ``cause``; else None."""
    if best_fps <= 0 or fps >= SLOW_FRACTION * best_fps:
        return None
    return f"slow: {fps:,.0f} frames/s, {fps / best_fps:.0%} of this run's best {best_fps:,.0f}; likely cause: {cause}"


class RunMetrics:
    """Fans each metrics dict out to the table, the TorchRL loggers and the progress bar.

    ``slowdown_cause`` names what most likely slows the run down (e.g.
    :meth:`~warehouse_marl.training.threads.TorchThreads.likely_slowdown_cause`); with it, a log row
    whose ``train/fps`` is far below the run's best after warm-up shows :func:`slowdown_warning` as
    the progress bar's description (and once on stderr each time the run turns slow).
    """

    def __init__(self, run_dir: Path, total_frames: int, start_frames: int, loggers: list[Logger],
                 progress_bar: bool = True, slowdown_cause: Callable[[], str] | None = None):
        self.table = MetricsTable(run_dir / "metrics.csv")
        self.loggers = loggers
        self.bar = tqdm(total=total_frames, initial=start_frames, unit="frames", unit_scale=True,
                        dynamic_ncols=True, disable=not progress_bar)
        self.latest: dict[str, float] = {}
        self.slowdown_cause = slowdown_cause
        self.fps_rows = 0
        self.best_fps = 0.0
        self.warning: str | None = None
        self.postfix: dict[str, str] = {}

    def log(self, metrics: dict[str, float], frames: int) -> None:
        self.latest.update(metrics)
        self.table.append({"frames": frames, **metrics})
        for logger in self.loggers:
            for name, value in metrics.items():
                logger.log_scalar(name, value, step=frames)
        if "train/fps" in metrics:
            self._check_speed(metrics["train/fps"])
        self.postfix.update(fps=f"{self.latest.get('train/fps', 0):,.0f}")
        for key, label in (("train/team_return", "return"), ("eval/team_return", "eval")):
            if key in self.latest:
                self.postfix[label] = f"{self.latest[key]:.2f}"
        self.bar.set_postfix(self.postfix, refresh=False)

    def note(self, **values: str) -> None:
        """Extra progress-bar fields (e.g. the torch thread count)."""
        self.postfix.update(values)
        self.bar.set_postfix(self.postfix, refresh=False)

    def _check_speed(self, fps: float) -> None:
        self.fps_rows += 1
        if self.fps_rows == 1 or self.slowdown_cause is None:  # the first row includes warm-up
            return
        warning = slowdown_warning(fps, self.best_fps, self.slowdown_cause())
        self.best_fps = max(self.best_fps, fps)
        if warning and not self.warning:
            tqdm.write(warning, file=sys.stderr)
        self.warning = warning
        self.bar.set_description_str(warning or "", refresh=False)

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

    table = read_metrics(metrics_csv)
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for key, label in (("train/team_return", "training episodes"), ("eval/team_return", "greedy evaluation"),
                       ("eval_sampled/team_return", "sampled evaluation")):
        points = table[["frames", key]].dropna() if key in table else table.iloc[:0]
        if len(points):
            ax.plot(points["frames"], points[key], marker="." if key.startswith("eval") else None, label=label)
    ax.set_xlabel("environment frames")
    ax.set_ylabel("team return per episode")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    return png
