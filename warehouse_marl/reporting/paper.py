"""The paper's published RWARE figures (final team return), to show next to ours.

A figure applies to a run only under the same protocol: same task id (``env.task``), same episode
length and same algorithm (``algo.name``; the model is not matched, and the experiment only where a
figure names experiments it does not describe). The paper's protocol is 100-step episodes, so a run
with rware's default 500-step episodes gets none.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PaperFigure:
    """One published number: ``team_return`` of ``algo`` on ``task`` with ``episode_length``-step
    episodes, after ``steps`` environment steps (None where the paper's figure does not say)."""

    task: str
    episode_length: int
    algo: str
    team_return: float
    steps: int | None = None
    note: str = ""
    # Experiments whose runs this figure does not describe, as run labels name them (the paper's QMIX
    # figures are its "optimized" settings; its default ones, paper_default, have no published number).
    not_for_presets: tuple[str, ...] = ()

    def describe(self) -> str:
        """E.g. ``"3.25 (20M steps)"``."""
        extra = [f"{self.steps / 1e6:g}M steps"] if self.steps else []
        extra += [self.note] if self.note else []
        return f"{self.team_return:.2f}" + (f" ({', '.join(extra)})" if extra else "")


# The paper's QMIX figures are its optimized settings: runs of its default schedule get none.
_NOT_THE_DEFAULT_SCHEDULE = ("paper_default",)

PAPER_FIGURES = (
    PaperFigure("tiny-2ag", 100, "qmix", 3.25, steps=20_000_000, not_for_presets=_NOT_THE_DEFAULT_SCHEDULE),
    PaperFigure("small-4ag", 100, "qmix", 2.10, steps=30_000_000, not_for_presets=_NOT_THE_DEFAULT_SCHEDULE),
    PaperFigure("medium-6ag", 100, "qmix", 1.45, steps=40_000_000, not_for_presets=_NOT_THE_DEFAULT_SCHEDULE),
    PaperFigure("tiny-2ag", 100, "ippo", 0.13, steps=20_000_000, note="vanilla"),
    PaperFigure("tiny-2ag", 100, "random", 0.05),
    PaperFigure("small-4ag", 100, "random", 0.02),
)


def paper_figure(task: str, episode_length: int | None, algo: str, experiment: str | None = None) -> PaperFigure | None:
    """The paper's figure for this task, protocol, algorithm (and experiment, as the run's label names
    it: :func:`~warehouse_marl.reporting.runs.experiment_label`), or None."""
    for figure in PAPER_FIGURES:
        if (figure.task, figure.episode_length, figure.algo) == (task, episode_length, algo):
            return None if experiment in figure.not_for_presets else figure
    return None


def paper_figures_for(task: str, episode_length: int | None) -> list[PaperFigure]:
    """Every paper figure under this task and protocol (for reference lines such as random play)."""
    return [f for f in PAPER_FIGURES if (f.task, f.episode_length) == (task, episode_length)]
