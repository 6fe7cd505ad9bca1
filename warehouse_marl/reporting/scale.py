"""The scale figures of a report: throughput and compute per step against the number of robots.

For RWARE runs on the scale ladder's tasks (tiny-2ag, small-4ag, medium-6ag, scale-8ag ... scale-128ag:
one task per fleet size) at one episode length that cover at least two fleet sizes (the scale study,
``conf/study/scale.yaml``), per algorithm variant and fleet size:

- **deliveries per robot-step**: a run's deliveries per episode in its final greedy evaluation
  (``eval/deliveries``, the env's count of requested shelves put on a goal) over robots x episode
  steps, the field's throughput unit; mean over seeds with the report's 95 % stratified-bootstrap CI
  (:func:`warehouse_marl.reporting.aggregate.bootstrap`). A run that logged no ``eval/deliveries``
  counts its final greedy team return instead where that is the number of deliveries: RWARE's
  ``individual`` reward (its default) pays +1 to the one robot that delivers, so the team return (the
  sum over robots) counts each delivery once; ``global`` pays every robot and ``two_stage`` also pays
  for returning a shelf, so such runs without the statistic are left out.
- **planning / inference time per step** (ms per env-step of one warehouse): the mean of the run's
  ``planner/ms_per_step`` rows where it logs them (the planner's own clock), else of its evaluation rows'
  ``eval/ms_per_step`` (the policy's calls during greedy evaluation, env stepping excluded:
  :func:`warehouse_marl.training.episodes.run_episodes`).
- **the travel-distance upper bound** of each rung (:func:`warehouse_marl.algorithms.planning.travel_bound`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from warehouse_marl.reporting.aggregate import Interval, _mean, bootstrap
from warehouse_marl.reporting.runs import Run, read_metrics_rows

DELIVERIES_KEY = "eval/deliveries"
PLANNER_TIME_KEY = "planner/ms_per_step"
INFERENCE_TIME_KEY = "eval/ms_per_step"
# RWARE reward types under which a greedy team return is the episode's number of deliveries
DELIVERY_COUNTING_REWARDS = (None, "individual")


@dataclass(frozen=True)
class FleetRun:
    """What the scale figures read from one run."""

    run: Run
    robots: int
    deliveries_per_robot_step: float | None
    ms_per_step: float | None


@dataclass(frozen=True)
class FleetPoint:
    """One variant at one fleet size: deliveries per robot-step (mean over seeds, 95 % CI) and the mean
    planning / inference time per step (None where no run logged one)."""

    variant: str
    robots: int
    seeds: tuple[int, ...]
    values: tuple[float, ...]
    per_robot_step: Interval
    ms_per_step: float | None


@dataclass
class FleetFigure:
    """Every RWARE run at one episode length, as points per variant and fleet size; ``bounds``: robots ->
    the travel-distance bound in deliveries per robot-step (of the rung's task)."""

    episode_length: int
    points: list[FleetPoint]
    bounds: dict[int, float] = field(default_factory=dict)

    @property
    def slug(self) -> str:
        return f"{self.episode_length}steps"

    @property
    def variants(self) -> list[str]:
        return list(dict.fromkeys(point.variant for point in self.points))

    def line(self, variant: str) -> list[FleetPoint]:
        return sorted((p for p in self.points if p.variant == variant), key=lambda p: p.robots)


def _config(run: Run):
    return OmegaConf.load(run.path / "config.yaml")


def _rware_config(run: Run):
    """RWARE's config of the run's task with its recorded overrides (robots, requests, layout)."""
    from warehouse_marl.envs.rware.config import make_config

    overrides = OmegaConf.to_container(OmegaConf.select(_config(run), "env.overrides", default=None) or {})
    return make_config(run.env_task, **{key: value for key, value in overrides.items() if value is not None})


def deliveries_per_robot_step(final_row: dict[str, float], robots: int, episode_steps: int,
                              reward_type: str | None = None) -> float | None:
    """Deliveries per robot-step of a final evaluation row: ``eval/deliveries / (robots x episode_steps)``;
    without ``eval/deliveries``, ``eval/team_return`` where it counts deliveries (RWARE's ``individual``
    reward, see the module docstring); None otherwise."""
    if DELIVERIES_KEY in final_row:
        deliveries = final_row[DELIVERIES_KEY]
    elif reward_type in DELIVERY_COUNTING_REWARDS and "eval/team_return" in final_row:
        deliveries = final_row["eval/team_return"]
    else:
        return None
    return deliveries / (robots * episode_steps)


def step_time(rows: list[dict[str, float]]) -> float | None:
    """Mean ms per env-step: of ``planner/ms_per_step`` where the run logs it, else of ``eval/ms_per_step``."""
    for key in (PLANNER_TIME_KEY, INFERENCE_TIME_KEY):
        values = [row[key] for row in rows if key in row and math.isfinite(row[key])]
        if values:
            return float(np.mean(values))
    return None


def fleet_run(run: Run) -> FleetRun | None:
    """The run's fleet size, throughput and step time; None for a run outside RWARE's ladder
    (``envs.rware.tasks.LADDER_TASKS``: one task per fleet size) or of unknown episode length."""
    from warehouse_marl.envs.rware.tasks import LADDER_TASKS

    if run.env_family != "rware" or run.env_task not in LADDER_TASKS or not run.episode_length:
        return None
    config = _rware_config(run)
    rows = read_metrics_rows(run.path / "metrics.csv")
    final = next(row for row in reversed(rows) if row.get("eval/team_return") is not None
                 and int(row["frames"]) == run.final_frames)
    reward = OmegaConf.select(_config(run), "env.overrides.reward_type", default=None)
    return FleetRun(run, config.n_agents, deliveries_per_robot_step(final, config.n_agents, run.episode_length, reward),
                    step_time(rows))


def fleet_figures(runs: Iterable[Run], reps: int = 2000, seed: int = 0, bounds: bool = True) -> list[FleetFigure]:
    """One :class:`FleetFigure` per RWARE episode length whose runs cover at least two fleet sizes; the CI of
    each point is the report's bootstrap (``reps``, ``seed``) over the seeds. ``bounds``: also compute each
    rung's travel-distance bound (a few seconds at 128 robots)."""
    by_length: dict[int, list[FleetRun]] = {}
    for run in runs:
        record = fleet_run(run)
        if record is not None and record.deliveries_per_robot_step is not None:
            by_length.setdefault(run.episode_length, []).append(record)
    figures = []
    for length, records in sorted(by_length.items()):
        if len({record.robots for record in records}) < 2:
            continue
        points = []
        groups: dict[tuple[str, int], list[FleetRun]] = {}
        for record in records:
            groups.setdefault((record.run.variant, record.robots), []).append(record)
        for (variant, robots), group in groups.items():
            group.sort(key=lambda r: (r.run.seed, str(r.run.path)))
            values = np.array([[r.deliveries_per_robot_step] for r in group])
            times = [r.ms_per_step for r in group if r.ms_per_step is not None]
            points.append(FleetPoint(variant, robots, tuple(r.run.seed for r in group), tuple(values[:, 0].tolist()),
                                     bootstrap(_mean, values, reps, seed), float(np.mean(times)) if times else None))
        points.sort(key=lambda p: (p.variant, p.robots))
        figure = FleetFigure(length, points)
        if bounds:
            figure.bounds = travel_bounds({record.robots: record.run for record in records}, length)
        figures.append(figure)
    return figures


def travel_bounds(run_by_robots: dict[int, Run], episode_steps: int) -> dict[int, float]:
    """Robots -> the travel-distance bound (deliveries per robot-step) of the task one run at that fleet size ran."""
    from warehouse_marl.algorithms.planning import travel_bound

    out = {}
    for robots, run in sorted(run_by_robots.items()):
        config = _rware_config(run)
        out[robots] = travel_bound(config.floor_plan, config.n_agents, config.request_queue_size,
                                   episode_steps).per_robot_step
    return out


FLEET_COLUMNS = ["episode_length", "variant", "robots", "n_seeds", "seeds", "deliveries_per_robot_step",
                 "mean", "low", "high", "travel_bound", "share_of_bound", "ms_per_step"]


def fleet_records(figures: list[FleetFigure]) -> list[dict]:
    """One row per figure point: the columns of ``fleet.csv``."""
    rows = []
    for figure in figures:
        for p in figure.points:
            bound = figure.bounds.get(p.robots)
            rows.append(dict(zip(FLEET_COLUMNS, (
                figure.episode_length, p.variant, p.robots, len(p.seeds), ";".join(map(str, p.seeds)),
                ";".join(repr(v) for v in p.values), p.per_robot_step.value, p.per_robot_step.low, p.per_robot_step.high,
                bound, None if bound is None else p.per_robot_step.value / bound, p.ms_per_step))))
    return rows


def write_fleet_table(figures: list[FleetFigure], path: Path) -> Path:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FLEET_COLUMNS)
        writer.writeheader()
        writer.writerows(fleet_records(figures))
    return path


def render_fleet(figures: list[FleetFigure], images: dict[str, tuple[str, str]]) -> list[str]:
    """The report's scale section: per episode length, both figures and the table of their points."""
    lines = []
    for figure in figures:
        lines += ["", f"## Scale: throughput and compute against robots ({figure.episode_length}-step episodes)", "",
                  "Deliveries per robot-step: a run's deliveries per episode in its final greedy evaluation "
                  "(`eval/deliveries`) over robots × episode steps; mean over seeds with its 95 % stratified-"
                  "bootstrap CI (rliable, as above). The travel-distance bound (`planning.travel_bound`: "
                  "congestion-free pick-up → goal → return cycles) is an upper bound no method reaches. Time per "
                  "step: ms per env-step of one warehouse, the planner's `planner/ms_per_step` (its own clock), "
                  "for the others the policy's calls during greedy evaluation (`eval/ms_per_step`, env stepping "
                  "excluded, the evaluation's warehouses in one batch)."]
        throughput, compute = images.get(figure.slug, (None, None))
        if throughput:
            lines += ["", f"![deliveries per robot-step against robots]({throughput})"]
        if compute:
            lines += ["", f"![planning and inference time per step against robots]({compute})"]
        lines += ["", "| variant | robots | seeds | deliveries / robot-step [95% CI] | of the bound | ms / step |",
                  "|---|---|---|---|---|---|"]
        for variant in figure.variants:
            for p in figure.line(variant):
                bound = figure.bounds.get(p.robots)
                share = "—" if not bound else f"{100 * p.per_robot_step.value / bound:.0f} %"
                ms = "—" if p.ms_per_step is None else f"{p.ms_per_step:.3g}"
                lines.append(f"| {variant} | {p.robots} | {len(p.seeds)} | {p.per_robot_step.describe(4)} | {share} | "
                             f"{ms} |")
    return lines
