"""Step-for-step parity of RwareEnv with the reference package rware==2.0.0.

Every step compares observations, rewards, positions, headings, carried shelves, request queues,
counters, done flags and the global state (see ``rware_reference.run_parity``). Only newly drawn
requests and equal-length chain ties are resynced, and both are counted.
"""

import pytest
from rware_reference import PARITY_CASES, run_parity

from warehouse_marl.envs import RwareEnv

CI_ENVS, CI_STEPS = 8, 250  # 2,000 env-steps per case in CI
SLOW_ENVS, SLOW_STEPS = 16, 1500  # 24,000 env-steps per case with -m slow


def _env(task, overrides, num_envs):
    return RwareEnv(task, num_envs=num_envs, seed=0, **overrides)


@pytest.mark.parametrize("case_id, task, overrides, probs", PARITY_CASES, ids=[c[0] for c in PARITY_CASES])
def test_parity_with_reference(case_id, task, overrides, probs):
    env = _env(task, overrides, CI_ENVS)
    kwargs = {"action_probs": probs} if probs else {}
    report = run_parity(env, CI_STEPS, seed=1, **kwargs)
    assert report.env_steps == CI_ENVS * CI_STEPS
    if probs is not None and env.config.request_queue_size > 0:
        # Cases with toggle-heavy play are there to exercise deliveries and replacements.
        assert report.deliveries > 0, f"{case_id}: no delivery happened, the case tests nothing about deliveries"


@pytest.mark.slow
@pytest.mark.parametrize("case_id, task, overrides, probs", PARITY_CASES, ids=[c[0] for c in PARITY_CASES])
def test_parity_with_reference_long(case_id, task, overrides, probs):
    env = _env(task, overrides, SLOW_ENVS)
    kwargs = {"action_probs": probs} if probs else {}
    run_parity(env, SLOW_STEPS, seed=2, **kwargs)


def test_parity_exercises_episode_ends_and_ties():
    """The matrix must actually hit the hard paths: resets after a time limit and chain ties."""
    env = _env("tiny-19ag", {"max_steps": 30}, 8)
    report = run_parity(env, 100, seed=3)
    assert report.episodes >= 8 * 3
    assert report.tie_steps > 0


def test_parity_harness_detects_a_divergence(monkeypatch):
    """A deliberately wrong rule (loaded agents driving through shelves) must be caught."""
    from warehouse_marl.envs.rware import dynamics

    original = dynamics.plan_moves

    def no_cancellation(geometry, rules, state, actions):
        empty = state.shelf_grid.clone().fill_(rules.n_shelves)
        return original(geometry, rules, state._replace(shelf_grid=empty), actions)

    monkeypatch.setattr(dynamics, "plan_moves", no_cancellation)
    env = _env("tiny-19ag", {}, 8)
    with pytest.raises(AssertionError, match="parity mismatch"):
        run_parity(env, 200, seed=1)
