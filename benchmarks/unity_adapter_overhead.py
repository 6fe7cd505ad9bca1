"""Python-side cost of a Unity step: mlagents-envs' ``UnityEnvironment`` alone, TorchRL's
``UnityMLAgentsWrapper`` over it, and ``UnityWarehouseEnv`` (our keys, ``step_and_maybe_reset``),
all over the scripted communicator of ``tests/unity_mock.py`` (3 agents, 36 observations, one
6-way branch), so Unity's own simulation time is zero here. Random actions. Needs the unity extra.

    python benchmarks/unity_adapter_overhead.py --batch 1 4 16 --steps 400

A real build adds its physics and the gRPC round trip (the paper's scene ran 14-29 env-steps/s).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def raw_unity(batch: int, steps: int) -> float:
    """env-steps/s of ``batch`` UnityEnvironments driven with set_actions / step (no TorchRL)."""
    from mlagents_envs.base_env import ActionTuple
    from mlagents_envs.environment import UnityEnvironment

    envs = [UnityEnvironment("mock-build", worker_id=w) for w in range(batch)]
    for env in envs:
        env.reset()
    behavior = next(iter(envs[0].behavior_specs))
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        for env in envs:
            deciding = len(env.get_steps(behavior)[0])  # none right after the scene ended an episode
            env.set_actions(behavior, ActionTuple(discrete=rng.integers(0, 6, (deciding, 1), dtype=np.int32)))
            env.step()
    rate = batch * steps / (time.perf_counter() - start)
    for env in envs:
        env.close()
    return rate


def torchrl_wrapper(batch: int, steps: int) -> float:
    """env-steps/s of ``batch`` UnityMLAgentsWrapper (one group, categorical actions), stepped in turn."""
    from mlagents_envs.environment import UnityEnvironment
    from torchrl.envs import UnityMLAgentsWrapper
    from torchrl.envs.utils import MarlGroupMapType

    envs = [UnityMLAgentsWrapper(env=UnityEnvironment("mock-build", worker_id=w), categorical_actions=True,
                                 group_map=MarlGroupMapType.ALL_IN_ONE_GROUP) for w in range(batch)]
    tds = [env.reset() for env in envs]
    start = time.perf_counter()
    for _ in range(steps):
        for k, env in enumerate(envs):
            _, tds[k] = env.step_and_maybe_reset(env.rand_action(tds[k]))
    rate = batch * steps / (time.perf_counter() - start)
    for env in envs:
        env.close()
    return rate


def adapter(batch: int, steps: int) -> float:
    """env-steps/s of one UnityWarehouseEnv of ``batch`` copies through step_and_maybe_reset."""
    from warehouse_marl.envs.unity import UnityWarehouseEnv

    env = UnityWarehouseEnv("mock-build", num_envs=batch)
    td = env.reset()
    start = time.perf_counter()
    for _ in range(steps):
        td["agents", "action"] = torch.randint(0, 6, (batch, 3))
        _, td = env.step_and_maybe_reset(td)
    rate = batch * steps / (time.perf_counter() - start)
    env.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 4, 16])
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args()
    logging.disable(logging.WARNING)  # the mock's version warnings, once per copy
    from unity_mock import patched_unity

    print("| copies | UnityEnvironment | UnityMLAgentsWrapper | UnityWarehouseEnv | adapter ms/step per copy |\n"
          "|---|---|---|---|---|")
    with patched_unity():
        for batch in args.batch:
            raw = raw_unity(batch, args.steps)
            wrapped = torchrl_wrapper(batch, args.steps)
            ours = adapter(batch, args.steps)
            print(f"| {batch} | {raw:,.0f} | {wrapped:,.0f} | {ours:,.0f} | {1000 / ours:.2f} |")


if __name__ == "__main__":
    main()
