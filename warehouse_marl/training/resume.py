"""``resume=auto``: what a run directory holds decides whether a run is skipped, resumed or started.

Studies run with ``resume=auto`` in directories named by what the run is, so that a rerun of the
same command finds its runs: a finished run is skipped, an interrupted one resumes from
``checkpoints/last.pt``, and nothing is overwritten or deleted.
"""

from __future__ import annotations

import csv
import shutil
import sys
import time
from pathlib import Path

from warehouse_marl.training.checkpoint import CheckpointError, load_checkpoint
from warehouse_marl.training.settings import TrainConfig
from warehouse_marl.training.trainer import RUN_FILES

EVAL_KEY = "eval/team_return"


def final_evaluation(run_dir: Path) -> float | None:
    """The greedy team return of the last evaluation row of ``metrics.csv``, None without one."""
    path = Path(run_dir) / "metrics.csv"
    if not path.is_file():
        return None
    with open(path, newline="") as handle:
        values = [row[EVAL_KEY] for row in csv.DictReader(handle) if row.get(EVAL_KEY)]
    return float(values[-1]) if values else None


def finished_return(run_dir: Path, total_frames: int) -> float | None:
    """The final greedy team return of a run that finished ``total_frames``, else None.

    Finished: ``checkpoints/last.pt`` holds ``total_frames`` or more and ``metrics.csv`` has an
    evaluation row at that frame count (the final evaluation comes before the last save).
    """
    run_dir = Path(run_dir)
    last = run_dir / "checkpoints" / "last.pt"
    if not last.is_file():
        return None
    try:
        frames = int(load_checkpoint(last)["frames"])
    except (CheckpointError, KeyError):
        return None
    final = final_evaluation(run_dir)
    if frames >= total_frames and final is not None and _evaluated_at(run_dir, frames):
        return final
    return None


def prepare_run_dir(run_dir: Path, total_frames: int) -> tuple[str, float | None]:
    """What ``resume=auto`` does in ``run_dir``: ``("finished", final return)``, ``("resume", None)``
    or ``("start", None)``.

    Finished: see :func:`finished_return`. Resume: a readable checkpoint exists. Start: no
    checkpoint; a run started there earlier that died before its first checkpoint is moved, whole,
    to ``<parent>/.incomplete/<name>-<time>`` (hidden: reports skip it), never deleted.
    """
    run_dir = Path(run_dir)
    final = finished_return(run_dir, total_frames)
    if final is not None:
        return "finished", final
    last = run_dir / "checkpoints" / "last.pt"
    if last.is_file():
        try:
            load_checkpoint(last)
            return "resume", None
        except CheckpointError:
            pass  # unreadable: keep it with the rest of the directory, below
    if any((run_dir / name).exists() for name in RUN_FILES):
        aside = run_dir.parent / ".incomplete" / f"{run_dir.name}-{time.strftime('%Y%m%d-%H%M%S')}"
        aside.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(run_dir), str(aside))
        print(f"resume=auto: {run_dir} held a run without a usable checkpoint; moved it to {aside}", file=sys.stderr)
    return "start", None


def resolve_auto_resume(config: TrainConfig) -> float | None:
    """Turn ``config.resume == "auto"`` into what :class:`~warehouse_marl.training.trainer.Trainer` takes.

    Returns the final greedy team return of a run that already finished in ``config.run_dir`` (the
    caller skips it); otherwise sets ``config.resume`` to True (continue the checkpoint) or False
    (start) and returns None. Any other ``resume`` is left as it is.
    """
    if config.resume != "auto":
        return None
    state, final = prepare_run_dir(Path(config.run_dir), config.train.total_frames)
    if state == "finished":
        return final
    config.resume = state == "resume"
    return None


def _evaluated_at(run_dir: Path, frames: int) -> bool:
    with open(run_dir / "metrics.csv", newline="") as handle:
        return any(row.get(EVAL_KEY) and int(float(row["frames"])) >= frames for row in csv.DictReader(handle))
