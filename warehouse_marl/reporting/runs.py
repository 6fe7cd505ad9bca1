"""Find run directories and load what a report needs from them (read only: nothing is written here).

A run directory is any folder holding both ``config.yaml`` (the run's full OmegaConf config, as the
trainer saves it) and ``metrics.csv`` (one row per log step, a ``frames`` column, greedy evaluation
rows carrying ``eval/team_return``).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import yaml
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

RUN_FILES = ("config.yaml", "metrics.csv")
EVAL_KEY = "eval/team_return"
SAMPLED_KEY = "eval_sampled/team_return"  # the same policy with sampled actions (PPO, SAC); absent otherwise

# Per env family: the ``env.overrides`` key that sets the episode length, and the length when unset.
EPISODE_LENGTH = {"rware": ("max_steps", 500), "mpe": ("max_cycles", 25), "vmas": ("max_steps", 100),
                  "continuous": ("max_steps", 200)}


class ReportError(Exception):
    """Input a report cannot be made from (the message names the problem)."""


@dataclass(frozen=True)
class Run:
    """One finished (or stopped) training run, as read from its directory.

    ``final_*`` come from the last greedy evaluation row (``final_sampled_return``: the sampled-action
    evaluation of that row, None where the run logs none); ``curve`` is every evaluation row as
    ``(frames, eval/team_return)`` pairs in frame order; ``last_frames`` is the largest frame count in
    ``metrics.csv``; ``wall_time`` the last ``train/wall_time`` (seconds, None if never logged).
    """

    path: Path
    env_name: str
    env_family: str
    env_task: str
    episode_length: int | None
    algo: str
    model: str
    experiment: str | None
    seed: int
    total_frames: int | None
    final_return: float
    final_agent_return: float | None
    final_sampled_return: float | None
    final_frames: int
    last_frames: int
    wall_time: float | None
    curve: tuple[tuple[int, float], ...]
    action_mask: bool = False  # the run's env.action_mask: the policy chose among the allowed actions only
    study_variant: str | None = None  # the study grid entry (config ``study.variant``) that made the run

    @property
    def variant(self) -> str:
        """The algorithm variant: ``algo`` (+ ``model`` unless mlp) (+ ``mask`` with the action mask)
        (+ ``[experiment]``, or ``[study variant]`` when that names more than algorithm, model and
        preset), e.g. ``qmix+gru [quick]``, ``ippo+mask``, ``qmix+gru+mask [qmix_gru_fast_4x32]``. The
        mask is part of the name because it changes what is learned, and so is a study variant that
        adds its own settings to a preset: such runs are different variants, never one pool of seeds."""
        name = self.algo if self.model == "mlp" else f"{self.algo}+{self.model}"
        if self.action_mask:
            name += "+mask"
        label = self.experiment
        if self.study_variant and self.study_variant not in self._names_of_algorithm_and_preset():
            label = self.study_variant
        return f"{name} [{label}]" if label else name

    def _names_of_algorithm_and_preset(self) -> set[str]:
        """Study variant names that select only the algorithm, model and preset (``ippo``,
        ``qmix_gru``, ``qmix_gru_fast``, ``qmix_gru_paper_default``): their runs keep the preset's label."""
        stems = {self.algo, f"{self.algo}_{self.model}"}
        if self.experiment:
            stems |= {f"{stem}_{self.experiment}" for stem in stems} | {self.experiment}
        return stems

    @property
    def protocol(self) -> str:
        return protocol_label(self.episode_length, self.env_family)

    @property
    def cut_short(self) -> bool:
        """True when the run stopped before its configured ``train.total_frames``."""
        return self.total_frames is not None and self.last_frames < self.total_frames


@dataclass(frozen=True)
class SkippedRun:
    """A run directory left out of the report, and why."""

    path: Path
    reason: str


def shown_path(path: Path) -> str:
    """``path`` as a report writes it: relative to the working directory (``os.path.relpath``), so
    that a report committed with its runs names no absolute path of the machine that made it."""
    return os.path.relpath(path, Path.cwd())


# RWARE's two protocols by episode length: the paper's (EPyMARL's gymma default time limit) and the
# standard one (rware's default, the EPyMARL benchmark's).
RWARE_PROTOCOLS = {100: "paper protocol", 500: "standard protocol"}


def protocol_label(episode_length: int | None, family: str | None = None) -> str:
    """``"paper protocol (100-step episodes)"`` / ``"standard protocol (500-step episodes)"`` for
    RWARE, ``"25-step episodes"`` for other lengths and families, ``"episode length unknown"`` for None."""
    if not episode_length:
        return "episode length unknown"
    name = RWARE_PROTOCOLS.get(episode_length) if family == "rware" else None
    return f"{name} ({episode_length}-step episodes)" if name else f"{episode_length}-step episodes"


def find_run_dirs(dirs: Iterable[str | os.PathLike]) -> list[Path]:
    """Every run directory under ``dirs`` (recursively; hidden folders and a run's own subfolders are
    not searched), resolved, sorted, without duplicates.

    Raises ReportError when a DIR does not exist or is not a directory, or when none holds a run.
    """
    dirs = [Path(d) for d in dirs]
    found: set[Path] = set()
    for root in dirs:
        if not root.exists():
            raise ReportError(f"{root}: no such directory")
        if not root.is_dir():
            raise ReportError(f"{root}: not a directory")
        for folder, subdirs, files in os.walk(root):
            if all(name in files for name in RUN_FILES):
                found.add(Path(folder).resolve())
                subdirs[:] = []
            else:
                subdirs[:] = sorted(d for d in subdirs if not d.startswith("."))
    if not found:
        raise ReportError(f"no run directories (folders holding both config.yaml and metrics.csv) under "
                          f"{', '.join(str(d) for d in dirs)}")
    return sorted(found)


def load_runs(dirs: Iterable[str | os.PathLike]) -> tuple[list[Run], list[SkippedRun]]:
    """Load every run under ``dirs``; a run that cannot be used (no evaluation rows, a config without
    the keys a report needs, an unreadable file) is returned as a SkippedRun with the reason."""
    runs, skipped = [], []
    for path in find_run_dirs(dirs):
        try:
            runs.append(load_run(path))
        except (OSError, ValueError, yaml.YAMLError, OmegaConfBaseException) as error:
            skipped.append(SkippedRun(path, str(error)))
    return runs, skipped


def load_run(path: Path) -> Run:
    """Read one run directory. Raises ValueError naming what is missing or malformed."""
    config = OmegaConf.load(path / "config.yaml")
    if not isinstance(config, DictConfig):
        raise ValueError("config.yaml is not a mapping")
    task = _required(config, "env.task")
    rows = _read_metrics(path / "metrics.csv")
    evals = {}  # frames -> (team return, agent return, sampled team return); a repeated frame count keeps its last row
    for row in rows:
        if row.get(EVAL_KEY) is not None:
            evals[int(row["frames"])] = (row[EVAL_KEY], row.get("eval/agent_return"), row.get(SAMPLED_KEY))
    if not evals:
        raise ValueError(f"no evaluation rows ({EVAL_KEY} is empty in every row of metrics.csv)")
    final_frames = next(int(row["frames"]) for row in reversed(rows) if row.get(EVAL_KEY) is not None)
    wall_times = [row["train/wall_time"] for row in rows if row.get("train/wall_time") is not None]
    total_frames = OmegaConf.select(config, "train.total_frames", default=None)
    return Run(
        path=path,
        env_name=str(OmegaConf.select(config, "env.name", default=None) or task),
        env_family=_required(config, "env.family"),
        env_task=task,
        episode_length=episode_length(config),
        algo=_required(config, "algo.name"),
        model=str(OmegaConf.select(config, "model.name", default=None) or "mlp"),
        experiment=_experiment(config, path),
        seed=int(_required(config, "seed")),
        total_frames=None if total_frames is None else int(total_frames),
        final_return=evals[final_frames][0],
        final_agent_return=evals[final_frames][1],
        final_sampled_return=evals[final_frames][2],
        final_frames=final_frames,
        last_frames=int(max(row["frames"] for row in rows)),
        wall_time=wall_times[-1] if wall_times else None,
        curve=tuple((frames, value) for frames, (value, *_) in sorted(evals.items())),
        action_mask=bool(OmegaConf.select(config, "env.action_mask", default=False)),
        study_variant=OmegaConf.select(config, "study.variant", default=None),
    )


def episode_length(config: DictConfig) -> int | None:
    """Steps per episode from ``env.overrides`` (RWARE ``max_steps``, MPE ``max_cycles``, VMAS and the
    continuous warehouse ``max_steps``; null means the family's default: 500, 25, 100, 200). None for an unknown family
    without a ``max_steps`` / ``max_cycles`` override."""
    family = OmegaConf.select(config, "env.family", default=None)
    overrides = OmegaConf.select(config, "env.overrides", default=None) or {}
    key, default = EPISODE_LENGTH.get(family, (None, None))
    if key is None:
        value = overrides.get("max_steps") or overrides.get("max_cycles")
        return int(value) if value else None
    value = overrides.get(key)
    return int(value) if value else default


def _experiment(config: DictConfig, path: Path) -> str | None:
    """The experiment preset: a config key ``experiment`` if the config records one, else the
    ``experiment=NAME`` override Hydra saved in ``.hydra/overrides.yaml``. None for the default."""
    value = OmegaConf.select(config, "experiment", default=None)
    if isinstance(value, DictConfig):
        value = value.get("name")
    overrides = path / ".hydra" / "overrides.yaml"
    if value is None and overrides.is_file():
        for item in OmegaConf.load(overrides) or []:
            key, sep, name = str(item).partition("=")
            if sep and key.lstrip("+~") == "experiment":
                value = name
    return None if value in (None, "", "default") else str(value)


def _required(config: DictConfig, key: str) -> str:
    value = OmegaConf.select(config, key, default=None)
    if value is None or value == "":
        raise ValueError(f"config.yaml has no {key}")
    return str(value)


def _read_metrics(path: Path) -> list[dict[str, float | None]]:
    """``metrics.csv`` as rows of floats (None for an empty cell)."""
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        if not reader.fieldnames or "frames" not in reader.fieldnames:
            raise ValueError("metrics.csv has no 'frames' column")
        rows = []
        for line, row in enumerate(reader, start=2):
            parsed = {}
            for key, text in row.items():
                if key is None or text in (None, ""):
                    continue
                try:
                    parsed[key] = float(text)
                except ValueError:
                    raise ValueError(f"metrics.csv line {line}: {key}={text!r} is not a number") from None
            if parsed.get("frames") is None or not math.isfinite(parsed["frames"]):
                raise ValueError(f"metrics.csv line {line} has no frame count")
            rows.append(parsed)
    return rows
