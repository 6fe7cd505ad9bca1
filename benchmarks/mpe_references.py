"""Reference returns on MPE simple_spread: a random policy and two scripted ones.

Runs ``mpe2``'s ``simple_spread_v3.parallel_env(N=3, local_ratio=0.5, max_cycles=25,
continuous_actions=False)`` for many episodes (episode ``i`` is reset with seed ``seed + i``) with

- ``random``: uniform discrete actions from ``numpy.random.default_rng(seed)``;
- ``nearest landmark``: each agent heads for the landmark nearest to itself (no coordination, so
  agents often pile onto the same landmark and collide);
- ``best assignment``: each agent heads for its landmark under the agent-to-landmark assignment
  with the smallest total distance (all 3! assignments tried). Every agent sees all landmarks and
  all other agents, so each computes the same assignment from its own observation.

and prints a markdown table: team return per episode (summed over agents and steps, mean ± population std
over episodes), mean agent return (team / N, the unit papers report), and the improvement over
random, ``(team - random_team) / |random_team| * 100`` (positive = better).

    python benchmarks/mpe_references.py --episodes 200

Observation layout relied on (mpe2 1.1.1, ``simple_spread.Scenario.observation``; 18 = 6N floats):

- ``[0:2]`` own velocity, ``[2:4]`` own absolute position;
- ``[4:4+2N]`` landmark positions relative to the agent, in the same landmark order for all agents;
- next ``2(N-1)`` floats: the other agents' positions relative to the agent (agent-index order,
  self skipped); the last ``2(N-1)`` are the others' communication, always 0 (agents are silent).

Discrete actions (``SimpleEnv._set_action``): 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y. Dynamics per step
(``World.integrate_state``, dt 0.1, damping 0.25, accel 5, mass 1): ``pos += 0.1 * vel`` then
``vel = 0.75 * vel + 0.5 * thrust``. The scripted controller aims at ``target - LEAD * vel`` (the
lead term brakes before arrival: coasting alone would carry the agent ``0.4 * vel`` further),
thrusts along the axis with the larger error and idles inside a ``DEADBAND``.
"""

from __future__ import annotations

import argparse
import itertools
import os
import time

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # mpe2 imports pygame; never open a display
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "hide")

N_AGENTS = 3
LEAD = 0.25  # multiple of the velocity taken off the target error (tuned over 0..0.4; 0.4 = stop on target)
DEADBAND = 0.025  # no-op when both axis errors are below this
POLICIES = {"random": None, "nearest landmark": "nearest", "best assignment": "assignment"}


def scripted_action(observation: np.ndarray, mode: str, n_agents: int = N_AGENTS) -> int:
    """Discrete action moving one agent toward its target landmark, from its own observation only."""
    obs = np.asarray(observation, dtype=np.float64)
    landmarks = obs[4 : 4 + 2 * n_agents].reshape(n_agents, 2)  # relative to this agent
    if mode == "nearest":
        target = landmarks[np.argmin(np.linalg.norm(landmarks, axis=1))]
    elif mode == "assignment":
        others = obs[4 + 2 * n_agents : 4 + 4 * n_agents - 2].reshape(n_agents - 1, 2)
        agents = np.vstack([np.zeros(2), others])  # this agent first; the optimum doesn't depend on order
        dist = np.linalg.norm(agents[:, None, :] - landmarks[None, :, :], axis=2)  # [agent, landmark]
        rows = np.arange(n_agents)
        best = min(itertools.permutations(range(n_agents)), key=lambda perm: dist[rows, list(perm)].sum())
        target = landmarks[best[0]]
    else:
        raise ValueError(f"mode must be 'nearest' or 'assignment', got {mode!r}")
    error = target - LEAD * obs[0:2]
    axis = int(np.argmax(np.abs(error)))
    if abs(error[axis]) < DEADBAND:
        return 0
    return 1 + 2 * axis + int(error[axis] > 0)


def run(policy_name: str, episodes: int = 200, seed: int = 0) -> dict:
    """Play ``episodes`` episodes (reset seeds ``seed .. seed+episodes-1``) and summarise team returns."""
    from mpe2 import simple_spread_v3

    mode = POLICIES[policy_name]
    env = simple_spread_v3.parallel_env(N=N_AGENTS, local_ratio=0.5, max_cycles=25, continuous_actions=False)
    rng = np.random.default_rng(seed)
    team_returns = []
    for episode in range(episodes):
        observations, _ = env.reset(seed=seed + episode)
        total = 0.0
        while env.agents:
            if mode is None:
                actions = {agent: int(rng.integers(5)) for agent in env.agents}
            else:
                actions = {agent: scripted_action(obs, mode, N_AGENTS) for agent, obs in observations.items()}
            observations, rewards, _, _, _ = env.step(actions)
            total += sum(rewards.values())
        team_returns.append(total)
    env.close()
    team = np.array(team_returns)
    return dict(policy=policy_name, episodes=episodes, seed=seed, team_mean=float(team.mean()),
                team_std=float(team.std()), agent_mean=float(team.mean() / N_AGENTS), team_returns=team_returns)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    start = time.perf_counter()
    results = [run(name, args.episodes, args.seed) for name in POLICIES]
    elapsed = time.perf_counter() - start
    random_team = results[0]["team_mean"]

    print("| policy | team return / episode (mean ± std) | mean agent return | improvement over random | episodes |")
    print("|---|---|---|---|---|")
    for r in results:
        improvement = (r["team_mean"] - random_team) / abs(random_team) * 100  # > 0: better than random
        print(f"| {r['policy']} | {r['team_mean']:.1f} ± {r['team_std']:.1f} | {r['agent_mean']:.1f} "
              f"| {improvement:+.0f} % | {r['episodes']} |")
    from importlib.metadata import version

    print(f"\nmpe2 {version('mpe2')}, seeds {args.seed}..{args.seed + args.episodes - 1}, {elapsed:.1f} s")


if __name__ == "__main__":
    main()
