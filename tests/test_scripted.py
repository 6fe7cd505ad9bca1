"""``algo=scripted``: the continuous warehouse's straight-line script as an algorithm. It delivers where
random play does not, it chooses what the benchmark's former env-internal version chose (kept here as
the reference), it refuses envs it cannot drive, and it runs through the training app."""

from __future__ import annotations

import math

import pytest
import torch
from training_app import train_in_process

from warehouse_marl.algorithms import EnvInfo, RandomSettings, build_algorithm
from warehouse_marl.algorithms.scripted import ScriptedSettings
from warehouse_marl.envs.continuous import Action, ContinuousWarehouseEnv
from warehouse_marl.envs.continuous.dynamics import targets, wrap_angle
from warehouse_marl.envs.rware import RwareEnv


def reference_actions(env: ContinuousWarehouseEnv) -> torch.Tensor:
    """The rule as ``benchmarks/continuous_scripted.py`` computed it before ``algo=scripted`` (from the
    env's internal state and config): the reference the algorithm's observation-based rule must match."""
    state, config = env._state, env.config
    target, has_target, carrying_requested, _ = targets(env.layout, env.rules, state)
    offset = target - state.robot_pos
    bearing = wrap_angle(torch.atan2(offset[..., 1], offset[..., 0]) - state.robot_heading)
    distance = offset.norm(dim=-1)
    half_turn = math.radians(config.turn_speed_deg) * config.decision_seconds / 2
    actions = torch.where(bearing > half_turn, int(Action.TURN_LEFT),
                          torch.where(bearing < -half_turn, int(Action.TURN_RIGHT), int(Action.FORWARD)))
    carrying = state.robot_carrying >= 0
    at_package = ~carrying & (distance <= config.pickup_range)
    at_zone = carrying_requested & (distance <= config.zone_radius)
    junk = carrying & ~carrying_requested
    actions = torch.where(at_package | at_zone | junk, int(Action.PICKUP_DROP), actions)
    return torch.where(has_target | carrying, actions, int(Action.NOOP))


def scripted_policy(env: ContinuousWarehouseEnv, task: str = "default", **overrides):
    settings = ScriptedSettings(env_task=task, env_overrides=overrides)
    return build_algorithm("scripted", EnvInfo.from_env(env), settings, None).greedy_policy


def deliveries_in_one_episode(env: ContinuousWarehouseEnv, policy) -> float:
    td, delivered = env.reset(), 0.0
    for _ in range(env.config.max_steps):
        stepped, td = env.step_and_maybe_reset(policy(td))
        delivered += float(stepped["next", "stats", "deliveries"].sum())
    return delivered


def test_it_delivers_on_the_default_warehouse_where_random_play_delivers_less():
    scripted, random = [], []
    for seed in (0, 1):
        env = ContinuousWarehouseEnv(num_envs=8, seed=seed)
        scripted.append(deliveries_in_one_episode(env, scripted_policy(env)))
        env = ContinuousWarehouseEnv(num_envs=8, seed=seed)
        torch.manual_seed(seed)
        random.append(deliveries_in_one_episode(env, build_algorithm(
            "random", EnvInfo.from_env(env), RandomSettings(), None).greedy_policy))
    assert min(scripted) > 0 and sum(scripted) > sum(random), (scripted, random)


@pytest.mark.parametrize("task, overrides", [
    ("default", {}),
    ("default", {"request_queue_size": 1, "lidar_hit_types": True, "n_rays": 12}),  # idle robots; a longer LIDAR
    ("large-16", {}),
])
def test_its_actions_are_the_former_env_internal_rules_on_states_of_mixed_play(task, overrides):
    """States from play that follows the rule 80 % of the time and acts at random otherwise (so robots pick
    up unrequested packages, reach zones, lose their targets); at every step the algorithm's actions from
    the observation equal the reference's from the env's state."""
    env = ContinuousWarehouseEnv(task, num_envs=16, seed=3, **overrides)
    policy = scripted_policy(env, task, **overrides)
    generator = torch.Generator().manual_seed(0)
    td, seen = env.reset(), torch.zeros(len(Action), dtype=torch.int64)
    toggles = {"carrying": 0, "free": 0}
    for _ in range(150):
        expected = reference_actions(env)
        actions = policy(td.clone())["agents", "action"]
        assert torch.equal(actions, expected)
        seen += torch.bincount(actions.flatten(), minlength=len(Action))
        carrying = env._state.robot_carrying >= 0
        toggles["carrying"] += int((carrying & (actions == Action.PICKUP_DROP)).sum())
        toggles["free"] += int((~carrying & (actions == Action.PICKUP_DROP)).sum())
        noise = torch.rand(actions.shape, generator=generator) < 0.2
        td["agents", "action"] = torch.where(noise, torch.randint(0, len(Action), actions.shape, generator=generator),
                                             actions)
        _, td = env.step_and_maybe_reset(td)
    assert all(seen[int(a)] > 0 for a in (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT, Action.PICKUP_DROP))
    assert toggles["carrying"] > 0 and toggles["free"] > 0  # drops (in a zone or of junk) and pick-ups
    if overrides.get("request_queue_size") == 1:
        assert seen[int(Action.NOOP)] > 0  # a robot with nothing to fetch waits


def test_it_refuses_envs_it_cannot_drive(tmp_path):
    rware = RwareEnv("tiny-2ag", seed=0)
    with pytest.raises(ValueError, match="env family 'continuous'.*this env's family is 'rware'"):
        build_algorithm("scripted", EnvInfo.from_env(rware), ScriptedSettings(env_family="rware"), None)
    with pytest.raises(SystemExit, match="algo=scripted .*env family 'continuous'.*family is 'rware'"):
        train_in_process("algo=scripted", "env=tiny_2ag", "experiment=quick", run_dir=tmp_path / "rware")
    paper = ContinuousWarehouseEnv("paper-observations", seed=0)
    with pytest.raises(ValueError, match="observation_layout='paper'.*observation_layout=lidar"):
        build_algorithm("scripted", EnvInfo.from_env(paper), ScriptedSettings(env_task="paper-observations"), None)
    large = ContinuousWarehouseEnv("large-16", seed=0)  # settings that describe another warehouse
    with pytest.raises(ValueError, match="3 robots.*do not describe this env \\(16 robots"):
        build_algorithm("scripted", EnvInfo.from_env(large), ScriptedSettings(), None)


def test_it_runs_through_the_training_app_and_delivers(tmp_path):
    """With an env override the settings copy it (a fourth robot: the builder checks the robots against the env's)."""
    final = train_in_process("experiment=scripted", "env=continuous_warehouse", "env.overrides.n_robots=4",
                             "algo.num_envs=4",
                             "algo.frames_per_batch=800", "train.total_frames=800", "train.log_interval=800",
                             "train.eval_interval=800", "train.checkpoint_interval=800", "train.eval_episodes=4",
                             "train.gif=false", "train.progress_bar=false", run_dir=tmp_path / "run")
    assert final["eval/deliveries"] > 0
    assert (tmp_path / "run" / "checkpoints" / "last.pt").is_file()
