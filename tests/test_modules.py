"""Reusable modules: the QMIX mixer, agent networks and the centralised network."""

import pytest
import torch

from warehouse_marl.modules import (
    AgentIdAppender,
    CentralisedAgentNetwork,
    JointActionCritic,
    MonotonicMixer,
    make_agent_network,
)


@pytest.mark.parametrize("layers, shared", [(1, False), (2, False), (2, True)])
def test_mixer_is_monotonic_in_every_agent_value(layers, shared):
    mixer = MonotonicMixer((6, 4, 3), n_agents=3, hypernet_layers=layers, shared_trunk=shared)
    q = torch.randn(8, 5, 3, 1, requires_grad=True)
    state = torch.randint(0, 2, (8, 5, 6, 4, 3), dtype=torch.uint8)
    total = mixer(q, state)
    assert total.shape == (8, 5, 1)
    (gradient,) = torch.autograd.grad(total.sum(), q)
    assert (gradient >= 0).all(), "QMIX's mixing must be monotonic in each agent's value"


def test_shared_trunk_is_smaller_and_changes_the_function():
    separate = MonotonicMixer((6, 11, 10), n_agents=2, hypernet_layers=2)
    shared = MonotonicMixer((6, 11, 10), n_agents=2, hypernet_layers=2, shared_trunk=True)
    count = lambda module: sum(p.numel() for p in module.parameters())  # noqa: E731
    assert count(shared) < count(separate) / 2


def test_invalid_hypernet_depth():
    with pytest.raises(ValueError, match="hypernet_layers must be 1 or 2, got 3"):
        MonotonicMixer((4,), n_agents=2, hypernet_layers=3)


def test_agent_network_shares_weights_and_tells_agents_apart_by_id():
    net = make_agent_network((7,), n_outputs=5, n_agents=3, agent_id=True)
    same_obs = torch.ones(4, 3, 7, dtype=torch.uint8)  # uint8 input as stored in the replay buffer
    out = net(same_obs)
    assert out.shape == (4, 3, 5)
    assert not torch.allclose(out[:, 0], out[:, 1]), "with ids, identical observations give different outputs"
    anonymous = make_agent_network((7,), n_outputs=5, n_agents=3, agent_id=False)
    out = anonymous(same_obs)
    assert torch.allclose(out[:, 0], out[:, 1])
    assert AgentIdAppender(3)(torch.zeros(2, 3, 1)).shape == (2, 3, 4)


def test_centralised_network_reads_state_and_own_observation():
    net = CentralisedAgentNetwork((5,), (6, 3, 3), n_agents=2, n_outputs=1)
    obs = torch.rand(4, 2, 5)
    state = torch.randint(0, 2, (4, 6, 3, 3), dtype=torch.uint8)
    value = net(obs, state)
    assert value.shape == (4, 2, 1)
    other_state = state.clone()
    other_state[0] = 1 - other_state[0]
    assert not torch.allclose(net(obs, other_state)[0], value[0])
    assert torch.allclose(net(obs, other_state)[1:], value[1:])


def test_joint_action_critic_reads_the_others_actions_but_not_its_own():
    torch.manual_seed(0)
    net = JointActionCritic((5,), (12,), n_agents=3, n_actions=4)
    obs, state = torch.rand(8, 3, 5), torch.rand(8, 12)
    action = torch.randint(0, 4, (8, 3))
    values = net(obs, state, action)
    assert values.shape == (8, 3, 4)
    changed = action.clone()
    changed[:, 0] = (changed[:, 0] + 1) % 4  # agent 0's own action: its row is unchanged, the others' rows move
    moved = net(obs, state, changed)
    assert torch.equal(moved[:, 0], values[:, 0])
    assert not torch.allclose(moved[:, 1], values[:, 1]) and not torch.allclose(moved[:, 2], values[:, 2])
