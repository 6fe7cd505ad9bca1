"""What the central task allocation (``env.task_allocation=true``) costs per step, against the fleet size.

Every rung of the scale ladder (tiny-2ag .. scale-128ag) is stepped with uniform random actions through
``step_and_maybe_reset`` with :class:`~warehouse_marl.envs.rware.allocation.TaskAllocation` over it, at a
batch of about ``--agents`` robots (``num_envs = agents / n``). The transform's own work (its ``_step``
and ``_reset``: the change test, the reallocation where something changed, the features) and, inside
it, ``linear_sum_assignment``'s calls are timed in CPU seconds of this process (``time.process_time``),
so the figures hold on a loaded machine; the env's own step is timed the same way, for scale. Random
play toggles loads often (a fifth of the actions), so it changes robots' status more often than a
trained policy does: an upper side of the reallocation rate. Prints a markdown table.

    python benchmarks/allocation_cost.py                  # every rung (a few minutes)
    python benchmarks/allocation_cost.py --tasks scale-128ag --agents 2048 --steps 200
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import time

import torch
from torchrl.envs import TransformedEnv

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.rware import allocation
from warehouse_marl.envs.rware.allocation import TaskAllocation
from warehouse_marl.envs.rware.tasks import LADDER_TASKS
from warehouse_marl.envs.rware.types import N_ACTIONS


class Clock:
    """CPU seconds spent inside the wrapped callables."""

    def __init__(self):
        self.seconds = 0.0

    def wrap(self, fn):
        def timed(*args, **kwargs):
            started = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds += time.process_time() - started
        return timed


def measure(task: str, num_envs: int, steps: int, seed: int = 0) -> dict:
    base = RwareEnv(task, num_envs=num_envs, seed=seed, include_state=False)
    transform = TaskAllocation(base)
    env = TransformedEnv(base, transform)
    transform_clock, solver_clock, env_clock = Clock(), Clock(), Clock()
    transform._step = transform_clock.wrap(transform._step)
    transform._reset = transform_clock.wrap(transform._reset)
    assign = allocation.assign
    allocation.assign = solver_clock.wrap(assign)
    base._step = env_clock.wrap(base._step)
    generator = torch.Generator().manual_seed(seed)
    try:
        td = env.reset()
        for _ in range(5):  # warm-up
            td["agents", "action"] = torch.randint(0, N_ACTIONS, (num_envs, base.n_agents), generator=generator)
            td = env.step_and_maybe_reset(td)[1]
        for clock in (transform_clock, solver_clock, env_clock):
            clock.seconds = 0.0
        transform.reallocations = transform.solver_calls = 0
        for _ in range(steps):
            td["agents", "action"] = torch.randint(0, N_ACTIONS, (num_envs, base.n_agents), generator=generator)
            td = env.step_and_maybe_reset(td)[1]
    finally:
        allocation.assign = assign
    env_steps = num_envs * steps
    return {"task": task, "robots": base.n_agents, "num_envs": num_envs,
            "reallocated": transform.reallocations / env_steps, "solver_calls": transform.solver_calls / env_steps,
            "transform_us": 1e6 * transform_clock.seconds / env_steps,
            "solver_us": 1e6 * solver_clock.seconds / env_steps,
            "env_us": 1e6 * env_clock.seconds / env_steps}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="*", default=list(LADDER_TASKS))
    parser.add_argument("--agents", type=int, default=2048, help="robots per batch (num_envs = agents / n)")
    parser.add_argument("--steps", type=int, default=200, help="timed steps per rung")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next((line.split(":", 1)[1].strip() for line in cpu.splitlines() if line.startswith("Model name")), "?")
    print(f"CPU: {model} ({platform.machine()}), torch threads: {args.threads}, load average: "
          f"{open('/proc/loadavg').read().split()[:3]}, {args.steps} random steps per rung\n")
    print("| task | robots | envs | envs reallocated / env-step | solver calls / env-step | transform µs CPU / "
          "env-step | of which linear_sum_assignment | µs / robot-step | env step µs CPU / env-step | transform / env |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for task in args.tasks:
        robots = RwareEnv(task, num_envs=1).n_agents
        row = measure(task, max(1, args.agents // robots), args.steps)
        print(f"| `{task}` | {row['robots']} | {row['num_envs']} | {row['reallocated']:.3f} | {row['solver_calls']:.3f} | "
              f"{row['transform_us']:.1f} | {row['solver_us']:.1f} | {row['transform_us'] / row['robots']:.2f} | "
              f"{row['env_us']:.1f} | {row['transform_us'] / row['env_us']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
