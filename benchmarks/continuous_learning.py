"""Learning on the continuous warehouse: QMIX (GRU agents) and IPPO against random and scripted play.

Trains each algorithm for several seeds through the CLI (``warehouse-marl-train env=continuous_warehouse
algo=<name> [model=gru] seed=<s>``, settings from ``conf/tuning/continuous_warehouse_<name>.yaml``),
one run at a time (``--threads`` torch threads; the CLI's default on this 2-core VM is 2, and the
committed QMIX + GRU runs use it), reads each run's final greedy evaluation (32 episodes) and
prints a markdown table of greedy deliveries per 200-step episode beside two references measured on
the same env settings (``conf/env/continuous_warehouse.yaml``: action mask on): random play (uniform
over the allowed actions) and the straight-line script of ``continuous_scripted.py``.

    python benchmarks/continuous_learning.py                 # the table of the runs in results/continuous
    python benchmarks/continuous_learning.py --seeds 3       # train the missing seeds first (one at a time)
    python benchmarks/continuous_learning.py --seeds 3 --algos qmix --threads 2

Runs go to ``--out`` as ``<algo>_s<seed>`` (config, metrics.csv, learning curve, the final greedy GIF
cut to every third decision at half size so that it stays under ~500 KB; checkpoints, logs and absolute
paths removed); a finished run directory is reused, not retrained.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from continuous_scripted import scripted_actions  # noqa: E402
from mpe_validation import final_row, mean_std, scrub  # noqa: E402

from warehouse_marl.envs.continuous import ContinuousWarehouseEnv  # noqa: E402

ALGORITHMS = {"qmix": ["model=gru"], "ippo": []}


def train(algo: str, seed: int, run_dir: Path, threads: int) -> None:
    import os
    import shutil
    import subprocess

    if (run_dir / "learning_curve.png").is_file():  # written after the final evaluation: finished earlier
        scrub(run_dir)
        shrink_gif(run_dir / "eval_episode.gif")
        return
    if run_dir.exists():
        shutil.rmtree(run_dir)
    command = [sys.executable, "-m", "warehouse_marl.train", "env=continuous_warehouse", f"algo={algo}",
               *ALGORITHMS[algo], f"seed={seed}", f"threads={threads}", "train.progress_bar=false", f"hydra.run.dir={run_dir}"]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "PYTHONWARNINGS": "ignore"}
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise RuntimeError(f"{algo} seed {seed} failed:\n{result.stderr[-2000:]}")
    scrub(run_dir)
    shrink_gif(run_dir / "eval_episode.gif")


def shrink_gif(path: Path, every: int = 3, scale: float = 0.5, max_bytes: int = 500_000) -> None:
    """Rewrite the GIF at ``path`` with every ``every``-th decision at ``scale`` of its size when it
    is over ``max_bytes``, through :func:`~warehouse_marl.envs.video.write_video` (atomic).

    The trainer's GIF merges identical consecutive frames into longer ones, so the frames are first
    laid out on the episode's timeline (one per shortest frame duration) and the episode keeps its
    playing time. Nearest-neighbour scaling keeps the renderer's flat colours, which GIF's LZW
    compresses well (a smoothing filter's in-between colours tripled the size).
    """
    from PIL import Image, ImageSequence

    from warehouse_marl.envs.video import write_video

    if not path.is_file() or path.stat().st_size <= max_bytes:
        return
    with Image.open(path) as gif:
        timeline = [(frame.convert("RGB"), frame.info.get("duration", 100)) for frame in ImageSequence.Iterator(gif)]
    step = min(duration for _, duration in timeline)
    frames = [frame for frame, duration in timeline for _ in range(max(1, round(duration / step)))][::every]
    size = (max(1, round(frames[0].width * scale)), max(1, round(frames[0].height * scale)))
    write_video([np.asarray(frame.resize(size, Image.Resampling.NEAREST)) for frame in frames], path,
                fps=1000 / (step * every))


def reference(policy: str, episodes: int, seed: int) -> torch.Tensor:
    """Deliveries per episode ``[episodes]`` of ``random`` (uniform over the masked actions) or ``scripted``."""
    env = ContinuousWarehouseEnv(num_envs=episodes, seed=seed, action_mask=True)
    generator = torch.Generator().manual_seed(seed)
    td = env.reset()
    delivered = torch.zeros(episodes)
    for _ in range(env.config.max_steps):
        if policy == "scripted":
            td["agents", "action"] = scripted_actions(env)
        else:
            weights = td["agents", "action_mask"].float().flatten(0, 1)
            td["agents", "action"] = torch.multinomial(weights, 1, generator=generator).view(episodes, -1)
        stepped, td = env.step_and_maybe_reset(td)
        delivered += stepped["next", "stats", "deliveries"].view(-1).float()
    return delivered


def final_deliveries(run_dir: Path) -> float:
    import csv

    with open(run_dir / "metrics.csv", newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row.get("eval/deliveries")]
    return float(rows[-1]["eval/deliveries"])


def torch_threads(run_dir: Path) -> str:
    """The run's ``threads`` setting from its config.yaml. Configs from before that setting existed
    have no such key: this script trained those runs with ``OMP_NUM_THREADS=1``."""
    from omegaconf import OmegaConf

    config = OmegaConf.load(run_dir / "config.yaml")
    if "threads" not in config:
        return "1"
    return "all cores" if config.threads is None else str(config.threads)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", default=list(ALGORITHMS), choices=list(ALGORITHMS))
    parser.add_argument("--seeds", type=int, default=None,
                        help="train the missing runs up to this many seeds (default: report the runs in --out)")
    parser.add_argument("--out", type=Path, default=Path("results/continuous"))
    parser.add_argument("--reference-episodes", type=int, default=128)
    parser.add_argument("--threads", type=int, default=1, help="torch threads of each run trained (one at a time)")
    args = parser.parse_args()
    torch.set_num_threads(1)

    lines = ["| policy | env steps | greedy deliveries / 200-step episode (mean ± std over seeds) | per seed | "
             "greedy team return | torch threads | wall time / run |", "|---|---|---|---|---|---|---|"]
    for policy in ("random", "scripted"):
        delivered = reference(policy, args.reference_episodes, seed=0)
        label = "random (uniform over allowed actions)" if policy == "random" else "straight-line script"
        lines.append(f"| {label} | — | {delivered.mean():.2f} ± {delivered.std():.2f} (over "
                     f"{args.reference_episodes} episodes) | — | — | — | — |")
    for algo in args.algos:
        if args.seeds is None:
            run_dirs = sorted(path.parent for path in args.out.glob(f"{algo}_s*/metrics.csv"))
        else:
            run_dirs = [args.out / f"{algo}_s{seed}" for seed in range(args.seeds)]
            for seed, run_dir in enumerate(run_dirs):
                train(algo, seed, run_dir, args.threads)
        if not run_dirs:
            continue
        deliveries = [final_deliveries(run_dir) for run_dir in run_dirs]
        finals = [final_row(run_dir) for run_dir in run_dirs]
        mean, std = mean_std(deliveries)
        seeds = f"{len(run_dirs)} seed" + ("s" if len(run_dirs) > 1 else "")
        team = sum(f["team"] for f in finals) / len(finals)
        wall = sum(f["wall_time"] for f in finals) / len(finals)
        threads = ", ".join(sorted({torch_threads(run_dir) for run_dir in run_dirs}))
        label = f"{algo} + GRU" if algo == "qmix" else algo
        lines.append(f"| {label} | {finals[0]['frames']:,} | **{mean:.2f}** ± {std:.2f} ({seeds}) | "
                     f"{', '.join(f'{d:.2f}' for d in deliveries)} | {team:.2f} | {threads} | {wall / 60:.1f} min |")
    print("\n".join(lines))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
