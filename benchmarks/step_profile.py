"""Where one step's time goes at small batches: the profile table of ``benchmarks/README.md``.

For ``RwareEnv("tiny-2ag")`` and ``ContinuousWarehouseEnv()`` at ``num_envs`` 1 and 16, and for their
PettingZoo adapters, each layer of a step is timed on its own (eager, random actions, medians of
alternating rounds) and the pure parts' tensor ops are counted (ATen calls, with a
``TorchDispatchMode``):

* rules: the family's pure transition without the observation (RWARE: ``dynamics.step``, or at one
  env the step on Python ints, ``one_env.OneEnvStep``; continuous: ``dynamics.transition``);
* observe: the observation, action mask and global state of the new state;
* output TensorDict: ``_output`` (the TensorDicts of one step);
* TorchRL ``step``: ``env.step`` minus the three above (action check, ``_step_proc_data``, the
  ``"next"`` nesting); ``step_and_maybe_reset``: the extra of ``step_mdp`` and the done check;
* adapter: ``ParallelEnv.step`` minus the pure transition (action dict checks, numpy conversion,
  per-agent dicts).

    python benchmarks/step_profile.py
"""

from __future__ import annotations

import collections
import statistics
import time
from collections.abc import Callable

import torch
from env_throughput import cpu_model
from torch.utils._python_dispatch import TorchDispatchMode

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.continuous import ContinuousWarehouseEnv
from warehouse_marl.envs.continuous import dynamics as continuous_dynamics
from warehouse_marl.envs.continuous.pettingzoo_env import ContinuousWarehouseParallelEnv
from warehouse_marl.envs.rware import dynamics as rware_dynamics
from warehouse_marl.envs.rware.pettingzoo_env import RwareParallelEnv


class CountOps(TorchDispatchMode):
    """Counts ATen calls made inside the ``with`` block."""

    def __init__(self):
        super().__init__()
        self.count = collections.Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        self.count[str(func)] += 1
        return func(*args, **(kwargs or {}))


def ops_of(fn: Callable[[], object]) -> int:
    with CountOps() as counter:
        fn()
    return sum(counter.count.values())


def microseconds(fns: dict[str, Callable[[], object]], rounds: int = 5, calls: int = 200) -> dict[str, float]:
    """Median µs per call of each function, over ``rounds`` alternating rounds of ``calls`` calls."""
    samples = {name: [] for name in fns}
    for fn in fns.values():
        fn()
    for _ in range(rounds):
        for name, fn in fns.items():
            start = time.perf_counter()
            for _ in range(calls):
                fn()
            samples[name].append((time.perf_counter() - start) / calls * 1e6)
    return {name: statistics.median(values) for name, values in samples.items()}


def profile_env(env, rules: Callable, pettingzoo=None) -> list[tuple[str, int | str, float]]:
    """``(layer, op count, µs)`` rows for one env (``rules(state, actions, draws)`` is its pure rules)."""
    num_envs, n_actions = env.batch_size[0], len(env.action_enum)
    generator = torch.Generator().manual_seed(0)
    td = env.reset()
    observe = env._make_observe()

    def actions():
        return torch.randint(0, n_actions, (num_envs, env.n_agents), generator=generator)

    def transition():
        env._state, info, observed = env._transition(env._state, actions(), env._step_draws())
        return info, observed

    info, observed = transition()
    state_copy = lambda: type(env._state)(*(field.clone() for field in env._state))  # noqa: E731

    def rules_only():  # on a copy: the RWARE rules update the grid caches in place
        return rules(state_copy(), actions(), env._step_draws())

    def clone_only():
        return state_copy()

    def step():
        td.set(("agents", "action"), actions())
        return env.step(td)

    def step_and_maybe_reset():
        td.set(("agents", "action"), actions())
        return env.step_and_maybe_reset(td)

    fns = {"clone": clone_only, "rules": rules_only, "observe": lambda: observe(env._state),
           "transition": transition, "output": lambda: env._output(observed, info), "step": step,
           "step_and_maybe_reset": step_and_maybe_reset}
    if pettingzoo is not None:
        pettingzoo.reset(seed=0)
        samples = [{agent: pettingzoo.action_space(agent).sample() for agent in pettingzoo.possible_agents}
                   for _ in range(64)]
        cursor = iter(range(10**9))

        def pettingzoo_step():
            if not pettingzoo.agents:
                pettingzoo.reset()
            pettingzoo.step(samples[next(cursor) % 64])

        inner = pettingzoo.torchrl_env
        inner_actions = torch.zeros(1, inner.n_agents, dtype=torch.int64)

        def inner_transition():
            inner._state, _, _ = inner._transition(inner._state, inner_actions, inner._step_draws())

        fns.update(pettingzoo=pettingzoo_step, inner_transition=inner_transition)
    times = microseconds(fns)
    rules_us = times["rules"] - times["clone"]
    step_us, pure_us = times["step"], times["transition"]
    rows = [("rules (pure, no observation)", ops_of(rules_only) - ops_of(clone_only), rules_us),
            ("observe (observation, mask, state)", ops_of(lambda: observe(env._state)), times["observe"]),
            ("= pure transition", ops_of(transition), pure_us),
            ("output TensorDicts", "", times["output"]),
            ("TorchRL step bookkeeping", "", step_us - pure_us - times["output"]),
            ("= env.step", ops_of(step), step_us),
            ("+ step_mdp / done check", "", times["step_and_maybe_reset"] - step_us),
            ("= step_and_maybe_reset", "", times["step_and_maybe_reset"])]
    if pettingzoo is not None:
        rows += [("PettingZoo adapter around the transition", "", times["pettingzoo"] - times["inner_transition"]),
                 ("= ParallelEnv.step", "", times["pettingzoo"])]
    return rows


def main() -> None:
    torch.set_num_threads(1)
    print(f"CPU: {cpu_model()}, 1 torch thread, torch {torch.__version__}\n")
    cases = []
    for num_envs in (1, 16):
        env = RwareEnv("tiny-2ag", num_envs=num_envs, seed=0)

        def rware_rules(state, actions, draws, env=env):
            if env._one_env_step is not None:  # one warehouse: the rules on Python ints (one_env.py)
                return env._one_env_step(state, actions, draws)
            return rware_dynamics.step(env.geometry, env.rules, state, actions, draws)

        cases.append((f"RwareEnv tiny-2ag, num_envs={num_envs}", env, rware_rules,
                      RwareParallelEnv("tiny-2ag", seed=0) if num_envs == 1 else None))
        cenv = ContinuousWarehouseEnv(num_envs=num_envs, seed=0)

        def continuous_rules(state, actions, draws, env=cenv):
            return continuous_dynamics.transition(env.layout, env.rules, state, actions, draws)

        cases.append((f"ContinuousWarehouseEnv default, num_envs={num_envs}", cenv, continuous_rules,
                      ContinuousWarehouseParallelEnv(seed=0) if num_envs == 1 else None))
    for title, env, rules, pettingzoo in cases:
        print(f"\n{title}\n\n| layer | tensor ops | µs per step |\n|---|---|---|")
        for layer, ops, us in profile_env(env, rules, pettingzoo):
            print(f"| {layer} | {ops} | {us:,.0f} |", flush=True)


if __name__ == "__main__":
    main()
