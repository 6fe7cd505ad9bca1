"""Learning curves: one PNG per report section; the scale figures (throughput and compute per step against
robots, :mod:`warehouse_marl.reporting.scale`). Pyplot-free matplotlib Figures: no display needed, and the
caller's backend, such as a notebook's inline one, is left alone."""

from __future__ import annotations

import itertools
from pathlib import Path

from warehouse_marl.reporting.aggregate import Section
from warehouse_marl.reporting.scale import FleetFigure


def plot_section(section: Section, png: Path) -> Path:
    """Draw every variant's mean greedy team return against frames with its 95% bootstrap band over
    seeds, and the paper's figures for the section's task and protocol as grey dashed lines; write ``png``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for curve, variant in zip(section.curves, section.variants):
        if not curve.frames:
            continue
        label = f"{curve.variant} ({len(variant.runs)} seed{'s' if len(variant.runs) != 1 else ''})"
        (line,) = ax.plot(curve.frames, curve.mean, marker=".", label=label)
        if len(variant.runs) > 1:
            ax.fill_between(curve.frames, curve.low, curve.high, color=line.get_color(), alpha=0.2, linewidth=0)
    for figure, style in zip(section.paper_references, itertools.cycle(["--", ":", "-.", (0, (5, 1, 1, 1))])):
        ax.axhline(figure.team_return, linestyle=style, linewidth=1, color="0.4",
                   label=f"paper: {figure.algo} {figure.team_return:.2f}")
    ax.set_xlabel("environment steps (frames)")
    ax.set_ylabel("greedy team return per episode")
    ax.set_title(section.title, fontsize=10)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    return png


def _fleet_axes(ax, robots: list[int]) -> None:
    ax.set_xscale("log", base=2)
    ax.set_xticks(robots)
    ax.set_xticklabels([str(n) for n in robots])
    ax.minorticks_off()
    ax.set_xlabel("robots (log scale)")
    ax.grid(alpha=0.3)


def plot_fleet_throughput(figure: FleetFigure, png: Path) -> Path:
    """Deliveries per robot-step against robots (log-scale x): one line per variant with its 95 % CI band
    over seeds, the travel-distance bound dashed; write ``png``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    for variant in figure.variants:
        line = figure.line(variant)
        robots = [p.robots for p in line]
        seeds = max(len(p.seeds) for p in line)
        (drawn,) = ax.plot(robots, [p.per_robot_step.value for p in line], marker="o",
                           label=f"{variant} ({seeds} seed{'s' if seeds != 1 else ''})")
        if seeds > 1:
            ax.fill_between(robots, [p.per_robot_step.low for p in line], [p.per_robot_step.high for p in line],
                            color=drawn.get_color(), alpha=0.2, linewidth=0)
    if figure.bounds:
        bound = sorted(figure.bounds.items())
        ax.plot([n for n, _ in bound], [b for _, b in bound], linestyle="--", color="0.3",
                label="travel-distance bound")
    _fleet_axes(ax, sorted({p.robots for p in figure.points} | set(figure.bounds)))
    ax.set_ylabel("deliveries per robot-step")
    ax.set_ylim(bottom=0)
    ax.set_title(f"Throughput against fleet size, RWARE, {figure.episode_length}-step episodes", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    return png


def plot_fleet_compute(figure: FleetFigure, png: Path) -> Path | None:
    """Planning / inference time per env-step (ms, log scale) against robots (log scale), one line per
    variant that logged one; write ``png`` (None when no variant did)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    drawn = False
    for variant in figure.variants:
        line = [p for p in figure.line(variant) if p.ms_per_step is not None and p.ms_per_step > 0]
        if line:
            ax.plot([p.robots for p in line], [p.ms_per_step for p in line], marker="o", label=variant)
            drawn = True
    if not drawn:
        return None
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    _fleet_axes(ax, sorted({p.robots for p in figure.points}))
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(ScalarFormatter())  # 0.1, 1, 10 rather than 10^-1 ...
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_ylabel("ms per env-step (planning / policy inference)")
    ax.set_title(f"Compute per step against fleet size, RWARE, {figure.episode_length}-step episodes", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    return png
