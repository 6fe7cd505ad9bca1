"""Continuous warehouse throughput: env-steps/s with random actions through ``step_and_maybe_reset``.

Measures :class:`warehouse_marl.envs.continuous.ContinuousWarehouseEnv` (36-ray LIDAR, the default
10 x 10 floor and shelves) with 3 and 16 robots for several batch sizes, eager and with
``compile_dynamics=True``, and prints a markdown table for ``benchmarks/README.md``. Every point
reports the wall-clock rate and the rate per CPU-second of this process (``time.process_time``),
which stays meaningful on a shared machine where the process gets only part of a core.

    python benchmarks/continuous_throughput.py                  # full sweep (B = 1 ... 16384)
    python benchmarks/continuous_throughput.py --quick          # B in {1, 256, 4096}
    python benchmarks/continuous_throughput.py --threads 1 --robots 3
"""

from __future__ import annotations

import argparse
import platform
import time

import torch

from warehouse_marl.envs.continuous import ContinuousWarehouseEnv


def measure(num_envs: int, n_robots: int, compiled: bool, device: str, min_steps: int, budget_s: float):
    """``(env-steps per wall second, env-steps per CPU second)`` over at least ``min_steps`` steps."""
    env = ContinuousWarehouseEnv(num_envs=num_envs, n_robots=n_robots, seed=0, device=device,
                                 compile_dynamics=compiled)
    generator = torch.Generator(device=device).manual_seed(0)
    td = env.reset()
    for _ in range(3):  # warm-up (and compilation)
        td["agents", "action"] = torch.randint(0, 6, (num_envs, n_robots), generator=generator, device=device)
        _, td = env.step_and_maybe_reset(td)
    _sync(device)
    steps, wall, cpu = 0, time.perf_counter(), time.process_time()
    while steps < min_steps or (time.perf_counter() - wall < budget_s and steps < 20 * min_steps):
        td["agents", "action"] = torch.randint(0, 6, (num_envs, n_robots), generator=generator, device=device)
        _, td = env.step_and_maybe_reset(td)
        steps += 1
    _sync(device)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return num_envs * steps / wall, num_envs * steps / max(cpu, 1e-9)


def _sync(device: str) -> None:
    if str(device).startswith("cuda"):
        torch.cuda.synchronize()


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
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    sizes = args.num_envs or ([1, 256, 4096] if args.quick else [1, 16, 256, 1024, 4096, 16384])
    print(f"machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} torch threads, "
          f"torch {torch.__version__}, device {args.device}", flush=True)
    rows = []
    for n_robots in args.robots:
        for num_envs in sizes:
            for mode in args.modes:
                wall_rate, cpu_rate = measure(num_envs, n_robots, mode == "compiled", args.device, args.min_steps,
                                              args.budget)
                rows.append((n_robots, num_envs, mode, wall_rate, cpu_rate))
                print(f"robots={n_robots:3d} B={num_envs:6d} {mode:8s} {wall_rate:12,.0f} env-steps/s "
                      f"{cpu_rate:12,.0f} per CPU-s  {1e9 / (cpu_rate * n_robots):9.1f} CPU-ns per robot-step",
                      flush=True)
    print("\n| robots | num_envs | mode | env-steps/s (wall) | env-steps per CPU-second | CPU-ns per robot-step |")
    print("|---|---|---|---|---|---|")
    for n_robots, num_envs, mode, wall_rate, cpu_rate in rows:
        print(f"| {n_robots} | {num_envs} | {mode} | {wall_rate:,.0f} | {cpu_rate:,.0f} | "
              f"{1e9 / (cpu_rate * n_robots):,.1f} |")
    for n_robots in args.robots:
        best = max((row for row in rows if row[0] == n_robots), key=lambda row: row[4])
        print(f"best with {n_robots} robots: {best[4]:,.0f} env-steps per CPU-second (B={best[1]}, {best[2]}; "
              f"{best[3]:,.0f} per wall second), {1e9 / (best[4] * n_robots):.1f} CPU-ns per robot-step")


if __name__ == "__main__":
    main()
