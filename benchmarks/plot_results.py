"""Compare runs: greedy-evaluation and training curves of several run directories in one plot,
and a markdown table of their final figures.

    python benchmarks/plot_results.py outputs/ippo_run outputs/qmix_run --out results.png
    python benchmarks/plot_results.py multirun/2026-12-12/10-00-00/* --out sweep.png   # a -m sweep
"""

from __future__ import annotations

import argparse
from pathlib import Path

from omegaconf import OmegaConf

from warehouse_marl.training.metrics import MetricsTable


def label_of(run_dir: Path) -> str:
    config = OmegaConf.load(run_dir / "config.yaml")
    model = "" if config.model.name == "mlp" else f"+{config.model.name.upper()}"
    return f"{config.algo.name}{model} s{config.seed}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run directories (with config.yaml and metrics.csv)")
    parser.add_argument("--out", type=Path, default=Path("results.png"))
    parser.add_argument("--title", default="")
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (train_ax, eval_ax) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    print("| run | frames | wall time (min) | final greedy team return | final training return |")
    print("|---|---|---|---|---|")
    for run in args.runs:
        rows = MetricsTable(run / "metrics.csv").rows
        label = label_of(run)
        for ax, key in ((train_ax, "train/team_return"), (eval_ax, "eval/team_return")):
            points = [(row["frames"], row[key]) for row in rows if key in row]
            if points:
                ax.plot(*zip(*points), label=label, marker="." if ax is eval_ax else None)
        final_eval = [row["eval/team_return"] for row in rows if "eval/team_return" in row][-1]
        final_train = [row["train/team_return"] for row in rows if "train/team_return" in row][-1]
        wall = [row["train/wall_time"] for row in rows if "train/wall_time" in row][-1]
        print(f"| {label} | {rows[-1]['frames']:,.0f} | {wall / 60:.1f} | {final_eval:.2f} | {final_train:.2f} |")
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
