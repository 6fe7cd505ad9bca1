"""Environment throughput: env-steps/s with random actions through ``step_and_maybe_reset``.

Measures :class:`warehouse_marl.envs.RwareEnv` (eager and with ``compile_dynamics=True``) for
several batch sizes and tasks, and the reference ``rware`` package (one env, one process) in the
same run, then prints a markdown table for ``benchmarks/README.md``.

    python benchmarks/env_throughput.py                 # full table (several minutes)
    python benchmarks/env_throughput.py --quick         # smaller sweep
    python benchmarks/env_throughput.py --device cuda
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch
from stepping import time_random_steps

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.rware.types import N_ACTIONS

# A 64-agent warehouse: 9 shelf columns x 4 shelf rows (38 x 28 cells, 576 shelves).
LARGE_64 = ("64ag-custom", dict(shelf_columns=9, shelf_rows=4, column_height=8, n_agents=64, request_queue_size=64))
TASKS = [("tiny-2ag", {}), ("small-4ag", {}), ("medium-6ag", {}), LARGE_64]


def measure_env(task: str, overrides: dict, num_envs: int, device: str, compiled: bool, include_state: bool,
                min_steps: int = 600, budget_s: float = 8.0) -> float:
    """Env-steps per second over at least one reset (episodes last 500 steps)."""
    kwargs = dict(overrides)
    name = None if task.endswith("custom") else task
    env = RwareEnv(name, num_envs=num_envs, device=device, seed=0, include_state=include_state,
                   compile_dynamics=compiled, **kwargs)
    timing = time_random_steps(env, N_ACTIONS, warmup=5, keep_going=lambda steps, elapsed: steps < min_steps and (
        steps < 20 or elapsed < budget_s))
    return timing.wall_rate


def measure_reference(task: str, overrides: dict, steps: int = 3000) -> float:
    import rware.warehouse as rw

    from warehouse_marl.envs import PARAMETER_NAMES, make_config

    config = make_config(None if task.endswith("custom") else task, **overrides)
    kwargs = {name: getattr(config, name) for name in PARAMETER_NAMES}
    kwargs["reward_type"] = rw.RewardType[config.reward_type.name]
    kwargs["observation_type"] = rw.ObservationType[config.observation_type.name]
    kwargs["image_observation_layers"] = [rw.ImageLayer[layer.name] for layer in config.image_observation_layers]
    env = rw.Warehouse(**kwargs)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, done, _, _ = env.step(rng.integers(0, 5, size=config.n_agents).tolist())
        if done:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--quick", action="store_true", help="fewer batch sizes and tasks")
    parser.add_argument("--no-state", action="store_true", help="also measure include_state=False")
    parser.add_argument("--num-envs", type=int, nargs="*", default=None)
    args = parser.parse_args()
    sizes = args.num_envs or ([1, 256, 4096] if args.quick else [1, 16, 256, 1024, 4096, 16384])
    tasks = TASKS[:1] + TASKS[-1:] if args.quick else TASKS
    print(f"machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} torch threads, "
          f"torch {torch.__version__}, device {args.device}")
    rows = []
    for task, overrides in tasks:
        reference = measure_reference(task, overrides, steps=300 if "64" in task else 3000)
        n_agents = RwareEnv(None if task.endswith("custom") else task, **overrides).n_agents
        for include_state in ([True, False] if args.no_state else [True]):
            best = 0.0
            for num_envs in sizes:
                if n_agents * num_envs > 2**20:  # keep the 64-agent sweep within memory
                    continue
                for compiled in (False, True):
                    rate = measure_env(task, overrides, num_envs, args.device, compiled, include_state)
                    best = max(best, rate)
                    rows.append((task, include_state, num_envs, "compiled" if compiled else "eager", rate))
                    print(f"{task:12s} state={include_state!s:5s} B={num_envs:6d} "
                          f"{'compiled' if compiled else 'eager':8s} {rate:14,.0f} env-steps/s", flush=True)
            rows.append((task, include_state, "best", "", best))
            print(f"{task:12s} state={include_state!s:5s} best {best:,.0f} env-steps/s = {best / reference:,.0f}x "
                  f"the reference ({reference:,.0f}); per agent-step {1e9 / (best * n_agents):.1f} ns", flush=True)
    print("\n| task | state | num_envs | mode | env-steps/s |\n|---|---|---|---|---|")
    for task, include_state, num_envs, mode, rate in rows:
        print(f"| {task} | {include_state} | {num_envs} | {mode} | {rate:,.0f} |")


if __name__ == "__main__":
    main()
