"""The PettingZoo ParallelEnv adapter over one RwareEnv."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from gymnasium import spaces
from pettingzoo.test import parallel_api_test, parallel_seed_test
from tensordict import TensorDict

from warehouse_marl.envs import RwareEnv, RwareParallelEnv

OBSERVATION_TYPES = ["flattened", "image", "image_dict", "dict"]


def leaves(tree, prefix=()):
    """``(path, array)`` pairs of a nested dict of arrays (a bare array is one leaf)."""
    if isinstance(tree, dict):
        for key in sorted(tree):
            yield from leaves(tree[key], (*prefix, key))
    else:
        yield prefix, tree


def assert_same_observation(mine, theirs):
    mine_leaves, their_leaves = dict(leaves(mine)), dict(leaves(theirs))
    assert mine_leaves.keys() == their_leaves.keys()
    for path, value in mine_leaves.items():
        assert isinstance(value, np.ndarray), path
        np.testing.assert_array_equal(value, their_leaves[path], err_msg=str(path))


def random_actions(env: RwareParallelEnv) -> dict:
    return {agent: env.action_space(agent).sample() for agent in env.agents}


@pytest.mark.parametrize("observation_type", OBSERVATION_TYPES)
def test_parallel_api(observation_type):
    env = RwareParallelEnv("tiny-2ag", seed=0, observation_type=observation_type)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the API test reports soft failures as warnings
        parallel_api_test(env, num_cycles=1000)


@pytest.mark.parametrize("observation_type", ["flattened", "dict"])
def test_parallel_api_with_messages_and_action_masks(observation_type):
    env = RwareParallelEnv("tiny-2ag", seed=0, observation_type=observation_type, msg_bits=2, action_mask=True,
                           max_steps=100)
    assert env.action_space("agent_0") == spaces.MultiDiscrete([5, 2, 2])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=200)
    _, infos = env.reset(seed=0)
    mask = infos["agent_0"]["action_mask"]
    # gymnasium's MultiDiscrete wants one mask per sub-space: movement, then each message bit.
    assert isinstance(mask, tuple) and [m.shape for m in mask] == [(5,), (2,), (2,)]
    assert all(m.dtype == np.int8 for m in mask) and all(m.all() for m in mask[1:])
    np.testing.assert_array_equal(mask[0], env.torchrl_env.reset()["agents", "action_mask"][0, 0].numpy())
    space = env.action_space("agent_0")
    for _ in range(50):  # sampling with the mask never picks a masked movement
        action = space.sample(mask=mask)
        assert mask[0][action[0]] == 1


def test_discrete_action_mask_is_one_array():
    env = RwareParallelEnv("tiny-2ag", seed=0, action_mask=True, max_steps=20)
    _, infos = env.reset(seed=0)
    mask = infos["agent_0"]["action_mask"]
    assert isinstance(mask, np.ndarray) and mask.shape == (5,) and mask.dtype == np.int8
    for _ in range(50):
        assert mask[env.action_space("agent_0").sample(mask=mask)] == 1


@pytest.mark.parametrize("observation_type", OBSERVATION_TYPES)
def test_observations_lie_in_their_spaces(observation_type):
    env = RwareParallelEnv("tiny-2ag", seed=1, observation_type=observation_type, max_steps=40)
    observations, _ = env.reset()
    assert env.agents == env.possible_agents == ["agent_0", "agent_1"]
    while True:
        for agent, observation in observations.items():
            space = env.observation_space(agent)
            assert space.contains(observation), (agent, observation, space)
            for path, value in leaves(observation):
                assert isinstance(value, np.ndarray), path
                if observation_type != "dict":
                    assert value.dtype == np.float32, path
        if not env.agents:
            break
        observations, *_ = env.step(random_actions(env))


def test_spaces_follow_the_observation_type():
    flat = RwareParallelEnv("tiny-2ag").observation_space("agent_0")
    assert isinstance(flat, spaces.Box) and flat.shape == (71,) and flat.dtype == np.float32
    image = RwareParallelEnv("tiny-2ag", observation_type="image").observation_space("agent_1")
    assert isinstance(image, spaces.Box) and image.shape == (5, 3, 3) and image.dtype == np.float32
    image_dict = RwareParallelEnv("tiny-2ag", observation_type="image_dict").observation_space("agent_0")
    assert isinstance(image_dict, spaces.Dict) and set(image_dict.spaces) == {"image", "features"}
    dictionary = RwareParallelEnv("tiny-2ag", observation_type="dict").observation_space("agent_0")
    assert dictionary["self"]["direction"] == spaces.Discrete(4)
    assert dictionary["self"]["location"] == spaces.Box(0, np.array([9, 10]), dtype=np.int64)
    assert RwareParallelEnv("tiny-2ag").action_space("agent_0") == spaces.Discrete(5)
    env = RwareParallelEnv("tiny-2ag")
    assert env.observation_space("agent_0") is not env.observation_space("agent_1")  # seeded separately
    with pytest.raises(ValueError, match="valid agents"):
        env.observation_space("agent_7")


def test_short_episode_is_truncated_and_empties_agents():
    env = RwareParallelEnv("tiny-2ag", seed=0, max_steps=20)
    env.reset()
    for step in range(1, 21):
        assert env.agents == ["agent_0", "agent_1"]
        observations, rewards, terminations, truncations, infos = env.step(random_actions(env))
        for result in (observations, rewards, terminations, truncations, infos):
            assert set(result) == {"agent_0", "agent_1"}
        assert all(type(reward) is float for reward in rewards.values())
        assert all(type(flag) is bool for flag in (*terminations.values(), *truncations.values()))
        assert not any(terminations.values())
        assert all(truncations.values()) == (step == 20)
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"agent_0": 0, "agent_1": 0})
    env.reset()
    assert env.agents == ["agent_0", "agent_1"]


@pytest.mark.parametrize("observation_type", ["flattened", "dict"])
def test_seeded_resets_are_reproducible(observation_type):
    first = RwareParallelEnv("tiny-2ag", seed=11, observation_type=observation_type)
    second = RwareParallelEnv("tiny-2ag", seed=99, observation_type=observation_type)
    runs = []
    for env in (first, second, first):
        observations, _ = env.reset(seed=7)
        trajectory = [observations]
        for step in range(15):
            actions = {agent: (step + index) % 5 for index, agent in enumerate(env.agents)}
            trajectory.append(env.step(actions)[0])
        runs.append(trajectory)
    for other in runs[1:]:
        for mine, theirs in zip(runs[0], other):
            for agent in mine:
                assert_same_observation(mine[agent], theirs[agent])
    starts = {str(first.reset(seed=seed)[0]["agent_0"]) for seed in range(5)}
    assert len(starts) > 1, "different seeds should give different warehouses"


def test_pettingzoo_seed_test():
    parallel_seed_test(lambda: RwareParallelEnv("tiny-2ag", max_steps=50), num_cycles=50)


@pytest.mark.parametrize("actions, match", [
    ({"agent_0": 5, "agent_1": 0}, r"valid actions are an integer in 0\.\.4"),
    ({"agent_0": -1, "agent_1": 0}, "Invalid action -1 for agent_0"),
    ({"agent_0": 1.0, "agent_1": 0}, "Invalid action"),
    ({"agent_0": True, "agent_1": 0}, "Invalid action"),
    ({"agent_0": "1", "agent_1": 0}, "Invalid action"),
    ({"agent_0": [1], "agent_1": 0}, "Invalid action"),
    ({"agent_0": 1}, r"missing \['agent_1'\]; valid agents: \['agent_0', 'agent_1'\]"),
    ({"agent_0": 1, "agent_1": 1, "agent_2": 1}, r"unknown \['agent_2'\]"),
    ([1, 1], "must be a dict"),
])
def test_invalid_actions_raise(actions, match):
    env = RwareParallelEnv("tiny-2ag", seed=0)
    env.reset()
    with pytest.raises(ValueError, match=match):
        env.step(actions)
    env.step({"agent_0": np.int64(1), "agent_1": torch.tensor(2)})  # numpy / torch integers are fine


def test_invalid_message_actions_raise():
    env = RwareParallelEnv("tiny-2ag", seed=0, msg_bits=1)
    env.reset()
    for bad in (3, [3, 2], [5, 0], [1, 0, 1]):
        with pytest.raises(ValueError, match="bits 0/1"):
            env.step({"agent_0": bad, "agent_1": [0, 0]})
    env.step({"agent_0": [1, 1], "agent_1": np.array([4, 0])})


@pytest.mark.parametrize("observation_type, extra", [
    ("flattened", {}), ("image", {}), ("image_dict", {}), ("dict", {}),
    ("flattened", {"msg_bits": 2}), ("dict", {"msg_bits": 1, "normalised_coordinates": True}),
])
def test_observations_equal_the_torchrl_env(observation_type, extra):
    adapter = RwareParallelEnv("tiny-2ag", seed=5, observation_type=observation_type, **extra)
    reference = RwareEnv("tiny-2ag", num_envs=1, seed=5, observation_type=observation_type, **extra)
    observations, _ = adapter.reset()
    expected = reference.reset()
    generator = torch.Generator().manual_seed(0)
    for _ in range(25):
        for index, agent in enumerate(adapter.possible_agents):
            theirs = expected["agents", "observation"][0, index]
            theirs = theirs.to_dict() if hasattr(theirs, "to_dict") else theirs
            assert_same_observation(observations[agent], _numpy_tree(theirs))
        np.testing.assert_array_equal(adapter.state(), expected["state"][0].numpy())
        high = [5] + [2] * extra.get("msg_bits", 0)
        action = torch.stack([torch.randint(0, h, (1, 2), generator=generator) for h in high], -1)
        action = action if extra.get("msg_bits") else action[..., 0]
        step = reference.step(TensorDict({"agents": TensorDict({"action": action}, batch_size=(1, 2))},
                                         batch_size=(1,)))["next"]
        observations, rewards, *_ = adapter.step({agent: action[0, i].numpy()
                                                  for i, agent in enumerate(adapter.possible_agents)})
        assert list(rewards.values()) == step["agents", "reward"][0, :, 0].tolist()
        expected = step


def _numpy_tree(tree):
    if isinstance(tree, dict):
        return {key: _numpy_tree(value) for key, value in tree.items()}
    return tree.numpy()


def test_state_and_render():
    env = RwareParallelEnv("tiny-2ag", seed=0, render_mode="rgb_array")
    env.reset()
    state = env.state()
    assert state.dtype == np.uint8 and state.shape == (6, 11, 10)
    assert env.state_space.contains(state)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (11 * 24 + 1, 10 * 24 + 1, 3)
    np.testing.assert_array_equal(frame, env.torchrl_env.render(0))
    env.step({"agent_0": 1, "agent_1": 1})
    np.testing.assert_array_equal(env.render(), env.torchrl_env.render(0))
    quiet = RwareParallelEnv("tiny-2ag", seed=0)
    quiet.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert quiet.render() is None
    with pytest.raises(NotImplementedError, match="include_state"):
        RwareParallelEnv("tiny-2ag", include_state=False).state()


def test_constructor_checks():
    with pytest.raises(ValueError, match="render_mode"):
        RwareParallelEnv("tiny-2ag", render_mode="human")
    with pytest.raises(ValueError, match="num_envs=1"):
        RwareParallelEnv("tiny-2ag", num_envs=4)
    env = RwareParallelEnv("tiny-2ag", n_agents=4)
    assert env.possible_agents == [f"agent_{i}" for i in range(4)]
    assert env.metadata == {"render_modes": ["rgb_array"], "name": "rware_v2", "is_parallelizable": True}


@pytest.mark.parametrize("deliverer", [0, 1])
def test_rewards_are_per_agent(deliverer):
    env = RwareParallelEnv("tiny-2ag", seed=0)  # individual rewards
    env.reset()
    state = env.torchrl_env.get_state()
    shelf = int(state["request_queue"][0, 0])
    goal_x, goal_y = env.torchrl_env.layout.goals[0]
    above_goal = torch.tensor([goal_x, goal_y - 1])
    idle = 1 - deliverer
    state["agent_pos"][0, deliverer] = above_goal
    state["agent_pos"][0, idle] = torch.tensor([0, 0])
    state["agent_dir"][0, deliverer] = 1  # DOWN, towards the goal
    state["agent_carrying"][0] = torch.tensor([shelf if i == deliverer else -1 for i in range(2)])
    state["shelf_pos"][0, shelf] = above_goal
    env.torchrl_env.set_state(state)
    actions = {f"agent_{deliverer}": 1, f"agent_{idle}": 0}  # FORWARD onto the goal / NOOP
    _, rewards, *_ = env.step(actions)
    assert rewards == {f"agent_{deliverer}": 1.0, f"agent_{idle}": 0.0}
