"""``warehouse-marl-study``: a study (``conf/study/NAME.yaml``) as one Hydra multirun.

    warehouse-marl-study paper                                   # the paper's grid, sequentially
    warehouse-marl-study paper study.frames=200000 study.seeds=2 hydra/launcher=joblib
    warehouse-marl-study paper hydra/launcher=slurm hydra.launcher.partition=gpu
    warehouse-marl-study mpe hydra/launcher=ray_local
    warehouse-marl-study export studies/paper/paper_protocol_200000_frames results/paper_quick
    warehouse-marl-study list

A study config sets the grid (``hydra.sweeper.params``: ``variant`` x ``env`` x ``seed``), the budget
(``study.frames``, ``study.seeds``), the protocol (``study.protocol``: RWARE episode length) and where
the runs go: ``studies/<name>/<protocol>_protocol_<frames>/<variant>/<env>/seed_<n>``, a path that
depends only on what the run is, so a rerun of the same command finds its runs: a finished run is
skipped, an interrupted one resumes from ``checkpoints/last.pt`` (``resume=auto``), and nothing is
overwritten. ``export`` copies the small, machine-independent files of a study's finished runs
(``--all``: every run) into ``results/``.

This module also registers the OmegaConf resolvers the configs use (``threads_per_job``,
``choice``, ``protocol_episode_steps``, ``fraction``, ``budget_name``).
"""

from __future__ import annotations

import csv
import re
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from omegaconf import OmegaConf

from warehouse_marl.training.config import protocol_episode_steps
from warehouse_marl.training.threads import (  # noqa: F401  (re-exported: their earlier home)
    available_cpus,
    threads_of_current_launcher,
    threads_per_job,
)

STUDY_DIR = Path(__file__).resolve().parent.parent / "conf" / "study"
# What the report and a reader need from a run directory; everything else stays behind.
EXPORTED_FILES = ("config.yaml", "metrics.csv", "learning_curve.png", ".hydra/overrides.yaml")
MAX_EXPORTED_GIF = 300_000  # bytes: an evaluation GIF is copied only when smaller


# ---------------------------------------------------------------------------------------------- resolvers
def group_choice(group: str, default: str | None = None) -> str | None:
    """The option chosen for config group ``group`` (``hydra.runtime.choices``); ``default`` when none
    is, or outside a Hydra app (a config composed with ``hydra.compose`` has no runtime)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return default
    chosen = HydraConfig.get().runtime.choices.get(group)
    return default if chosen is None else chosen


def fraction(frames: int, parts: int) -> int:
    """``frames // parts``, at least 1 (log / evaluation / checkpoint intervals from a budget)."""
    return max(int(frames) // int(parts), 1)


def budget_name(frames: int | None) -> str:
    """A study directory's budget part: ``200000_frames``, or ``tuned_frames`` when each run keeps its own."""
    return "tuned_frames" if frames is None else f"{int(frames)}_frames"


def register_resolvers() -> None:
    for name, function in (("threads_per_job", threads_of_current_launcher), ("choice", group_choice),
                           ("protocol_episode_steps", protocol_episode_steps),
                           ("fraction", fraction), ("budget_name", budget_name)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, function)


register_resolvers()


# ---------------------------------------------------------------------------------------------- resume=auto
def final_evaluation(run_dir: Path) -> float | None:
    """The greedy team return of the last evaluation row of ``metrics.csv``, None without one."""
    path = run_dir / "metrics.csv"
    if not path.is_file():
        return None
    with open(path, newline="") as handle:
        values = [row["eval/team_return"] for row in csv.DictReader(handle) if row.get("eval/team_return")]
    return float(values[-1]) if values else None


def finished_return(run_dir: Path, total_frames: int) -> float | None:
    """The final greedy team return of a run that finished ``total_frames``, else None.

    Finished: ``checkpoints/last.pt`` holds ``total_frames`` or more and ``metrics.csv`` has an
    evaluation row at that frame count (the final evaluation comes before the last save).
    """
    from warehouse_marl.training.checkpoint import CheckpointError, load_checkpoint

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
    from warehouse_marl.training.checkpoint import CheckpointError, load_checkpoint
    from warehouse_marl.training.trainer import RUN_FILES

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


def _evaluated_at(run_dir: Path, frames: int) -> bool:
    with open(run_dir / "metrics.csv", newline="") as handle:
        return any(row.get("eval/team_return") and int(float(row["frames"])) >= frames
                   for row in csv.DictReader(handle))


# ---------------------------------------------------------------------------------------------- export
ABSOLUTE_PATH = re.compile(r"(?<![\w.])/(?:work|home|tmp|root|Users|scratch|mnt|opt|var)/")


def export_study(source: Path, out: Path, finished_only: bool = True) -> list[Path]:
    """Copy every run directory under ``source`` into ``out`` (same relative layout) with only the
    files a report needs: ``config.yaml``, ``metrics.csv``, ``learning_curve.png``,
    ``.hydra/overrides.yaml``, and ``eval_episode.gif`` when under 300 kB. No checkpoints, no logs,
    no Hydra runtime files (they name this machine's paths). With ``finished_only``, runs still in
    progress or interrupted (see :func:`finished_return`) are left out. Refuses to replace a file
    already in ``out`` with different content, and any copied text file naming an absolute path.
    """
    from warehouse_marl.reporting.runs import find_run_dirs

    source, out = Path(source), Path(out)
    copied = []
    for run_dir in find_run_dirs([source]):
        if finished_only:
            total = OmegaConf.select(OmegaConf.load(run_dir / "config.yaml"), "train.total_frames", default=None)
            if total is None or finished_return(run_dir, int(total)) is None:
                continue
        target = out / run_dir.relative_to(source.resolve())
        names = list(EXPORTED_FILES)
        gif = run_dir / "eval_episode.gif"
        if gif.is_file() and gif.stat().st_size < MAX_EXPORTED_GIF:
            names.append(gif.name)
        for name in names:
            path = run_dir / name
            if not path.is_file():
                continue
            data = path.read_bytes()
            if path.suffix in (".yaml", ".csv") and ABSOLUTE_PATH.search(data.decode(errors="replace")):
                raise ValueError(f"{path} names an absolute path ({ABSOLUTE_PATH.search(data.decode()).group(0)}...); "
                                 f"results/ must not: fix the file or leave it out")
            destination = target / name
            if destination.exists() and destination.read_bytes() != data:
                raise ValueError(f"{destination} exists with other content; it is left untouched (export into an "
                                 f"empty folder, or remove it first)")
            destination.parent.mkdir(parents=True, exist_ok=True)
            destination.write_bytes(data)
            copied.append(destination)
    return copied


# ---------------------------------------------------------------------------------------------- the CLI
def study_names() -> list[str]:
    """The studies shipped in ``conf/study/`` (installed as ``warehouse_marl.conf.study``)."""
    from importlib import resources

    try:
        folder = resources.files("warehouse_marl.conf") / "study"
        names = [entry.name for entry in folder.iterdir()]
    except (ModuleNotFoundError, FileNotFoundError):
        names = [path.name for path in STUDY_DIR.glob("*.yaml")]
    return sorted(name[:-5] for name in names if name.endswith(".yaml"))


USAGE = ("usage: warehouse-marl-study NAME [OVERRIDE ...] | export SWEEP_DIR OUT [--all] | list\n"
         "  NAME: a study of conf/study/ ({names}); OVERRIDES as for warehouse-marl-train, e.g.\n"
         "  study.frames=200000 study.seeds=2 study.protocol=paper|standard hydra/launcher=joblib")


def main(arguments: Sequence[str] | None = None) -> None:
    arguments = list(sys.argv[1:] if arguments is None else arguments)
    names = study_names()
    usage = USAGE.format(names=", ".join(names))
    if not arguments or arguments[0] in ("-h", "--help"):
        print(usage)
        raise SystemExit(0 if arguments else 2)
    command, rest = arguments[0], arguments[1:]
    if command == "list":
        print("\n".join(names))
        return
    if command == "export":
        every = "--all" in rest
        rest = [a for a in rest if a != "--all"]
        if len(rest) != 2:
            raise SystemExit(f"warehouse-marl-study: export needs SWEEP_DIR and OUT\n{usage}")
        from warehouse_marl.reporting.runs import ReportError

        try:
            copied = export_study(Path(rest[0]), Path(rest[1]), finished_only=not every)
        except (ValueError, ReportError) as error:
            raise SystemExit(f"warehouse-marl-study: {error}") from None
        print(f"warehouse-marl-study: copied {len(copied)} files into {rest[1]}")
        return
    if command not in names:
        raise SystemExit(f"warehouse-marl-study: unknown study {command!r}; valid choices: {names} "
                         f"(or export, list)\n{usage}")
    bad = [a for a in rest if a in ("-m", "--multirun") or a.split("=")[0].lstrip("+~") in ("study", "variant")]
    if bad:
        raise SystemExit(f"warehouse-marl-study: {bad[0]!r} is set by the study itself; pass overrides such as "
                         f"study.frames=... or hydra/launcher=...")
    from warehouse_marl import train

    train.check_overrides([f"study={command}", *rest])
    sys.argv = [sys.argv[0], "--multirun", f"study={command}", *rest]
    train.run()


if __name__ == "__main__":
    main()
