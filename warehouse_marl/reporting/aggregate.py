"""The numbers of a report: per section (env x protocol) and algorithm variant, the IQM and mean of
the final greedy team return with 95% stratified-bootstrap confidence intervals, the probability of
improvement between every pair of variants, and learning-curve bands, all through ``rliable``; and
the same numbers as ``aggregate.csv``, ``improvement.csv`` and ``aggregate.json``.

Scores are arranged the way rliable expects, ``(runs, tasks)``, with one task per section: the
stratified bootstrap resamples seeds with replacement.
"""

from __future__ import annotations

import csv
import itertools
import json
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warehouse_marl.reporting.paper import PaperFigure, paper_figure, paper_figures_for
from warehouse_marl.reporting.runs import ReportError, Run, SkippedRun, protocol_label, shown_path

CONFIDENCE = 0.95
HIGHLIGHT = ("qmix", "ippo")  # the pair the report calls out: P(QMIX > IPPO)
IMPROVEMENT_COLUMNS = ["env", "episode_length", "protocol", "x", "y", "probability", "low", "high", "highlighted"]


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval."""

    value: float
    low: float
    high: float

    def describe(self, digits: int = 2) -> str:
        return f"{self.value:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


@dataclass
class VariantSummary:
    """One algorithm variant's final greedy team returns in one section (``runs`` sorted by seed)."""

    variant: str
    runs: list[Run]
    iqm: Interval
    mean: Interval
    paper: PaperFigure | None

    @property
    def algo(self) -> str:
        return self.runs[0].algo

    @property
    def returns(self) -> np.ndarray:
        return np.array([run.final_return for run in self.runs])

    @property
    def sampled_mean(self) -> float | None:
        """Mean over seeds of the final sampled-action evaluation (None unless every run logged one)."""
        values = [run.final_sampled_return for run in self.runs]
        return None if any(value is None for value in values) else float(np.mean(values))

    @property
    def wall_time(self) -> float | None:
        """Mean final ``train/wall_time`` over the runs that logged one (seconds)."""
        times = [run.wall_time for run in self.runs if run.wall_time is not None]
        return float(np.mean(times)) if times else None


@dataclass(frozen=True)
class Improvement:
    """P(X > Y): the probability that a run of ``x`` beats a run of ``y`` (Mann-Whitney U / n_x n_y)."""

    x: str
    y: str
    probability: Interval
    highlighted: bool


@dataclass(frozen=True)
class Curve:
    """Mean greedy team return over a variant's runs at the frame counts all of them evaluated at,
    with a 95% bootstrap band over seeds at each point (empty when they share none)."""

    variant: str
    frames: list[int]
    mean: list[float]
    low: list[float]
    high: list[float]


@dataclass
class Section:
    """Every run of one env under one protocol (episode length)."""

    env_name: str
    env_family: str
    env_task: str
    episode_length: int | None
    variants: list[VariantSummary]
    improvements: list[Improvement] = field(default_factory=list)
    curves: list[Curve] = field(default_factory=list)

    @property
    def protocol(self) -> str:
        return protocol_label(self.episode_length, self.env_family)

    @property
    def title(self) -> str:
        return f"{self.env_name} ({self.env_family} {self.env_task}), {self.protocol}"

    @property
    def slug(self) -> str:
        """A file-name stem unique to the section, e.g. ``tiny_2ag_100steps``."""
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", self.env_name)
        return f"{stem}_{self.episode_length}steps" if self.episode_length else f"{stem}_unknown_length"

    @property
    def paper_references(self) -> list[PaperFigure]:
        """The paper's figures under this task and protocol (random play included)."""
        return paper_figures_for(self.env_task, self.episode_length)


def aggregate(runs: list[Run], reps: int = 2000, seed: int = 0) -> list[Section]:
    """Group ``runs`` into sections (env name x episode length) and variants, and compute every
    estimate with ``reps`` bootstrap replications. The same ``seed`` starts each bootstrap, so a
    variant's numbers do not depend on which other runs are in the report."""
    if reps < 1:
        raise ReportError(f"the number of bootstrap replications must be >= 1, got {reps}")
    sections = []
    by_section = _group(runs, lambda run: (run.env_name, run.episode_length or 0))
    for _, section_runs in sorted(by_section.items(), key=lambda item: item[0]):
        variants = []
        for name, variant_runs in _variant_groups(section_runs).items():
            variant_runs = sorted(variant_runs, key=lambda run: (run.seed, str(run.path)))
            scores = np.array([[run.final_return] for run in variant_runs])
            first = variant_runs[0]
            variants.append(VariantSummary(
                variant=name, runs=variant_runs,
                iqm=bootstrap(_iqm, scores, reps, seed), mean=bootstrap(_mean, scores, reps, seed),
                paper=paper_figure(first.env_task, first.episode_length, first.algo, first.experiment_label)))
        variants.sort(key=lambda v: (-v.iqm.value, v.variant))
        first = section_runs[0]
        section = Section(first.env_name, first.env_family, first.env_task, first.episode_length, variants)
        section.improvements = [_improvement(a, b, reps, seed) for a, b in itertools.combinations(variants, 2)]
        section.curves = [_curve(v, reps, seed) for v in variants]
        sections.append(section)
    return sections


def bootstrap(func: Callable[..., np.ndarray], scores: np.ndarray | list[np.ndarray], reps: int,
              seed: int) -> Interval:
    """``func``'s point estimate on ``scores`` and its 95% percentile stratified-bootstrap CI, from
    ``rliable.library.get_interval_estimates`` (``func`` returns a one-element array; a list of score
    arrays is resampled independently, as for the probability of improvement)."""
    point, low, high = bootstrap_arrays(func, scores, reps, seed)
    return Interval(float(point[0]), float(low[0]), float(high[0]))


def bootstrap_arrays(func: Callable[..., np.ndarray], scores: np.ndarray | list[np.ndarray], reps: int,
                     seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As :func:`bootstrap` for a ``func`` that returns an array: (point, low, high) arrays."""
    library = _rliable()[0]
    with seeded_numpy(seed):
        point, interval = library.get_interval_estimates({"x": scores}, func, reps=reps,
                                                         confidence_interval_size=CONFIDENCE)
    return np.atleast_1d(point["x"]), interval["x"][0], interval["x"][1]


@contextmanager
def seeded_numpy(seed: int) -> Iterator[None]:
    """Seed NumPy's global RNG for the duration, then restore its state.

    rliable 1.2 draws bootstrap indices with ``np.random.choice`` (its ``random_state`` argument only
    reaches arch's generator, which those draws do not use), so the global RNG is what makes a
    report reproducible.
    """
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _iqm(scores: np.ndarray) -> np.ndarray:
    return np.array([_rliable()[1].aggregate_iqm(scores)])


def _mean(scores: np.ndarray) -> np.ndarray:
    return np.array([_rliable()[1].aggregate_mean(scores)])


def _probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.array([_rliable()[1].probability_of_improvement(x, y)])


def _improvement(a: VariantSummary, b: VariantSummary, reps: int, seed: int) -> Improvement:
    """P(a > b), or P(QMIX > IPPO) for that pair whatever the ranking."""
    highlighted = {a.algo, b.algo} == set(HIGHLIGHT)
    if highlighted and a.algo != HIGHLIGHT[0]:
        a, b = b, a
    scores = [a.returns[:, None], b.returns[:, None]]
    return Improvement(a.variant, b.variant, bootstrap(_probability_of_improvement, scores, reps, seed), highlighted)


def _curve(variant: VariantSummary, reps: int, seed: int) -> Curve:
    """Runs aligned on the frame counts every one of them was evaluated at; the band resamples seeds
    independently at each frame point (rliable's stratified bootstrap on runs x 1 task x points)."""
    common = sorted(set.intersection(*(set(dict(run.curve)) for run in variant.runs)))
    if not common:
        return Curve(variant.variant, [], [], [], [])
    values = np.array([[dict(run.curve)[frames] for frames in common] for run in variant.runs])
    mean, low, high = bootstrap_arrays(lambda s: _rliable()[1].aggregate_mean(s), values[:, None, :], reps, seed)
    return Curve(variant.variant, common, mean.tolist(), low.tolist(), high.tolist())


def _variant_groups(section_runs: list[Run]) -> dict[str, list[Run]]:
    """A section's runs by variant, and by frame budget where one variant ran at several: runs of
    ``random`` at 2M and at 5M steps are two rows, ``random (2.00M steps)`` and ``random (4.99M
    steps)``, never one pool of seeds (a budget is part of what was measured). A variant run at one
    budget keeps its plain name. The budget is ``train.total_frames``, so a run cut short stays with
    the runs of its budget (and is marked as cut short)."""
    groups = {}
    for name, variant_runs in _group(section_runs, lambda run: run.variant).items():
        by_budget = _group(variant_runs, lambda run: run.total_frames)
        if len(by_budget) == 1:
            groups[name] = variant_runs
            continue
        for budget, budget_runs in by_budget.items():  # (aggregate sorts the rows)
            groups[f"{name} ({budget_label(budget)})"] = budget_runs
    return groups


def budget_label(total_frames: int | None) -> str:
    """``4,992,000`` -> ``4.99M steps``, ``30,000`` -> ``30k steps``; None -> ``budget unknown``."""
    if total_frames is None:
        return "budget unknown"
    if total_frames >= 1_000_000:
        return f"{total_frames / 1e6:.2f}M steps"
    return f"{total_frames / 1e3:.0f}k steps"


def _group(runs: list[Run], key: Callable[[Run], object]) -> dict:
    groups: dict = {}
    for run in runs:
        groups.setdefault(key(run), []).append(run)
    return groups


def _rliable():
    """rliable's ``library`` and ``metrics`` modules (a ReportError naming the extra when missing)."""
    try:
        from rliable import library, metrics
    except ImportError as error:
        raise ReportError(f"rliable is needed for the report ({error}): pip install 'warehouse-marl[report]'") from None
    return library, metrics


# ---- tables ----------------------------------------------------------------------------------------

def variant_records(sections: list[Section]) -> list[dict]:
    """One flat row per (section, variant): the columns of ``aggregate.csv``. Per-seed values are
    ``;``-separated in seed order; ``experiment`` is the experiment as the row's label shows it
    (:func:`~warehouse_marl.reporting.runs.experiment_label`, empty where it adds nothing)."""
    rows = []
    for section in sections:
        for v in section.variants:
            first = v.runs[0]
            rows.append({
                "env": section.env_name, "family": section.env_family, "task": section.env_task,
                "episode_length": section.episode_length, "protocol": section.protocol,
                "variant": v.variant, "algo": first.algo, "model": first.model, "experiment": first.experiment_label or "",
                "n_seeds": len(v.runs), "seeds": ";".join(str(run.seed) for run in v.runs),
                "final_returns": ";".join(repr(run.final_return) for run in v.runs),
                "final_sampled_returns": ";".join("" if run.final_sampled_return is None else repr(run.final_sampled_return)
                                                  for run in v.runs),
                "sampled_mean": v.sampled_mean,
                "iqm": v.iqm.value, "iqm_low": v.iqm.low, "iqm_high": v.iqm.high,
                "mean": v.mean.value, "mean_low": v.mean.low, "mean_high": v.mean.high,
                "final_frames_min": min(run.final_frames for run in v.runs),
                "final_frames_max": max(run.final_frames for run in v.runs),
                "wall_time_mean_s": v.wall_time,
                "cut_short_seeds": ";".join(str(run.seed) for run in v.runs if run.cut_short),
                "paper_team_return": v.paper.team_return if v.paper else None,
                "paper_steps": v.paper.steps if v.paper else None,
            })
    return rows


def improvement_records(sections: list[Section]) -> list[dict]:
    """One row per pair of variants in a section: the columns of ``improvement.csv``."""
    return [dict(zip(IMPROVEMENT_COLUMNS, (s.env_name, s.episode_length, s.protocol, i.x, i.y, i.probability.value,
                                           i.probability.low, i.probability.high, i.highlighted)))
            for s in sections for i in s.improvements]


def report_json(sections: list[Section], skipped: list[SkippedRun], settings: dict) -> dict:
    """Everything in the report as one JSON-ready dict: settings, sections (variants with their
    per-seed runs, improvements, curves, paper figures) and the skipped runs."""
    out = []
    for section, records in zip(sections, _split(variant_records(sections), sections)):
        variants = []
        for v, record in zip(section.variants, records):
            record = dict(record, seeds=[run.seed for run in v.runs], final_returns=v.returns.tolist(),
                          cut_short_seeds=[run.seed for run in v.runs if run.cut_short], runs=[{
                "seed": run.seed, "final_return": run.final_return, "final_agent_return": run.final_agent_return,
                "final_sampled_return": run.final_sampled_return,
                "final_frames": run.final_frames, "last_frames": run.last_frames, "total_frames": run.total_frames,
                "cut_short": run.cut_short, "wall_time_s": run.wall_time, "path": shown_path(run.path)} for run in v.runs])
            variants.append(record)
        out.append({"env": section.env_name, "family": section.env_family, "task": section.env_task,
                    "episode_length": section.episode_length, "protocol": section.protocol, "variants": variants,
                    "improvements": improvement_records([section]),
                    "curves": [vars(curve) for curve in section.curves],
                    "paper": [vars(figure) for figure in section.paper_references]})
    return {"settings": settings, "sections": out,
            "skipped": [{"path": shown_path(s.path), "reason": s.reason} for s in skipped]}


def write_tables(sections: list[Section], skipped: list[SkippedRun], out: Path, settings: dict) -> list[Path]:
    """Write ``aggregate.csv``, ``improvement.csv`` and ``aggregate.json`` into ``out``; returns their paths."""
    paths = [out / "aggregate.csv", out / "improvement.csv", out / "aggregate.json"]
    for path, rows in zip(paths, (variant_records(sections), improvement_records(sections))):
        columns = list(rows[0]) if rows else IMPROVEMENT_COLUMNS  # only a one-variant report has no pairs
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows(rows)
    paths[2].write_text(json.dumps(report_json(sections, skipped, settings), indent=2) + "\n")
    return paths


def _split(rows: list[dict], sections: list[Section]) -> Iterator[list[dict]]:
    start = 0
    for section in sections:
        yield rows[start:start + len(section.variants)]
        start += len(section.variants)
