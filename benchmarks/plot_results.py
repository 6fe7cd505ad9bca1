"""Compare runs: greedy-evaluation and training curves of several run directories in one plot,
and a markdown table of their final figures.

    python benchmarks/plot_results.py outputs/ippo_run outputs/qmix_run --out results.png
    python benchmarks/plot_results.py multirun/2026-12-12/10-00-00/* --out sweep.png   # a -m sweep
    python benchmarks/plot_results.py runs/a runs/b --labels "50k anneal" "5M anneal" --threshold 3.25

``--threshold`` adds a column: the first evaluated frame count at which the greedy team return
reached it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from omegaconf import OmegaConf

from warehouse_marl.training.metrics import read_metrics


def label_of(run_dir: Path) -> str:
    config = OmegaConf.load(run_dir / "config.yaml")
    model = "" if config.model.name == "mlp" else f"+{config.model.name.upper()}"
    return f"{config.algo.name}{model} s{config.seed}"


def _fmt(value: float | None, digits: int = 2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run directories (with config.yaml and metrics.csv)")
    parser.add_argument("--out", type=Path, default=Path("results.png"))
    parser.add_argument("--title", default="")
    parser.add_argument("--labels", nargs="*", help="one legend label per run (default: algorithm, model, seed)")
    parser.add_argument("--threshold", type=float, help="report the frames at which greedy return first reached it")
    args = parser.parse_args()
    if args.labels and len(args.labels) != len(args.runs):
        parser.error(f"--labels got {len(args.labels)} labels for {len(args.runs)} runs")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (train_ax, eval_ax) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    reached = f" | frames to greedy ≥ {args.threshold:g}" if args.threshold is not None else ""
    print(f"| run | frames | wall time (min) | final greedy team return | best greedy | final training return{reached} |")
    print("|---|---|---|---|---|---|" + ("---|" if reached else ""))
    for index, run in enumerate(args.runs):
        rows = [row.dropna().to_dict() for _, row in read_metrics(run / "metrics.csv").iterrows()]
        label = args.labels[index] if args.labels else label_of(run)
        series = {key: [(row["frames"], row[key]) for row in rows if key in row]
                  for key in ("train/team_return", "eval/team_return")}
        for ax, key in ((train_ax, "train/team_return"), (eval_ax, "eval/team_return")):
            if series[key]:
                ax.plot(*zip(*series[key]), label=label, marker="." if ax is eval_ax else None)
        evaluations = series["eval/team_return"]
        train_returns = [value for _, value in series["train/team_return"]]
        walls = [row["train/wall_time"] for row in rows if "train/wall_time" in row]
        line = (f"| {label} | {rows[-1]['frames']:,.0f} | {_fmt(walls[-1] / 60 if walls else None, 1)} | "
                f"{_fmt(evaluations[-1][1] if evaluations else None)} | "
                f"{_fmt(max(value for _, value in evaluations) if evaluations else None)} | "
                f"{_fmt(train_returns[-1] if train_returns else None)} |")
        if reached:
            first = next((frames for frames, value in evaluations if value >= args.threshold), None)
            line += f" {first:,.0f} |" if first is not None else " not reached |"
        print(line)
    for ax, title in ((train_ax, "training episodes"), (eval_ax, "greedy evaluation")):
        ax.set_title(title)
        ax.set_xlabel("environment frames")
        ax.grid(alpha=0.3)
    train_ax.set_ylabel("team return per episode")
    eval_ax.legend()
    if args.title:
        fig.suptitle(args.title)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
