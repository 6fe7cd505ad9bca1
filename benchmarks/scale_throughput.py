"""Environment throughput up the scale ladder: env-steps/s, agent-steps/s and peak memory per rung.

Every rung of ``warehouse_marl.envs.rware.tasks.LADDER_TASKS`` (tiny-2ag .. scale-128ag) is stepped
with uniform random actions through ``step_and_maybe_reset`` (the global ``"state"`` on, as the
centralised learners and the planner run it), eager and with ``compile_dynamics=True``, at a batch
of about ``--agents`` agents (``num_envs = agents / n``, at least 1). Each measurement runs in its
own process so that its peak resident memory (``ru_maxrss``) is its own; compilation happens in
the warm-up steps and is not timed. Prints a markdown table for ``benchmarks/README.md``.

    python benchmarks/scale_throughput.py                  # every rung (several minutes)
    python benchmarks/scale_throughput.py --tasks scale-128ag --agents 32768 --threads 2

Wall-clock rates depend on what else the machine runs; the CPU-time rate (env-steps per second of this
process's CPU time) is the one to compare between loaded runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys

import torch
from stepping import time_random_steps

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.rware.tasks import LADDER_TASKS, task_parameters
from warehouse_marl.envs.rware.types import N_ACTIONS


def measure(task: str, num_envs: int, compiled: bool, budget_s: float, min_steps: int, state: bool = True) -> dict:
    """One measurement in this process: ``env_steps_per_s``, ``agent_steps_per_s`` (wall clock),
    ``cpu_agent_steps_per_s`` (per second of CPU time), ``peak_mib``."""
    env = RwareEnv(task, num_envs=num_envs, seed=0, compile_dynamics=compiled, include_state=state)
    timing = time_random_steps(env, N_ACTIONS, warmup=5, keep_going=lambda steps, elapsed: steps < 10 or (
        steps < min_steps and elapsed < budget_s))
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return {"env_steps_per_s": timing.wall_rate, "agent_steps_per_s": timing.wall_rate * env.n_agents,
            "cpu_agent_steps_per_s": timing.cpu_rate * env.n_agents, "peak_mib": peak_kib / 1024}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="*", default=list(LADDER_TASKS))
    parser.add_argument("--agents", type=int, default=16384, help="agents per batch (num_envs = agents / n)")
    parser.add_argument("--budget", type=float, default=6.0, help="seconds of timed steps per measurement")
    parser.add_argument("--min-steps", type=int, default=200)
    parser.add_argument("--threads", type=int, default=1, help="torch threads per measurement")
    parser.add_argument("--modes", nargs="*", choices=("eager", "compiled"), default=["eager", "compiled"],
                        help="which step to measure (compiling the 128-robot step takes minutes)")
    parser.add_argument("--no-state", action="store_true",
                        help="without the global \"state\" (as IPPO runs it; MAPPO, QMIX and the planner read it)")
    parser.add_argument("--one", nargs=3, metavar=("TASK", "NUM_ENVS", "MODE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.one:
        task, num_envs, mode = args.one
        print(json.dumps(measure(task, int(num_envs), mode == "compiled", args.budget, args.min_steps,
                                 state=not args.no_state)))
        return
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor() or platform.machine()
    print(f"machine: {cpu}; {args.threads} torch thread(s); batch of ~{args.agents} agents per step; load average "
          f"{open('/proc/loadavg').read().split()[:3] if sys.platform == 'linux' else '?'}; global state "
          f"{'off' if args.no_state else 'on'}", flush=True)
    rows = []
    for task in args.tasks:
        n = task_parameters(task)["n_agents"]
        num_envs = max(1, args.agents // n)
        for mode in args.modes:
            out = subprocess.run([sys.executable, __file__, "--one", task, str(num_envs), mode, "--budget",
                                  str(args.budget), "--min-steps", str(args.min_steps), "--threads", str(args.threads),
                                  *(["--no-state"] if args.no_state else [])],
                                 capture_output=True, text=True, check=True,
                                 env={**os.environ, "OMP_NUM_THREADS": str(args.threads)})
            result = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append((task, n, num_envs, mode, result))
            print(f"{task:12s} n={n:4d} B={num_envs:5d} {mode:8s} {result['env_steps_per_s']:12,.0f} env-steps/s "
                  f"{result['agent_steps_per_s']:14,.0f} agent-steps/s ({result['cpu_agent_steps_per_s']:14,.0f} per "
                  f"CPU-s)  peak {result['peak_mib']:7,.0f} MiB", flush=True)
    print("\n| task | robots | num_envs | mode | env-steps/s | agent-steps/s | agent-steps per CPU-second | "
          "peak memory (MiB) |")
    print("|---|---|---|---|---|---|---|---|")
    for task, n, num_envs, mode, r in rows:
        print(f"| `{task}` | {n} | {num_envs} | {mode} | {r['env_steps_per_s']:,.0f} | {r['agent_steps_per_s']:,.0f} | "
              f"{r['cpu_agent_steps_per_s']:,.0f} | {r['peak_mib']:,.0f} |")


if __name__ == "__main__":
    main()
