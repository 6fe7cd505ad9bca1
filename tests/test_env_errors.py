"""Bad input gets a ValueError that names the parameter and the valid choices."""

import gymnasium as gym
import pytest
import rware  # noqa: F401  (registers the reference's task ids with gymnasium)
import rware.warehouse as rw
import torch
from tensordict import TensorDict

from warehouse_marl.envs import RwareEnv, make_config, task_parameters
from warehouse_marl.envs.rware.types import ObservationType, RewardType


def step_with(env, actions):
    return env.step(TensorDict({"agents": {"action": actions}}, batch_size=[env.num_envs]))


@pytest.mark.parametrize("task, suggestion", [("tiny-2agg", "tiny-2ag"), ("smal-4ag", "small-4ag"),
                                              ("medium-6ag-hrad", "medium-6ag-hard")])
def test_unknown_task_suggests_the_closest(task, suggestion):
    with pytest.raises(ValueError, match=f"Unknown task '{task}'.*Did you mean.*'{suggestion}'"):
        RwareEnv(task)


def test_unknown_task_without_close_match_lists_the_grammar():
    with pytest.raises(ValueError, match="Valid forms"):
        RwareEnv("cartpole")


def test_even_shelf_columns():
    with pytest.raises(ValueError, match="shelf_columns must be odd.*got 4"):
        RwareEnv(None, shelf_columns=4)


def test_queue_larger_than_the_shelves():
    with pytest.raises(ValueError, match="request_queue_size=40.*number of shelves \\(32\\).*0..31"):
        RwareEnv("tiny-2ag", request_queue_size=40)
    with pytest.raises(ValueError, match="request_queue_size=32"):
        RwareEnv("tiny-2ag", request_queue_size=32)


def test_more_agents_than_cells():
    with pytest.raises(ValueError, match="n_agents=111 is more than the 110 cells.*1..110"):
        RwareEnv("tiny-2ag", n_agents=111)


@pytest.mark.parametrize("layout, message", [
    ("x.x\n..\n.g.", "rectangular: row 1 has 2 cells"),
    ("x.x\n.?.\n.g.", "unknown character '\\?' at row 1, column 1.*'x' \\(shelf\\)"),
    ("x.x\n...\n...", "no goal"),
    ("   \n  ", "empty"),
])
def test_malformed_layouts(layout, message):
    with pytest.raises(ValueError, match=message):
        RwareEnv(None, layout=layout, n_agents=1, request_queue_size=1)


def test_mistyped_parameter_lists_the_valid_ones():
    with pytest.raises(ValueError, match=r"Unknown environment parameter\(s\) \['n_agent'\].*'n_agents'"):
        RwareEnv("tiny-2ag", n_agent=3)


@pytest.mark.parametrize("name, value, message", [
    ("reward_type", "shared", "Invalid reward_type='shared'; valid choices: \\['global', 'individual', 'two_stage'\\]"),
    ("observation_type", "pixels", "Invalid observation_type='pixels'; valid choices"),
    ("image_observation_layers", ["shelves", "walls"], "Invalid image_observation_layers='walls'"),
    ("sensor_range", -1, "sensor_range must be >= 0"),
    ("n_agents", 2.5, "n_agents must be an integer"),
    ("max_steps", "500", "max_steps must be an integer"),
    ("normalised_coordinates", 1, "normalised_coordinates must be True or False"),
])
def test_invalid_values(name, value, message):
    with pytest.raises(ValueError, match=message):
        RwareEnv("tiny-2ag", **{name: value})


def test_num_envs_must_be_positive():
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        RwareEnv("tiny-2ag", num_envs=0)


@pytest.mark.parametrize("actions, message", [
    (torch.full((2, 2), 5), "out of range: got values \\[5, 5"),
    (torch.full((2, 2), -1), "out of range"),
    (torch.zeros(2, 3, dtype=torch.long), "must have shape \\[2, 2\\]"),
    (torch.zeros(2, 2, 5, dtype=torch.long), "one-hot actions are not accepted"),
    (torch.zeros(2, 2), "must hold integers .* got dtype torch.float32"),
    (torch.zeros(2, 2, dtype=torch.bool), "must hold integers"),
])
def test_bad_actions(actions, message):
    env = RwareEnv("tiny-2ag", num_envs=2, seed=0)
    env.reset()
    before = env.get_state()
    with pytest.raises(ValueError, match=message):
        step_with(env, actions)
    assert (env.get_state() == before).all(), "a rejected action must not change the state"


def test_message_bits_out_of_range():
    env = RwareEnv("tiny-2ag", num_envs=1, seed=0, msg_bits=2)
    env.reset()
    with pytest.raises(ValueError, match="message bits 0/1"):
        step_with(env, torch.tensor([[[1, 0, 2], [0, 0, 0]]]))


def test_missing_action():
    env = RwareEnv("tiny-2ag", num_envs=1, seed=0)
    env.reset()
    with pytest.raises(ValueError, match="must be a tensor"):
        env.step(TensorDict({}, batch_size=[1]))


def test_set_state_rejects_inconsistent_states():
    env = RwareEnv("tiny-2ag", num_envs=2, seed=0)
    env.reset()
    good = env.get_state()
    clash = good.clone()
    clash["agent_pos"][1, 1] = clash["agent_pos"][1, 0]
    with pytest.raises(ValueError, match="two agents share a cell \\(first in environment 1\\)"):
        env.set_state(clash)
    stray = good.clone()
    stray["agent_carrying"][0, 0] = 5
    with pytest.raises(ValueError, match="carried shelf is not at its carrier's position"):
        env.set_state(stray)
    outside = good.clone()
    outside["agent_pos"][0, 0] = torch.tensor([10, 0])
    with pytest.raises(ValueError, match="outside the 10x11 map"):
        env.set_state(outside)
    with pytest.raises(ValueError, match="missing field\\(s\\) \\['shelf_pos'\\]"):
        env.set_state(good.exclude("shelf_pos"))
    with pytest.raises(ValueError, match="unknown field\\(s\\) \\['agent_speed'\\]"):
        env.set_state(good.clone().set("agent_speed", torch.zeros(2)))
    assert (env.get_state() == good).all(), "a rejected state must leave the env untouched"


def test_reference_enums_are_accepted():
    config = make_config("tiny-2ag", reward_type=rw.RewardType.GLOBAL, observation_type=rw.ObservationType.IMAGE,
                         image_observation_layers=[rw.ImageLayer.SHELVES, "goals"])
    assert config.reward_type is RewardType.GLOBAL and config.observation_type is ObservationType.IMAGE


def test_every_registered_reference_task_parses_to_its_parameters():
    ids = [i for i in gym.registry if i.startswith("rware-") and i.endswith("-v2")]
    assert len(ids) == 4 * 3 * 19
    for task_id in ids:
        expected = gym.registry[task_id].kwargs
        ours = task_parameters(task_id)
        for key, value in expected.items():
            value = value.name if hasattr(value, "name") else value
            mine = ours[key].name if hasattr(ours[key], "name") else ours[key]
            assert mine == value, (task_id, key)


@pytest.mark.parametrize("task, expected", [
    ("tiny-2ag", dict(shelf_rows=1, shelf_columns=3, n_agents=2, request_queue_size=2)),
    ("rware-small-4ag-hard-v1", dict(shelf_rows=2, shelf_columns=3, n_agents=4, request_queue_size=2)),
    ("medium-6ag-easy", dict(shelf_rows=2, shelf_columns=5, n_agents=6, request_queue_size=12)),
    ("large-64ag", dict(shelf_rows=3, shelf_columns=5, n_agents=64, request_queue_size=64)),
    ("rware-img-Nd-tiny-2ag-v2", dict(observation_type=ObservationType.IMAGE, image_observation_directional=False)),
    ("rware-imgdict-small-4ag-v2", dict(observation_type=ObservationType.IMAGE_DICT)),
    ("rware-3s-tiny-5h-2ag-hard-v2", dict(sensor_range=3, column_height=5, request_queue_size=1)),
    ("rware-2x3-8h-4ag-3req-twostage-v2", dict(shelf_rows=2, shelf_columns=3, n_agents=4, request_queue_size=3,
                                               reward_type=RewardType.TWO_STAGE)),
])
def test_task_id_grammar(task, expected):
    params = task_parameters(task)
    for key, value in expected.items():
        assert params[key] == value, key
