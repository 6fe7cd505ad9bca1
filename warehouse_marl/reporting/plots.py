"""Learning curves: one PNG per report section (a pyplot-free matplotlib Figure: no display needed, and the
caller's backend, such as a notebook's inline one, is left alone)."""

from __future__ import annotations

import itertools
from pathlib import Path

from warehouse_marl.reporting.aggregate import Section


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
