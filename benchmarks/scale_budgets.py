"""Frames per CPU-second of every cell of the scale study, and the per-rung budgets they allow.

For each (section, experiment, env) of ``conf/study/scale.yaml`` (each in its own process, one torch
thread): the study's config of that cell, a few batches of collection and learning after a warm-up
(off-policy methods: until their replay holds one update's batch), timed with ``time.process_time``
(CPU seconds of this process: on a loaded machine wall time measures the other jobs too), one greedy
evaluation (and the sampled one where the run makes it) timed the same way, and the process's peak RSS.

A rung's budget is the largest multiple of 25,600 frames (IPPO's batch) for which its slowest learner's
run, collection and learning plus the study's 10 evaluations, fits ``--minutes`` of CPU on one core;
methods with a fixed budget (``study.fixed_budgets``: random, the planner, the script) are timed at that budget.
Prints the measurements and the table of docs/studies.md, and the YAML block of ``study.budgets``.

    OMP_NUM_THREADS=1 python benchmarks/scale_budgets.py [--minutes 50] [--only ladder] [--env scale_8ag]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEP = 25_600  # budgets are multiples of IPPO's batch (every other learner's batch divides it)
EVALUATIONS = 10  # the study evaluates at every tenth of the budget (the last one is the final evaluation)


def compose_cell(experiment: str, env: str, overrides: list[str], run_dir: str):
    from hydra import compose, initialize_config_module

    import warehouse_marl.train  # noqa: F401  (registers the resolvers and schemas)
    from warehouse_marl.training import to_settings

    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=["study=scale", f"experiment={experiment}", f"env={env}",
                                                       f"run_dir={run_dir}", "threads=1", "resume=false", *overrides])
    return to_settings(cfg)


def shrunk(config, shrink: int) -> list[str]:
    """Overrides that divide a PPO learner's batch (warehouses, frames per batch, minibatch) by ``shrink``:
    PPO's cost per frame is linear in the batch, so the frames per CPU-second stay those of the full batch
    while a cell takes ``shrink`` times less. The evaluation keeps the study's warehouses."""
    if hasattr(config.algo, "minibatch_size") and config.algo.num_envs >= 2 * shrink:
        return [f"algo.num_envs={config.algo.num_envs // shrink}",
                f"algo.frames_per_batch={config.algo.frames_per_batch // shrink}",
                f"algo.minibatch_size={max(config.algo.minibatch_size // shrink, 1)}"]
    return []


def measure_cell(experiment: str, env: str, overrides: list[str], batches: int, shrink: int = 1) -> dict:
    """Frames per CPU-second of collection + learning, CPU seconds per evaluation (the study's
    ``train.eval_episodes`` warehouses), peak RSS (MiB)."""
    import torch
    from torchrl.collectors import Collector

    from warehouse_marl.training import Trainer

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as run_dir:
        config = compose_cell(experiment, env, overrides, run_dir)
        if shrink > 1:
            config = compose_cell(experiment, env, [*overrides, *shrunk(config, shrink)], run_dir)
        fixed = config.algo.name in (config.study.fixed_budgets or {})
        budget = config.train.total_frames
        trainer = Trainer(config)
        frames_per_batch = config.algo.frames_per_batch
        batch_size = getattr(config.algo, "batch_size", 0) or 0
        warm = 1 + (math.ceil(batch_size / frames_per_batch) if trainer.parts.off_policy else 0)
        # learners: at least one IPPO batch's worth of frames (many small off-policy batches, each with its update)
        measured = max(1, budget // frames_per_batch) if fixed else max(batches, math.ceil(STEP / shrink / frames_per_batch))
        collector = Collector(trainer.env, trainer.parts.collection_policy, frames_per_batch=frames_per_batch,
                              total_frames=frames_per_batch * (warm + measured), trust_policy=True,
                              auto_register_policy_transforms=False)
        started = None
        for index, batch in enumerate(collector):
            if index == warm:
                started = time.process_time()
            trainer.learner.learn(batch)
        train_cpu = time.process_time() - started
        collector.shutdown()
        started = time.process_time()
        evaluation = trainer.evaluate()
        eval_cpu = time.process_time() - started
    return {"experiment": experiment, "env": env, "algo": config.algo.name, "fixed": fixed,
            "n_agents": trainer.env_info.n_agents, "frames_per_batch": frames_per_batch, "budget": budget,
            "fps": measured * frames_per_batch / train_cpu, "eval_s": eval_cpu, "shrink": shrink,
            "ms_per_step": evaluation.get("eval/ms_per_step"),
            "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def cells(only: list[str] | None, envs: list[str] | None,
          experiments: list[str] | None) -> list[tuple[str, str, str, list[str]]]:
    """The study's cells (section, experiment, env, the section's overrides), in the order of
    ``experiments`` when given (the slowest learners first: they set the budgets)."""
    from warehouse_marl.studies import study_sections

    out = []
    for name, section in study_sections("scale", []).items():
        if only and name not in only:
            continue
        for experiment in section["experiment"]:
            for env in section["env"]:
                if (not envs or env in envs) and (not experiments or experiment in experiments):
                    out.append((name, experiment, env, section["overrides"]))
    if experiments:
        out.sort(key=lambda cell: experiments.index(cell[1]))
    return out


def run_minutes(row: dict, budget: int) -> float:
    evaluations = 1 if row["fixed"] else EVALUATIONS
    return (budget / row["fps"] + evaluations * row["eval_s"]) / 60


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=50.0, help="CPU minutes a run may take (default 50: "
                        "10 minutes' margin under the 60 of issue 29)")
    parser.add_argument("--batches", type=int, default=2, help="measured batches per learner after the warm-up")
    parser.add_argument("--only", nargs="*", help="sections to measure (default: all)")
    parser.add_argument("--env", nargs="*", help="envs to measure (default: all)")
    parser.add_argument("--experiments", nargs="*", help="experiments to measure, in this order (default: all)")
    parser.add_argument("--shrink", type=int, default=1, help="divide PPO batches and the evaluation's warehouses "
                        "by this (the frames per CPU-second of the full batch, in less time; see shrunk)")
    parser.add_argument("--learners-only", action="store_true", help="skip the methods with a fixed budget")
    parser.add_argument("--from-json", type=Path, default=None, help="rows measured earlier (JSON lines) to tabulate "
                        "with the new ones")
    parser.add_argument("--out", type=Path, default=None, help="also write the rows as JSON lines here")
    parser.add_argument("--cell", nargs=3, metavar=("EXPERIMENT", "ENV", "OVERRIDES_JSON"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.cell:
        experiment, env, overrides = args.cell
        print(json.dumps(measure_cell(experiment, env, json.loads(overrides), args.batches, args.shrink)))
        return
    rows = [json.loads(line) for line in args.from_json.read_text().splitlines()] if args.from_json else []
    done = {(row["section"], row["experiment"], row["env"]) for row in rows}
    for section, experiment, env, overrides in cells(args.only, args.env, args.experiments):
        if (section, experiment, env) in done or (args.learners_only and experiment in ("random", "planner", "scripted")):
            continue
        command = [sys.executable, __file__, "--batches", str(args.batches), "--shrink", str(args.shrink),
                   "--cell", experiment, env, json.dumps(overrides)]
        result = subprocess.run(command, capture_output=True, text=True,
                                env={**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"})
        if result.returncode != 0:
            print(f"{section} {experiment} {env}: failed\n{result.stderr[-1500:]}", file=sys.stderr, flush=True)
            continue
        row = {"section": section, **json.loads(result.stdout.strip().splitlines()[-1])}
        rows.append(row)
        print(f"{section:20s} {experiment:14s} {env:20s} {row['fps']:9.0f} frames/CPU-s  eval {row['eval_s']:6.1f} s  "
              f"{row['peak_mib']:6.0f} MiB", flush=True)
        if args.out:
            with open(args.out, "a") as handle:
                handle.write(json.dumps(row) + "\n")
    budgets = {}
    if not rows:
        return
    for env in dict.fromkeys(row["env"] for row in rows):
        learners = [row for row in rows if row["env"] == env and not row["fixed"]]
        if learners:
            allowed = [(args.minutes * 60 - EVALUATIONS * row["eval_s"]) * row["fps"] for row in learners]
            budgets[env] = max(int(min(allowed)) // STEP, 1) * STEP
    print("\n| rung | robots | method | frames / CPU-s | eval CPU-s | peak MiB | budget (frames) | expected minutes |")
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        budget = row["budget"] if row["fixed"] else budgets[row["env"]]
        print(f"| `{row['env']}` | {row['n_agents']} | {row['experiment']} | {row['fps']:,.0f} | {row['eval_s']:.1f} | "
              f"{row['peak_mib']:,.0f} | {budget:,} | {run_minutes(row, budget):.0f} |")
    print("\nstudy.budgets:")
    for env, budget in budgets.items():
        print(f"    {env}: {budget:_}")


if __name__ == "__main__":
    main()
