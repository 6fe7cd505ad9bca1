"""Continuous warehouse throughput: env-steps/s with random actions through ``step_and_maybe_reset``.

Measures :class:`warehouse_marl.envs.continuous.ContinuousWarehouseEnv` (36-ray LIDAR, the default
10 x 10 floor and shelves) with 3 and 16 robots for several batch sizes, eager and with
``compile_dynamics=True``, and prints a markdown table for ``benchmarks/README.md``. Every point
reports the wall-clock rate and the rate per CPU-second of this process (``time.process_time``),
which stays meaningful on a shared machine where the process gets only part of a core.

    python benchmarks/continuous_throughput.py                  # full sweep (B = 1 ... 16384)
    python benchmarks/continuous_throughput.py --quick          # B in {1, 256, 4096}
    python benchmarks/continuous_throughput.py --threads 1 --robots 3
    python benchmarks/continuous_throughput.py --processes 2 --robots 3 --modes compiled --min-steps 40
"""

from __future__ import annotations

import argparse
import multiprocessing
import platform

import torch
from stepping import Timing, time_random_steps

from warehouse_marl.envs.continuous import ContinuousWarehouseEnv
from warehouse_marl.envs.continuous.types import N_ACTIONS


def measure(num_envs: int, n_robots: int, compiled: bool, device: str, min_steps: int, budget_s: float,
            seed: int = 0, barrier=None, fixed_steps: int | None = None) -> Timing:
    """Time random-action steps: at least ``min_steps`` and then until ``budget_s`` (at most 20 x
    ``min_steps``), or exactly ``fixed_steps``. With a ``barrier`` the timed loop starts when every
    process of a ``--processes`` point has compiled."""
    env = ContinuousWarehouseEnv(num_envs=num_envs, n_robots=n_robots, seed=seed, device=device,
                                 compile_dynamics=compiled)

    def keep_going(steps: int, elapsed: float) -> bool:
        if fixed_steps:
            return steps < fixed_steps
        return steps < min_steps or (elapsed < budget_s and steps < 20 * min_steps)

    return time_random_steps(env, N_ACTIONS, keep_going, seed=seed, barrier=barrier)


def _process_worker(point: tuple, threads: int, barrier, results) -> None:
    num_envs, n_robots, compiled, device, steps, rank = point
    torch.set_num_threads(threads)
    results.put(measure(num_envs, n_robots, compiled, device, steps, 0.0, seed=rank, barrier=barrier,
                        fixed_steps=steps))


def measure_processes(processes: int, threads: int, num_envs: int, n_robots: int, compiled: bool, device: str,
                      steps: int) -> Timing:
    """``processes`` independent envs (seeds 0, 1, ...) in their own processes with ``threads`` torch
    threads each, timed together after all have compiled: one :class:`Timing` with the summed
    env-steps and CPU time over the span from the first start to the last end. How a multi-process
    collector would use the cores."""
    context = multiprocessing.get_context("spawn")
    barrier, results = context.Barrier(processes), context.Queue()
    workers = [context.Process(target=_process_worker, args=((num_envs, n_robots, compiled, device, steps, rank),
                                                            threads, barrier, results)) for rank in range(processes)]
    for worker in workers:
        worker.start()
    timings = [results.get() for _ in workers]
    for worker in workers:
        worker.join()
    return Timing(sum(t.env_steps for t in timings), min(t.start for t in timings), max(t.end for t in timings),
                  sum(t.cpu_s for t in timings))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--quick", action="store_true", help="B in {1, 256, 4096}")
    parser.add_argument("--num-envs", type=int, nargs="*", default=None)
    parser.add_argument("--robots", type=int, nargs="*", default=[3, 16])
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--modes", nargs="*", default=["eager", "compiled"], choices=["eager", "compiled"])
    parser.add_argument("--min-steps", type=int, default=10)
    parser.add_argument("--budget", type=float, default=3.0, help="seconds per point after min-steps")
    parser.add_argument("--processes", type=int, default=1,
                        help="independent envs in this many processes, timed together (each with --threads, "
                             "default 1, torch threads and --min-steps steps); rates are summed")
    args = parser.parse_args()
    if args.processes > 1:
        _processes_table(args)
        return
    if args.threads:
        torch.set_num_threads(args.threads)
    sizes = args.num_envs or ([1, 256, 4096] if args.quick else [1, 16, 256, 1024, 4096, 16384])
    print(f"machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} torch threads, "
          f"torch {torch.__version__}, device {args.device}", flush=True)
    rows = []
    for n_robots in args.robots:
        for num_envs in sizes:
            for mode in args.modes:
                timing = measure(num_envs, n_robots, mode == "compiled", args.device, args.min_steps, args.budget)
                wall_rate, cpu_rate = timing.wall_rate, timing.cpu_rate
                rows.append((n_robots, num_envs, mode, wall_rate, cpu_rate))
                print(f"robots={n_robots:3d} B={num_envs:6d} {mode:8s} {wall_rate:12,.0f} env-steps/s "
                      f"{cpu_rate:12,.0f} per CPU-s  {1e9 / (cpu_rate * n_robots):9.1f} CPU-ns per robot-step",
                      flush=True)
    print("\n| robots | num_envs | mode | env-steps/s (wall) | env-steps per CPU-second | CPU-ns per robot-step |")
    print("|---|---|---|---|---|---|")
    for n_robots, num_envs, mode, wall_rate, cpu_rate in rows:
        print(f"| {n_robots} | {num_envs} | {mode} | {wall_rate:,.0f} | {cpu_rate:,.0f} | "
              f"{1e9 / (cpu_rate * n_robots):,.1f} |")
    cost = {}
    for n_robots in args.robots:
        best = max((row for row in rows if row[0] == n_robots), key=lambda row: row[4])
        cost[n_robots] = 1e9 / (best[4] * n_robots)
        print(f"best with {n_robots} robots: {best[4]:,.0f} env-steps per CPU-second (B={best[1]}, {best[2]}; "
              f"{best[3]:,.0f} per wall second), {cost[n_robots]:.1f} CPU-ns per robot-step")
    if len(cost) > 1:
        fewest, most = min(cost), max(cost)
        print(f"per-robot-step cost at {most} robots / at {fewest} robots (best points): "
              f"{cost[most] / cost[fewest]:.2f}x (target <= 2x)")


def _processes_table(args) -> None:
    threads = args.threads or 1
    sizes = args.num_envs or [4096, 16384]
    print(f"machine: {platform.processor() or platform.machine()}, {args.processes} processes x {threads} torch "
          f"thread(s), torch {torch.__version__}, device {args.device}", flush=True)
    print("\n| robots | num_envs per process | mode | processes | env-steps/s (wall, summed) | env-steps per CPU-second "
          "| CPU-ns per robot-step |")
    print("|---|---|---|---|---|---|---|")
    for n_robots in args.robots:
        for num_envs in sizes:
            for mode in args.modes:
                timing = measure_processes(args.processes, threads, num_envs, n_robots, mode == "compiled",
                                           args.device, args.min_steps)
                print(f"| {n_robots} | {num_envs} | {mode} | {args.processes} | {timing.wall_rate:,.0f} | "
                      f"{timing.cpu_rate:,.0f} | {1e9 / (timing.cpu_rate * n_robots):,.0f} |", flush=True)


if __name__ == "__main__":
    main()
