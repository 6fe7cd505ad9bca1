"""``report.md``: one section per env x protocol with the final-return table, the paper's figures,
the learning-curve image and the probability of improvement; then the runs left out."""

from __future__ import annotations

from collections import Counter

from warehouse_marl.reporting.aggregate import Section, VariantSummary
from warehouse_marl.reporting.runs import SkippedRun, shown_path


def render_report(sections: list[Section], skipped: list[SkippedRun], settings: dict, images: dict[str, str]) -> str:
    """The markdown text. ``settings``: ``dirs`` (the inputs), ``reps`` and ``seed`` (the bootstrap's);
    ``images``: section slug -> the PNG's file name (relative to report.md)."""
    n_runs = sum(len(v.runs) for s in sections for v in s.variants)
    lines = [
        "# Training report",
        "",
        f"{n_runs} run{_s(n_runs)} in {len(sections)} section{_s(len(sections))} (env × protocol), found under "
        + ", ".join(f"`{d}`" for d in settings["dirs"])
        + (f"; {len(skipped)} skipped (listed at the end)." if skipped else "."),
        "",
        "Every number is a run's **final greedy team return**: its last `eval/team_return` row in `metrics.csv` "
        "(the greedy policy's team return, averaged over the run's evaluation episodes). IQM (mean of the middle "
        "50 % of runs) and mean are over seeds, with 95 % stratified-bootstrap confidence intervals from rliable "
        f"(percentile method, {settings['reps']:,} replications, NumPy seed {settings['seed']}). Frames are "
        "environment steps. Each section's protocol is its episode length (RWARE: the paper's protocol is 100-step "
        "episodes, the standard one 500): numbers under different protocols "
        "are not comparable. \"sampled\" is the same final policy evaluated with actions sampled from its "
        "distribution (PPO and SAC actors; a deterministic policy can deadlock where the sampled one does not). "
        "† marks a run cut short: its last frame count is below its `train.total_frames` "
        "(stopped early, or still running).",
    ]
    for section in sections:
        lines += ["", *_section(section, images.get(section.slug))]
    if skipped:
        lines += ["", "## Skipped runs", ""]
        lines += [f"- `{shown_path(s.path)}`: {s.reason}" for s in skipped]
    return "\n".join(lines) + "\n"


def _section(section: Section, image: str | None) -> list[str]:
    n_runs = sum(len(v.runs) for v in section.variants)
    lines = [f"## {section.title}", "",
             f"Protocol: **{section.protocol}** for every number in this section; {len(section.variants)} "
             f"variant{_s(len(section.variants))}, {n_runs} run{_s(n_runs)}.", "",
             "| variant | seeds | IQM [95% CI] | mean [95% CI] | per seed (seed: final return) | frames | "
             "sampled (mean) | mean wall time | paper |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [_row(v) for v in section.variants]
    single = [v.variant for v in section.variants if len(v.runs) == 1]
    if single:
        lines += ["", f"One seed only ({', '.join(single)}): its interval is the value itself."]
    for v in section.variants:
        repeated = sorted(seed for seed, count in Counter(run.seed for run in v.runs).items() if count > 1)
        if repeated:
            lines += ["", f"{v.variant}: seed{_s(len(repeated))} {', '.join(map(str, repeated))} appear in more than "
                          "one run directory (each run counts)."]
    short = [(v, run) for v in section.variants for run in v.runs if run.cut_short]
    if short:
        lines += ["", "Cut short (†):", ""]
        lines += [f"- {v.variant} seed {run.seed}: {run.last_frames:,} of {run.total_frames:,} frames (`{shown_path(run.path)}`)"
                  for v, run in short]
    if section.paper_references:
        figures = ", ".join(f"{f.algo} {f.describe()}" for f in section.paper_references)
        lines += ["", f"The paper's figures for {section.env_task} with {section.protocol}: {figures}. A paper "
                      "number appears in the table where task, protocol and algorithm match."]
    if image:
        lines += ["", f"![learning curves: {section.title}]({image})", "",
                  "Learning curves: mean greedy team return over seeds at the frame counts all of a variant's seeds "
                  "were evaluated at; band: 95 % bootstrap CI over seeds at each point."]
    missing = [c.variant for c in section.curves if not c.frames]
    if missing:
        lines += ["", f"No curve for {', '.join(missing)}: its seeds share no evaluated frame count."]
    lines += ["", "### Probability of improvement", ""]
    if not section.improvements:
        return lines + ["Only one variant: nothing to compare."]
    lines += ["P(X > Y): the probability that a run of X ends with a higher final greedy team return than a run "
              "of Y (ties count half), with its 95 % CI (rliable; X's and Y's seeds resampled independently). "
              "QMIX vs IPPO is in bold.", "",
              "| X | Y | P(X > Y) [95% CI] |", "|---|---|---|"]
    for i in section.improvements:
        cells = [i.x, i.y, i.probability.describe()]
        lines.append("| " + " | ".join(f"**{c}**" if i.highlighted else c for c in cells) + " |")
    return lines


def _row(v: VariantSummary) -> str:
    per_seed = ", ".join(f"{run.seed}: {run.final_return:.2f}" + (" †" if run.cut_short else "") for run in v.runs)
    frames = sorted({run.final_frames for run in v.runs})
    frames_text = f"{frames[0]:,}" if len(frames) == 1 else f"{frames[0]:,}–{frames[-1]:,}"
    paper = v.paper.describe() if v.paper else "—"
    sampled = "—" if v.sampled_mean is None else f"{v.sampled_mean:.2f}"
    cells = [v.variant, str(len(v.runs)), v.iqm.describe(), v.mean.describe(), per_seed, frames_text, sampled,
             _duration(v.wall_time), paper]
    return "| " + " | ".join(cells) + " |"


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "—"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _s(count: int) -> str:
    return "" if count == 1 else "s"
