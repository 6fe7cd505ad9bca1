"""The paper's first stage, MPE validation: every algorithm on simple_spread against random and scripted play.

Trains each algorithm for several seeds through the CLI (``warehouse-marl-train env=mpe_simple_spread
algo=<name> seed=<s>``, budgets and settings from ``conf/tuning/mpe_simple_spread_<name>.yaml``;
the ``masac_200k`` row runs MASAC's tuning for 200k steps, the budget of the other algorithms),
reads each run's final greedy evaluation (100 episodes), and prints a markdown table beside the
references of ``benchmarks/mpe_references.py`` measured in the same units:

- team return per 25-step episode (summed over the 3 agents: our unit) and the mean agent return
  (team / 3: the paper's unit), as mean ± std over seeds with the per-seed values;
- improvement over random, ``(team - random) / |random| * 100``.

    python benchmarks/mpe_validation.py --seeds 3 --jobs 2              # all algorithms
    python benchmarks/mpe_validation.py --algos masac qmix --seeds 3 --out results/mpe

Runs go to ``--out`` (config, metrics.csv and the learning curve are kept; checkpoints, logs and
absolute paths removed);
an existing run directory is reused, not retrained, so an interrupted benchmark resumes.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mpe_references  # noqa: E402

ALGORITHMS = ("masac", "qmix", "vdn", "iql", "ippo", "mappo")
# Rows beyond each algorithm's tuned budget: name -> (algorithm, overrides on top of its tuning).
LONGER = {"masac_200k": ("masac", ["train.total_frames=200000", "algo.buffer_size=200000", "train.eval_interval=50000",
                                   "train.checkpoint_interval=50000", "train.log_interval=10000"])}
ROWS = {**{algo: (algo, []) for algo in ALGORITHMS}, **LONGER}


def train(row: str, seed: int, run_dir: Path, extra: list[str]) -> None:
    algo, overrides = ROWS[row]
    extra = [*overrides, *extra]
    if (run_dir / "learning_curve.png").is_file():  # written after the final evaluation: finished earlier
        scrub(run_dir)
        return
    if run_dir.exists():
        shutil.rmtree(run_dir)  # an interrupted run of this benchmark: start it again
    command = [sys.executable, "-m", "warehouse_marl.train", "env=mpe_simple_spread", f"algo={algo}", f"seed={seed}",
               "train.progress_bar=false", "train.gif=false", f"hydra.run.dir={run_dir}", *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise RuntimeError(f"{row} seed {seed} failed:\n{result.stderr[-2000:]}")
    scrub(run_dir)


def scrub(run_dir: Path) -> None:
    """Keep only small, machine-independent files: no checkpoints, logs or absolute paths."""
    for name in ("checkpoints", ".hydra", "torchrl_csv"):
        shutil.rmtree(run_dir / name, ignore_errors=True)
    (run_dir / "train.log").unlink(missing_ok=True)
    config = run_dir / "config.yaml"
    if config.is_file():
        lines = [f"run_dir: {run_dir.name}" if line.startswith("run_dir:") else line
                 for line in config.read_text().splitlines()]
        config.write_text("\n".join(lines) + "\n")


def final_row(run_dir: Path) -> dict[str, float]:
    with open(run_dir / "metrics.csv", newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row.get("eval/team_return")]
    last = rows[-1]
    return {"frames": int(last["frames"]), "team": float(last["eval/team_return"]),
            "wall_time": float(last.get("train/wall_time") or 0.0)}


def mean_std(values: list[float]) -> tuple[float, float]:
    mean = sum(values) / len(values)
    return mean, (sum((v - mean) ** 2 for v in values) / max(len(values) - 1, 1)) ** 0.5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=list(ROWS), choices=list(ROWS),
                        help="table rows: the algorithms at their tuned budgets, and masac_200k")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=2, help="runs in parallel (one torch thread each)")
    parser.add_argument("--out", type=Path, default=Path("results/mpe"))
    parser.add_argument("--reference-episodes", type=int, default=200)
    parser.add_argument("extra", nargs="*", help="overrides passed to every run (e.g. train.total_frames=50000)")
    args = parser.parse_args()

    jobs = [(algo, seed) for algo in args.algos for seed in range(args.seeds)]
    start = time.perf_counter()
    with ThreadPoolExecutor(args.jobs) as pool:
        list(pool.map(lambda job: train(job[0], job[1], args.out / f"{job[0]}_s{job[1]}", args.extra), jobs))
    references = {name: mpe_references.run(name, args.reference_episodes, seed=0) for name in mpe_references.POLICIES}
    random_team = references["random"]["team_mean"]

    def improvement(team: float) -> str:
        return f"{(team - random_team) / abs(random_team) * 100:+.0f} %"

    lines = ["| policy | steps | team return / episode (mean ± std over seeds) | mean agent return | "
             "over random | per seed | wall time / run |", "|---|---|---|---|---|---|---|"]
    summary = {"references": {}, "algorithms": {}}
    for name, ref in references.items():
        label = name if name == "random" else f"{name} (scripted)"
        lines.append(f"| {label} | — | {ref['team_mean']:.1f} ± {ref['team_std']:.1f} (over {ref['episodes']} "
                     f"episodes) | {ref['agent_mean']:.1f} | {improvement(ref['team_mean'])} | — | — |")
        summary["references"][name] = {k: v for k, v in ref.items() if k != "team_returns"}
    for algo in args.algos:
        finals = [final_row(args.out / f"{algo}_s{seed}") for seed in range(args.seeds)]
        teams = [f["team"] for f in finals]
        mean, std = mean_std(teams)
        wall = sum(f["wall_time"] for f in finals) / len(finals)
        lines.append(f"| {algo} | {finals[0]['frames']:,} | {mean:.1f} ± {std:.1f} | {mean / 3:.1f} | "
                     f"{improvement(mean)} | {', '.join(f'{t:.1f}' for t in teams)} | {wall / 60:.1f} min |")
        summary["algorithms"][algo] = {"frames": finals[0]["frames"], "team_per_seed": teams, "team_mean": mean,
                                       "team_std": std, "improvement_over_random_pct":
                                       (mean - random_team) / abs(random_team) * 100, "wall_time_s": wall}
    print("\n".join(lines))
    print(f"\n{len(jobs)} runs, {args.jobs} at a time, {(time.perf_counter() - start) / 60:.1f} min")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    (args.out / "table.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
