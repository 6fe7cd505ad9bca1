"""Arithmetic of the losses and schedules on tiny cases computed by hand.

Every expected number below is a literal worked out on paper (the working is in the comments),
never the output of the code under test. Networks are shrunk until their outputs are known:

* MLP Q network (``hidden=[1]``, no agent id, scalar observation x >= 0): the hidden unit is
  ReLU(1 * x + 0) = x, so action values are ``W x + b`` for the output layer's W, b.
* GRU Q network (``hidden_size=2``, no agent id, one-hot observations A = [1, 0], B = [0, 1]):
  the encoder is ``atanh(0.5) * I``, the GRU's update gate is closed (bias -200: sigmoid = 0
  exactly) and its candidate is ``tanh(encoder)``, so the hidden state after any step is
  ``0.5 * observation`` whatever came before; action values are ``W h + b``.
* PPO critic (``critic_hidden=[1]``): V(x) = ReLU(x) = x.

gamma = 0.5 and lambda = 0.5 (or gamma = 1) keep every number exact in binary.
"""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_module
from tensordict import TensorDict

from warehouse_marl.algorithms import EnvInfo, build_algorithm
from warehouse_marl.algorithms.value_decomposition import FrameEGreedy, epsilon_at
from warehouse_marl.training import Trainer, register_schemas, to_settings
from warehouse_marl.training.config import (
    ModelSettings,
    PPOSettings,
    SACSettings,
    ValueDecompositionSettings,
)
from warehouse_marl.training.learner import Learner

register_schemas()


def _set(params, values: dict[tuple[str, ...], list]) -> None:
    """Write ``values`` into the entries of ``params`` whose key ends with the given path."""
    keys = list(params.keys(include_nested=True, leaves_only=True))
    for suffix, value in values.items():
        matches = [key for key in keys if tuple(key[-len(suffix):]) == suffix]
        assert len(matches) == 1, f"{suffix} matches {matches}"
        params.get(matches[0]).data.copy_(torch.tensor(value, dtype=torch.float32))


# ---------------------------------------------------------------------------------------------
# 1. TD(0) targets of the value-decomposition loss (MLP), terminated vs truncated, double Q or not
# ---------------------------------------------------------------------------------------------
# Online Q(x) = [1, x, 2.5]; target Q(x) = [5, 1, 2x]. Next observations: agent 0 x=2, agent 1 x=3.
#   agent 0: online [1, 2, 2.5] -> argmax 2; target [5, 1, 4]: double-Q value 4, max 5
#   agent 1: online [1, 3, 2.5] -> argmax 1; target [5, 1, 6]: double-Q value 1, max 6
ONLINE = {("0", "weight"): [[1.0]], ("0", "bias"): [0.0], ("2", "weight"): [[0.0], [1.0], [0.0]],
          ("2", "bias"): [1.0, 0.0, 2.5]}
TARGET = {("0", "weight"): [[1.0]], ("0", "bias"): [0.0], ("2", "weight"): [[0.0], [0.0], [2.0]],
          ("2", "bias"): [5.0, 1.0, 0.0]}


def _mlp_loss(algo: str, double_q: bool, action_mask: bool = False, gamma: float = 0.5):
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=None, action_mask=action_mask)
    parts = build_algorithm(algo, info, ValueDecompositionSettings(name=algo, double_q=double_q, gamma=gamma),
                            ModelSettings(hidden=[1], agent_id=False))
    _set(parts.loss.local_value_network_params, ONLINE)
    _set(parts.loss.target_local_value_network_params, TARGET)
    return parts


def _transitions(agent_rewards, done, terminated, next_mask=None) -> TensorDict:
    """``len(done)`` transitions of 2 agents whose next observations are x = 2 (agent 0), 3 (agent 1)."""
    n = len(done)
    done, terminated = torch.tensor(done).view(n, 1), torch.tensor(terminated).view(n, 1)
    next_agents = {"observation": torch.tensor([[[2.0], [3.0]]]).expand(n, 2, 1).clone(),
                   "reward": torch.tensor(agent_rewards).view(n, 2, 1)}
    agents = {"observation": torch.ones(n, 2, 1), "action": torch.zeros(n, 2, dtype=torch.long)}
    if next_mask is not None:
        next_agents["action_mask"] = torch.tensor(next_mask)
        agents["action_mask"] = torch.ones(n, 2, 3, dtype=torch.bool)
    return TensorDict({"agents": agents, "next": {"agents": next_agents, "done": done, "terminated": terminated,
                                                  "truncated": done & ~terminated}}, batch_size=[n])


# A continuing, a truncated and a terminated transition; team rewards 1, 2, 1.
REWARDS = [[1.0, 0.0], [2.0, 0.0], [0.0, 1.0]]
DONE, TERMINATED = [False, True, True], [False, False, True]


@pytest.mark.parametrize(("double_q", "expected"), [
    # VDN next value: double 4 + 1 = 5, max 5 + 6 = 11. Targets r + 0.5 * (1 - terminated) * V:
    (True, [1 + 0.5 * 5, 2 + 0.5 * 5, 1.0]),  # = [3.5, 4.5, 1]
    (False, [1 + 0.5 * 11, 2 + 0.5 * 11, 1.0]),  # = [6.5, 7.5, 1]
])
def test_vdn_td0_targets_bootstrap_at_truncation_not_at_termination(double_q, expected):
    parts = _mlp_loss("vdn", double_q)
    batch = parts.prepare(_transitions(REWARDS, DONE, TERMINATED))
    targets = parts.loss.targets(batch)
    assert targets.shape == (3, 1)
    torch.testing.assert_close(targets.squeeze(-1), torch.tensor(expected))


@pytest.mark.parametrize(("double_q", "expected"), [
    # per agent: agent 0 next value 4 (double) / 5 (max), agent 1 1 / 6; own reward, own copy of done
    (True, [[1 + 0.5 * 4, 0 + 0.5 * 1], [2 + 0.5 * 4, 0 + 0.5 * 1], [0.0, 1.0]]),  # [[3, .5], [4, .5], [0, 1]]
    (False, [[1 + 0.5 * 5, 0 + 0.5 * 6], [2 + 0.5 * 5, 0 + 0.5 * 6], [0.0, 1.0]]),  # [[3.5, 3], [4.5, 3], [0, 1]]
])
def test_iql_td0_targets_bootstrap_at_truncation_not_at_termination(double_q, expected):
    parts = _mlp_loss("iql", double_q)
    batch = parts.prepare(_transitions(REWARDS, DONE, TERMINATED))
    targets = parts.loss.targets(batch)
    assert targets.shape == (3, 2, 1)
    torch.testing.assert_close(targets.squeeze(-1), torch.tensor(expected))


def test_the_loss_regresses_onto_the_targets():
    # VDN, double Q, action 0 everywhere: online Q(1) = [1, 1, 2.5] -> prediction 1 + 1 = 2 per
    # transition; targets [3.5, 4.5, 1]: mean squared error ((1.5)^2 + (2.5)^2 + 1^2) / 3 = 9.5 / 3
    parts = _mlp_loss("vdn", double_q=True)
    batch = parts.prepare(_transitions(REWARDS, DONE, TERMINATED))
    torch.testing.assert_close(parts.loss(batch)["loss"], torch.tensor(9.5 / 3))


# ---------------------------------------------------------------------------------------------
# 3a. The greedy next action respects the action mask (MLP; double Q and QMixerLoss's own target)
# ---------------------------------------------------------------------------------------------
# gamma = 1, reward 0, not done: each IQL target is the agent's next value.
# Mask 1: agent 0 may take {0, 1}, agent 1 {0, 2}. Mask 2: agent 0 {1, 2}, agent 1 {0, 1}.
MASKS = [[[True, True, False], [True, False, True]], [[False, True, True], [True, True, False]]]


@pytest.mark.parametrize(("double_q", "expected"), [
    # double: mask 1: agent 0 online [1, 2] -> 1 -> target 1; agent 1 online [1, ., 2.5] -> 2 -> 6
    #         mask 2: agent 0 online [., 2, 2.5] -> 2 -> 4;    agent 1 online [1, 3] -> 1 -> 1
    (True, [[1.0, 6.0], [4.0, 1.0]]),  # (unmasked: [4, 1] for both)
    # max:    mask 1: agent 0 max(5, 1) = 5; agent 1 max(5, 6) = 6
    #         mask 2: agent 0 max(1, 4) = 4; agent 1 max(5, 1) = 5
    (False, [[5.0, 6.0], [4.0, 5.0]]),  # (unmasked: [5, 6] for both)
])
def test_mlp_greedy_next_action_respects_the_action_mask(double_q, expected):
    parts = _mlp_loss("iql", double_q, action_mask=True, gamma=1.0)
    batch = parts.prepare(_transitions([[0.0, 0.0]] * 2, [False] * 2, [False] * 2, next_mask=MASKS))
    torch.testing.assert_close(parts.loss.targets(batch).squeeze(-1), torch.tensor(expected))


# ---------------------------------------------------------------------------------------------
# 2. Recurrent path: TD(0) and TD(lambda) over a sequence with a truncation and a termination
# ---------------------------------------------------------------------------------------------
A, B = [1.0, 0.0], [0.0, 1.0]
C = math.atanh(0.5)  # the encoder scale that makes the hidden state 0.5 * observation
MEMORYLESS_GRU = {
    ("encoder", "1", "weight"): [[C, 0.0], [0.0, C]], ("encoder", "1", "bias"): [0.0, 0.0],
    # rows: reset gate, update gate, candidate (PyTorch's order); only the candidate reads the input
    ("gru", "weight_ih_l0"): [[0.0, 0.0]] * 4 + [[1.0, 0.0], [0.0, 1.0]],
    ("gru", "weight_hh_l0"): [[0.0, 0.0]] * 6,
    ("gru", "bias_ih_l0"): [0.0, 0.0, -200.0, -200.0, 0.0, 0.0],
    ("gru", "bias_hh_l0"): [0.0] * 6,
}
# h(A) = [0.5, 0], h(B) = [0, 0.5]; Q = W h:
#   online Q(A) = [1, 0, 0.5], Q(B) = [0, 3, 2];  target Q(A) = [2, 1, 0], Q(B) = [4, 1, 3]
#   double-Q value: A -> online argmax 0 -> 2; B -> online argmax 1 -> 1.  max: A -> 2, B -> 4.
RNN_ONLINE = {**MEMORYLESS_GRU, ("head", "weight"): [[2.0, 0.0], [0.0, 6.0], [1.0, 4.0]],
              ("head", "bias"): [0.0, 0.0, 0.0]}
RNN_TARGET = {**MEMORYLESS_GRU, ("head", "weight"): [[4.0, 8.0], [2.0, 2.0], [0.0, 6.0]],
              ("head", "bias"): [0.0, 0.0, 0.0]}


def _recurrent_loss(double_q: bool, td_lambda: float = 0.0, action_mask: bool = False, gamma: float = 0.5):
    info = EnvInfo(n_agents=1, n_actions=3, obs_shape=(2,), state_shape=None, action_mask=action_mask)
    algo = ValueDecompositionSettings(name="vdn", double_q=double_q, td_lambda=td_lambda, gamma=gamma, seq_len=5)
    parts = build_algorithm("vdn", info, algo, ModelSettings(name="gru", hidden_size=2, agent_id=False))
    _set(parts.loss.local_value_network_params, RNN_ONLINE)
    _set(parts.loss.target_local_value_network_params, RNN_TARGET)
    return parts


def _sequence(obs, next_obs, rewards, done, terminated, is_init, next_mask=None) -> TensorDict:
    """One ``[1, L]`` sequence of one agent; rewards are the agent's (VDN's team reward is their sum)."""
    length = len(obs)

    def flags(values):
        return torch.tensor(values).view(1, length, 1)

    agents = {"observation": torch.tensor(obs).view(1, length, 1, 2),
              "action": torch.zeros(1, length, 1, dtype=torch.long)}
    next_agents = {"observation": torch.tensor(next_obs).view(1, length, 1, 2),
                   "reward": torch.tensor(rewards).view(1, length, 1, 1)}
    if next_mask is not None:
        next_agents["action_mask"] = torch.tensor(next_mask).view(1, length, 1, 3)
    return TensorDict({
        "agents": agents, "is_init": flags(is_init), "rnn_hidden": torch.zeros(1, length, 1, 2),
        "next": {"agents": next_agents, "done": flags(done), "terminated": flags(terminated),
                 "truncated": flags(done) & ~flags(terminated)},
    }, batch_size=[1, length])


# t: obs -> next obs, reward, flags
# 0: A -> B, 1            (episode start)
# 1: B -> B, 0  truncated (the episode's last observation is B; step 2 is a new episode's first, A)
# 2: A -> A, 0            (episode start)
# 3: A -> B, 4  terminated
# 4: A -> B, 1            (episode start; the window's last step)
SEQUENCE = dict(obs=[A, B, A, A, A], next_obs=[B, B, A, B, B], rewards=[1.0, 0.0, 0.0, 4.0, 1.0],
                done=[False, True, False, True, False], terminated=[False, False, False, True, False],
                is_init=[True, False, True, False, True])


@pytest.mark.parametrize(("double_q", "td_lambda", "expected"), [
    # TD(0) r + 0.5 * (1 - terminated) * V(next); double V(A) = 2, V(B) = 1
    (True, 0.0, [1 + 0.5 * 1, 0 + 0.5 * 1, 0 + 0.5 * 2, 4.0, 1 + 0.5 * 1]),  # [1.5, 0.5, 1, 4, 1.5]
    # max V(A) = 2, V(B) = 4
    (False, 0.0, [1 + 0.5 * 4, 0 + 0.5 * 4, 0 + 0.5 * 2, 4.0, 1 + 0.5 * 4]),  # [3, 2, 1, 4, 3]
    # TD(lambda=0.5): G_t = r_t + 0.5 * ((1 - 0.5) V(next_t) + 0.5 G_{t+1}) while the episode goes
    # on; G = r + 0.5 V(next) at a truncation and at the window's end; G = r at a termination.
    #   double: G4 = 1.5; G3 = 4; G2 = 0.5 * (0.5 * 2 + 0.5 * 4) = 1.5; G1 = 0.5 * 1 = 0.5;
    #           G0 = 1 + 0.5 * (0.5 * 1 + 0.5 * 0.5) = 1.375
    (True, 0.5, [1.375, 0.5, 1.5, 4.0, 1.5]),
    #   max:    G4 = 3; G3 = 4; G2 = 0.5 * (0.5 * 2 + 0.5 * 4) = 1.5; G1 = 0.5 * 4 = 2;
    #           G0 = 1 + 0.5 * (0.5 * 4 + 0.5 * 2) = 2.5
    (False, 0.5, [2.5, 2.0, 1.5, 4.0, 3.0]),
])
def test_recurrent_targets_over_a_truncation_and_a_termination(double_q, td_lambda, expected):
    parts = _recurrent_loss(double_q, td_lambda)
    batch = parts.prepare(_sequence(**SEQUENCE))
    targets = parts.loss.targets(batch)
    assert targets.shape == (1, 5, 1)
    torch.testing.assert_close(targets.view(-1), torch.tensor(expected))
    parts.loss.reuse_next_hidden = False  # every next observation through one more GRU step: same targets
    torch.testing.assert_close(parts.loss.targets(batch).view(-1), torch.tensor(expected))


@pytest.mark.parametrize(("double_q", "expected"), [
    # gamma = 1, reward 0: targets are the next values, both at B (online [0, 3, 2], target [4, 1, 3]).
    # step 0 may take {0, 2}: double -> online argmax 2 -> target 3 (unmasked: 1)
    # step 1 may take {1, 2}: double -> online argmax 1 -> target 1 (unmasked: 1)
    (True, [3.0, 1.0]),
    # step 0 {0, 2}: max(4, 3) = 4 (unmasked: 4); step 1 {1, 2}: max(1, 3) = 3 (unmasked: 4)
    (False, [4.0, 3.0]),
])
def test_recurrent_greedy_next_action_respects_the_action_mask(double_q, expected):
    parts = _recurrent_loss(double_q, action_mask=True, gamma=1.0)
    batch = parts.prepare(_sequence(obs=[A, B], next_obs=[B, B], rewards=[0.0, 0.0], done=[False, False],
                                    terminated=[False, False], is_init=[True, False],
                                    next_mask=[[True, False, True], [False, True, True]]))
    torch.testing.assert_close(parts.loss.targets(batch).view(-1), torch.tensor(expected))


# ---------------------------------------------------------------------------------------------
# 4. IPPO's GAE (TorchRL's MultiAgentGAE) at a truncation and a termination
# ---------------------------------------------------------------------------------------------
def test_ippo_gae_bootstraps_at_truncation_not_at_termination():
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=None)
    parts = build_algorithm("ippo", info, PPOSettings(name="ippo", gamma=0.5, gae_lambda=0.5),
                            ModelSettings(hidden=[1], critic_hidden=[1], agent_id=False))
    loss = parts.loss
    _set(loss.critic_network_params, {("0", "weight"): [[1.0]], ("0", "bias"): [0.0], ("2", "weight"): [[1.0]],
                                      ("2", "bias"): [0.0]})  # V(x) = x
    # One env, 3 steps; agent 0's values and rewards, agent 1's twice as large.
    # t  V(s)  V(next)  r   flags
    # 0  1     2        1
    # 1  2     4        1   truncated (the next step starts a new episode at V = 3)
    # 2  3     8        2   terminated
    obs = torch.tensor([1.0, 2.0, 3.0]).view(1, 3, 1, 1) * torch.tensor([1.0, 2.0]).view(1, 1, 2, 1)
    next_obs = torch.tensor([2.0, 4.0, 8.0]).view(1, 3, 1, 1) * torch.tensor([1.0, 2.0]).view(1, 1, 2, 1)
    reward = torch.tensor([1.0, 1.0, 2.0]).view(1, 3, 1, 1) * torch.tensor([1.0, 2.0]).view(1, 1, 2, 1)
    done = torch.tensor([False, True, True]).view(1, 3, 1)
    terminated = torch.tensor([False, False, True]).view(1, 3, 1)
    batch = TensorDict({"agents": {"observation": obs},
                        "next": {"agents": {"observation": next_obs, "reward": reward}, "done": done,
                                 "terminated": terminated, "truncated": done & ~terminated}}, batch_size=[1, 3])
    batch = parts.prepare(batch)
    with torch.no_grad():
        loss.value_estimator(batch, params=loss.critic_network_params,
                             target_params=loss.target_critic_network_params)
    # delta_t = r + 0.5 * (1 - terminated) * V(next) - V(s); A_t = delta_t + 0.25 * (1 - done) * A_{t+1}
    # agent 0: delta2 = 2 - 3 = -1; delta1 = 1 + 0.5 * 4 - 2 = 1; delta0 = 1 + 0.5 * 2 - 1 = 1
    #          A = [1 + 0.25 * 1, 1, -1] = [1.25, 1, -1]; value targets A + V = [2.25, 3, 2]
    # agent 1: everything doubled: A = [2.5, 2, -2], value targets [4.5, 6, 4]
    advantage = batch.get(loss.tensor_keys.advantage).squeeze(-1)[0]  # [T, n]
    value_target = batch.get(loss.tensor_keys.value_target).squeeze(-1)[0]
    torch.testing.assert_close(advantage, torch.tensor([[1.25, 2.5], [1.0, 2.0], [-1.0, -2.0]]))
    torch.testing.assert_close(value_target, torch.tensor([[2.25, 4.5], [3.0, 6.0], [2.0, 4.0]]))


def _gae_case(advantage_scaling: str):
    """The GAE case above (V(x) = x, value targets [2.25, 4.5, 3, 6, 2, 4]) with one learning pass."""
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=None)
    algo = PPOSettings(name="ippo", gamma=0.5, gae_lambda=0.5, epochs=1, minibatch_size=3, lr=1e-9,
                       advantage_scaling=advantage_scaling, num_envs=1, frames_per_batch=3)
    parts = build_algorithm("ippo", info, algo, ModelSettings(hidden=[1], critic_hidden=[1], agent_id=False))
    _set(parts.loss.critic_network_params, {("0", "weight"): [[1.0]], ("0", "bias"): [0.0], ("2", "weight"): [[1.0]],
                                            ("2", "bias"): [0.0]})
    obs = torch.tensor([1.0, 2.0, 3.0]).view(1, 3, 1, 1) * torch.tensor([1.0, 2.0]).view(1, 1, 2, 1)
    done = torch.tensor([False, True, True]).view(1, 3, 1)
    terminated = torch.tensor([False, False, True]).view(1, 3, 1)
    batch = TensorDict({"agents": {"observation": obs, "action": torch.zeros(1, 3, 2, dtype=torch.long)},
                        "next": {"agents": {"observation": obs * torch.tensor([2.0, 2.0, 8 / 3]).view(1, 3, 1, 1),
                                            "reward": obs * torch.tensor([1.0, 0.5, 2 / 3]).view(1, 3, 1, 1)},
                                 "done": done, "terminated": terminated, "truncated": done & ~terminated}},
                       batch_size=[1, 3])
    with torch.no_grad():  # the collector records the behaviour policy's log-probabilities
        parts.collection_policy(batch)
    learner = Learner(parts, algo, compact=None, device=torch.device("cpu"))
    learner.learn(batch)
    return parts.loss


def test_running_advantage_scaling_divides_by_the_std_of_every_value_target_seen():
    loss = _gae_case("running")
    # population std of [2.25, 4.5, 3, 6, 2, 4]: mean 3.625, variance 11.46875 / 6
    assert float(loss.advantage_norm.count) == 6 and float(loss.advantage_norm.mean) == pytest.approx(3.625)
    assert float(loss.advantage_norm.scale()) == pytest.approx(math.sqrt(11.46875 / 6), rel=1e-5)
    assert not loss.normalize_advantage  # the minibatch standardisation is off


def test_percentile_advantage_scaling_never_amplifies():
    loss = _gae_case("percentile")
    # EMA (rate 0.01) from 0 towards the 5 % / 95 % quantiles (2.0625, 5.625): a range of 0.0356, floored at 1
    assert float(loss.advantage_norm.high - loss.advantage_norm.low) == pytest.approx(0.01 * (5.625 - 2.0625), rel=1e-4)
    assert float(loss.advantage_norm.scale()) == 1.0


@pytest.mark.parametrize("scaling", ["minibatch", "batch", "none"])
def test_minibatch_batch_and_no_advantage_scaling_keep_no_running_statistics(scaling):
    loss = _gae_case(scaling)
    assert loss.advantage_norm is None and loss.normalize_advantage == (scaling == "minibatch")


@pytest.mark.parametrize("rewarded", [True, False])
def test_batch_advantage_scaling_standardises_only_a_batch_with_reward(rewarded):
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=None)
    parts = build_algorithm("ippo", info, PPOSettings(name="ippo", advantage_scaling="batch"),
                            ModelSettings(hidden=[1], critic_hidden=[1], agent_id=False))
    advantage = torch.tensor([1.25, 2.5, 1.0, 2.0, -1.0, -2.0]).view(1, 3, 2, 1)
    reward = torch.zeros(1, 3, 2, 1)
    reward[0, 2, 1] = 2.0 if rewarded else 0.0
    batch = TensorDict({"advantage": advantage.clone(), "next": {"agents": {"reward": reward}}}, batch_size=[1, 3])
    parts.after_advantages(batch)
    # mean 0.625; sample std sqrt(sum((a - 0.625)^2) / 5) = sqrt(15.46875 / 5)
    expected = (advantage - 0.625) / math.sqrt(15.46875 / 5) if rewarded else advantage
    torch.testing.assert_close(batch["advantage"], expected)


def test_an_unknown_advantage_scaling_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match=r"algo.advantage_scaling='batches'.*\['batch', 'minibatch', 'none', 'percentile', 'running'\]"):
        PPOSettings(advantage_scaling="batches")


# ---------------------------------------------------------------------------------------------
# 5. ε after N frames
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("frames", "expected"), [
    (0, 1.0), (2_500_000, 0.525), (5_000_000, 0.05), (7_000_000, 0.05),  # 1 - 0.95 * 2.5M / 5M = 0.525
    (1_000_000, 0.81),  # 1 - 0.95 * 0.2
])
def test_epsilon_is_linear_in_the_frame_count(frames, expected):
    assert epsilon_at(frames, 1.0, 0.05, 5_000_000) == pytest.approx(expected, abs=1e-12)


def test_epsilon_module_after_batches_of_frames_ends_the_anneal_on_time():
    module = FrameEGreedy(None, 1.0, 0.05, 5_000_000)
    assert float(module.eps) == 1.0
    for _ in range(3_906):  # 3,906 batches of 640 frames = 2,499,840 frames
        module.step(640)
    # 1 - 0.95 * 2,499,840 / 5,000,000 = 1 - 0.4749696 = 0.5250304 (EGreedyModule.step: 0.5530 at 2.5M)
    assert float(module.eps) == pytest.approx(0.5250304, abs=1e-7)
    module.set_frames(5_000_000)
    assert float(module.eps) == pytest.approx(0.05, abs=1e-8)  # (EGreedyModule.step: 0.0939; 0.05 at 5,228,014)
    module.set_frames(4_999_360)  # one 640-frame batch before the end: 0.05 + 0.95 * 640 / 5M
    assert float(module.eps) == pytest.approx(0.0501216, abs=1e-7)


def _trainer(run_dir, total_frames: int, *overrides: str) -> Trainer:
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "algo=qmix", "env=easy_corridor", "logger=none", "train.progress_bar=false", "train.gif=false",
            "train.eval_episodes=2", "algo.num_envs=16", "algo.frames_per_batch=160", "algo.batch_size=64",
            "algo.buffer_size=1000", "algo.eps_anneal_frames=1000", f"train.total_frames={total_frames}",
            "train.log_interval=160", "train.eval_interval=100000", "train.checkpoint_interval=100000",
            f"run_dir={run_dir}", *overrides])
    return Trainer(to_settings(cfg))


def test_epsilon_follows_the_trainer_frame_count_and_survives_a_resume(tmp_path):
    trainer = _trainer(tmp_path, 480)
    assert float(trainer.parts.exploration.eps) == 1.0  # frame 0
    trainer.run()
    assert trainer.frames == 480
    assert float(trainer.parts.exploration.eps) == pytest.approx(0.544, abs=1e-6)  # 1 - 0.95 * 0.48
    resumed = _trainer(tmp_path, 800, "resume=true")
    assert resumed.frames == 480
    assert float(resumed.parts.exploration.eps) == pytest.approx(0.544, abs=1e-6)
    resumed.run()  # two more batches: 800 frames
    assert float(resumed.parts.exploration.eps) == pytest.approx(0.24, abs=1e-6)  # 1 - 0.95 * 0.8
    # A resume with another schedule: ε is that schedule's at 800 frames, not the checkpoint's 0.24.
    longer = _trainer(tmp_path, 800, "resume=true", "algo.eps_anneal_frames=2000")
    assert float(longer.parts.exploration.eps) == pytest.approx(0.62, abs=1e-6)  # 1 - 0.95 * 0.4
    ended = _trainer(tmp_path, 800, "resume=true", "algo.eps_anneal_frames=500")
    assert float(ended.parts.exploration.eps) == pytest.approx(0.05, abs=1e-6)


def _ppo_trainer(run_dir, total_frames: int, *overrides: str) -> Trainer:
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            "algo=ippo", "env=easy_corridor", "logger=none", "train.progress_bar=false", "train.gif=false",
            "train.eval_episodes=2", "algo.num_envs=16", "algo.frames_per_batch=160", "algo.minibatch_size=80",
            "algo.entropy_coef=0.03", "algo.entropy_coef_end=0.01", "algo.entropy_anneal_frames=640",
            f"train.total_frames={total_frames}", "train.log_interval=160", "train.eval_interval=100000",
            "train.checkpoint_interval=100000", f"run_dir={run_dir}", *overrides])
    return Trainer(to_settings(cfg))


def test_entropy_bonus_anneals_with_the_frame_count_and_survives_a_resume(tmp_path):
    trainer = _ppo_trainer(tmp_path, 320)
    assert float(trainer.parts.loss.entropy_coeff) == pytest.approx(0.03, abs=1e-9)  # frame 0
    trainer.run()  # two batches of 160 frames
    # 0.03 + (0.01 - 0.03) * 320 / 640 = 0.02
    assert float(trainer.parts.loss.entropy_coeff) == pytest.approx(0.02, abs=1e-9)
    assert trainer.parts.extra_metrics() == {"entropy_coef": pytest.approx(0.02, abs=1e-9)}
    resumed = _ppo_trainer(tmp_path, 800, "resume=true")
    assert resumed.frames == 320
    assert float(resumed.parts.loss.entropy_coeff) == pytest.approx(0.02, abs=1e-9)
    resumed.run()  # 800 frames, past the anneal's 640: the end value
    assert float(resumed.parts.loss.entropy_coeff) == pytest.approx(0.01, abs=1e-9)
    # The checkpoint holds the loss's coefficient (0.01); a resume takes the one configured now.
    constant = _ppo_trainer(tmp_path, 960, "resume=true", "algo.entropy_coef_end=null")
    assert constant.frames == 800 and float(constant.parts.loss.entropy_coeff) == pytest.approx(0.03, abs=1e-9)
    constant.run()
    assert float(constant.parts.loss.entropy_coeff) == pytest.approx(0.03, abs=1e-9)


def test_a_resume_uses_the_configured_ppo_settings_not_the_checkpoints(tmp_path):
    """TorchRL keeps clip_epsilon, critic_coeff, gamma and lambda as loss buffers, which the checkpoint
    holds: a resume with other settings must use them, and the configured learning rate."""
    _ppo_trainer(tmp_path, 160).run()
    resumed = _ppo_trainer(tmp_path, 320, "resume=true", "algo.clip_epsilon=0.1", "algo.critic_coef=0.25",
                           "algo.gamma=0.9", "algo.gae_lambda=0.5", "algo.lr=1e-5")
    assert resumed.frames == 160
    loss = resumed.parts.loss
    assert float(loss.clip_epsilon) == pytest.approx(0.1)
    assert float(loss.critic_coeff) == pytest.approx(0.25)
    assert float(loss.value_estimator.gamma) == pytest.approx(0.9)
    assert float(loss.value_estimator.lmbda) == pytest.approx(0.5)
    assert [group["lr"] for group in resumed.learner.optimizer.param_groups] == [pytest.approx(1e-5)]
    # ...while the learned state is the checkpoint's: the optimiser's step count and the weights.
    saved = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)["learner"]
    assert resumed.learner.optimizer.state_dict()["state"][0]["step"] == saved["optimizer"]["state"][0]["step"]
    weights = {k: v for k, v in saved["loss"].items() if "params" in k}
    assert all(torch.equal(loss.state_dict()[k], v) for k, v in weights.items())


@pytest.mark.parametrize(("settings", "message"), [
    ({"entropy_coef_end": 0.0}, r"algo.entropy_coef_end needs algo.entropy_anneal_frames > 0"),
    ({"entropy_coef_end": -0.1, "entropy_anneal_frames": 100}, r"algo.entropy_coef_end must be >= 0"),
])
def test_an_entropy_anneal_without_a_length_or_below_zero_is_refused(settings, message):
    with pytest.raises(ValueError, match=message):
        PPOSettings(**settings)



# ---------------------------------------------------------------------------------------------
# 6. algo.reward: team or individual
# ---------------------------------------------------------------------------------------------
def _settings(*overrides: str):
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        return to_settings(compose(config_name="config", overrides=["run_dir=/tmp/unused", *overrides]))


@pytest.mark.parametrize(("algo", "default"), [("qmix", "team"), ("vdn", "team"), ("iql", "individual"),
                                               ("ippo", "individual"), ("mappo", "individual"),
                                               ("masac", "individual")])
def test_each_algorithm_config_names_its_reward(algo, default):
    assert _settings(f"algo={algo}").algo.reward == default


@pytest.mark.parametrize("algo", ["qmix", "vdn"])
def test_individual_rewards_are_refused_for_a_mixer(algo):
    with pytest.raises(ValueError, match=f"algo.reward='individual' is not possible for {algo}.*algo.reward=team"):
        _settings(f"algo={algo}", "algo.reward=individual")
    with pytest.raises(ValueError, match="algo.reward='both' is not valid; valid choices: .'individual', 'team'."):
        ValueDecompositionSettings(name="iql", reward="both")


SCHEMAS = {"qmix": ValueDecompositionSettings, "vdn": ValueDecompositionSettings, "iql": ValueDecompositionSettings,
           "ippo": PPOSettings, "mappo": PPOSettings, "masac": SACSettings}


@pytest.mark.parametrize(("algo", "reward", "expected"), [
    # agents' rewards 1 and 2 (team reward: their sum, 3), then 0 and 0.5 (team 0.5)
    ("qmix", "team", [[3.0], [0.5]]),  # one team reward, [*B, 1]
    ("vdn", "team", [[3.0], [0.5]]),
    ("iql", "individual", [[1.0, 2.0], [0.0, 0.5]]),  # each agent's own, [*B, n, 1]
    ("iql", "team", [[3.0, 3.0], [0.5, 0.5]]),  # every agent the team's
    ("ippo", "individual", [[1.0, 2.0], [0.0, 0.5]]),
    ("ippo", "team", [[3.0, 3.0], [0.5, 0.5]]),
    ("mappo", "individual", [[1.0, 2.0], [0.0, 0.5]]),
    ("mappo", "team", [[3.0, 3.0], [0.5, 0.5]]),
    ("masac", "individual", [[1.0, 2.0], [0.0, 0.5]]),
    ("masac", "team", [[3.0, 3.0], [0.5, 0.5]]),
])
def test_the_reward_choice_is_what_the_loss_reads(algo, reward, expected):
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=(2,))
    parts = build_algorithm(algo, info, SCHEMAS[algo](name=algo, reward=reward), ModelSettings(hidden=[4]))
    flags = torch.zeros(2, 1, dtype=torch.bool)
    batch = TensorDict({"next": {"agents": {"reward": torch.tensor([[[1.0], [2.0]], [[0.0], [0.5]]])},
                                 "done": flags, "terminated": flags, "truncated": flags}}, batch_size=[2])
    prepared = parts.prepare(batch)
    seen = prepared.get(("next", parts.loss.tensor_keys.reward))  # [*B, 1] or [*B, n, 1]
    torch.testing.assert_close(seen.reshape(2, -1), torch.tensor(expected))


def test_a_mixer_builder_refuses_individual_rewards():
    settings = ValueDecompositionSettings(name="vdn")
    settings.reward = "individual"  # past the schema's check
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=None)
    with pytest.raises(ValueError, match="not possible for vdn"):
        build_algorithm("vdn", info, settings, ModelSettings())


# ---------------------------------------------------------------------------------------------
# 7. MASAC's joint-action critic: the soft value of s' reads the others' actions sampled there
# ---------------------------------------------------------------------------------------------
class _OthersActionSum(torch.nn.Module):
    """Q_i(s, a_-i, ·) = scale * (sum of the other agents' actions), the same for all own actions."""

    def __init__(self, n_actions: int):
        super().__init__()
        self.n_actions = n_actions
        self.scale = torch.nn.Parameter(torch.ones(()))

    def forward(self, observation, action):
        others = action.sum(-1, keepdim=True) - action  # [*B, n]
        return (self.scale * others.float()).unsqueeze(-1).expand(*action.shape, self.n_actions)


def test_joint_action_critic_target_uses_the_actors_next_actions():
    from tensordict.nn import TensorDictModule
    from torch.distributions import Categorical
    from torchrl.modules import ProbabilisticActor
    from torchrl.objectives import ValueEstimators

    from warehouse_marl.algorithms.masac import JointActionDiscreteSACLoss

    n_agents, n_actions = 3, 4
    # The actor puts all its mass on action 2 (logit 100 against 0): every sampled next action is 2.
    logits = torch.nn.Linear(1, n_actions)
    logits.weight.data.zero_()
    logits.bias.data.copy_(torch.tensor([0.0, 0.0, 100.0, 0.0]))
    actor = ProbabilisticActor(TensorDictModule(logits, in_keys=[("agents", "observation")],
                                                out_keys=[("agents", "logits")]),
                               in_keys={"logits": ("agents", "logits")}, out_keys=[("agents", "action")],
                               distribution_class=Categorical, return_log_prob=False)
    qvalue = TensorDictModule(_OthersActionSum(n_actions), in_keys=[("agents", "observation"), ("agents", "action")],
                              out_keys=[("agents", "action_value")])
    loss = JointActionDiscreteSACLoss(actor, qvalue, action_space="categorical", num_actions=n_actions,
                                      num_qvalue_nets=2, alpha_init=1.0, delay_qvalue=True)
    loss.set_keys(action=("agents", "action"), action_value=("agents", "action_value"),
                  reward=("agents", "reward"), done=("agents", "done"), terminated=("agents", "terminated"))
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.5)
    flags = torch.zeros(2, n_agents, 1, dtype=torch.bool)
    terminated = flags.clone()
    terminated[1] = True
    batch = TensorDict({
        "agents": {"observation": torch.zeros(2, n_agents, 1), "action": torch.tensor([[0, 1, 3], [3, 3, 3]])},
        "next": {"agents": {"observation": torch.zeros(2, n_agents, 1), "reward": torch.ones(2, n_agents, 1),
                            "done": terminated, "terminated": terminated}},
    }, batch_size=[2])
    target = loss._compute_target(batch)
    # s' value: the others' next actions are 2 and 2, so Q = 4 for every own action; the policy's
    # entropy is 0 to float precision (p = 1 - 3e-44), so V(s') = 4 and the target 1 + 0.5 * 4 = 3.
    # Had the replayed actions been used, row 0 would read 1+3=4, 0+3=3, 0+1=1 instead.
    # The second transition is terminated: the target is the reward alone.
    torch.testing.assert_close(target.reshape(2, n_agents), torch.tensor([[3.0, 3.0, 3.0], [1.0, 1.0, 1.0]]))



# ---------------------------------------------------------------------------------------------
# 8. n-step returns (algo.n_steps, TorchRL's MultiStepTransform) on replayed transitions
# ---------------------------------------------------------------------------------------------
def _trajectory(agent0_rewards, done, terminated) -> TensorDict:
    """One env's ``[1, T]`` steps of 2 agents; agent 0 earns ``agent0_rewards``, agent 1 nothing;
    every next observation is x = 2 (agent 0), 3 (agent 1) as in section 1."""
    length = len(done)

    def flags(values):
        return torch.tensor(values).view(1, length, 1)

    rewards = torch.zeros(1, length, 2, 1)
    rewards[0, :, 0, 0] = torch.tensor(agent0_rewards)
    return TensorDict({
        "agents": {"observation": torch.ones(1, length, 2, 1), "action": torch.zeros(1, length, 2, dtype=torch.long)},
        "next": {"agents": {"observation": torch.tensor([2.0, 3.0]).view(1, 1, 2, 1).expand(1, length, 2, 1).clone(),
                            "reward": rewards},
                 "done": flags(done), "terminated": flags(terminated), "truncated": flags(done) & ~flags(terminated)},
    }, batch_size=[1, length])


def _n_step_loss(algo: str, n_steps: int):
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=None)
    parts = build_algorithm(algo, info, ValueDecompositionSettings(name=algo, double_q=True, gamma=0.5,
                                                                   n_steps=n_steps),
                            ModelSettings(hidden=[1], agent_id=False))
    _set(parts.loss.local_value_network_params, ONLINE)
    _set(parts.loss.target_local_value_network_params, TARGET)
    return parts


# Steps 0-4 then 5-6 of one env: rewards 1, 2, 4, 8, 16 | 32, 64; step 1 truncates an episode,
# step 4 terminates the next one. n = 2, gamma = 0.5; double-Q next values (section 1): VDN 5,
# IQL agent 0: 4, agent 1: 1. A window stops at the end of its episode; it bootstraps with
# gamma^k from the observation it ends on unless that step terminated.
#   t=0: 1 + 0.5 * 2 = 2, k=2 (ends on the truncation)   VDN 2 + 0.25 * 5 = 3.25  IQL [2 + 0.25 * 4, 0.25 * 1]
#   t=1: 2, k=1 (truncated: bootstrap)                    VDN 2 + 0.5 * 5 = 4.5    IQL [2 + 0.5 * 4, 0.5 * 1]
#   t=2: 4 + 0.5 * 8 = 8, k=2                             VDN 8 + 0.25 * 5 = 9.25  IQL [8 + 0.25 * 4, 0.25 * 1]
#   t=3: 8 + 0.5 * 16 = 16, k=2, ends on the termination  VDN 16                    IQL [16, 0]
#   t=4: 16, k=1, terminated                              VDN 16                    IQL [16, 0]
# The transform holds the last n = 2 steps of a batch back until the next batch completes them:
# the first batch yields t=0..2, the second t=3..4 (t=5..6 wait for a third).
@pytest.mark.parametrize(("algo", "first", "second"), [
    ("vdn", [[3.25], [4.5], [9.25]], [[16.0], [16.0]]),
    ("iql", [[3.0, 0.25], [4.0, 0.5], [9.0, 0.25]], [[16.0, 0.0], [16.0, 0.0]]),
])
def test_n_step_targets_sum_rewards_within_the_episode_and_bootstrap_unless_terminated(algo, first, second):
    parts = _n_step_loss(algo, n_steps=2)
    stored = parts.prepare(_trajectory([1.0, 2.0, 4.0, 8.0, 16.0], done=[False, True, False, False, True],
                                       terminated=[False, False, False, False, True]))
    assert stored.shape == (1, 3)
    torch.testing.assert_close(parts.loss.targets(stored.reshape(-1)).reshape(3, -1), torch.tensor(first))
    stored = parts.prepare(_trajectory([32.0, 64.0], done=[False, False], terminated=[False, False]))
    assert stored.shape == (1, 2)
    torch.testing.assert_close(parts.loss.targets(stored.reshape(-1)).reshape(2, -1), torch.tensor(second))


def test_one_step_returns_are_the_transitions_themselves():
    parts = _n_step_loss("vdn", n_steps=1)
    batch = _trajectory([1.0, 2.0], done=[False, True], terminated=[False, False])
    stored = parts.prepare(batch)
    assert stored.shape == (1, 2)
    # r + 0.5 * 5 on both (the second is a truncation)
    torch.testing.assert_close(parts.loss.targets(stored.reshape(-1)).squeeze(-1), torch.tensor([3.5, 4.5]))


def test_n_step_returns_are_refused_for_recurrent_agents_naming_td_lambda():
    info = EnvInfo(n_agents=1, n_actions=3, obs_shape=(2,), state_shape=None)
    algo = ValueDecompositionSettings(name="vdn", n_steps=3, seq_len=5)
    with pytest.raises(ValueError, match="td_lambda"):
        build_algorithm("vdn", info, algo, ModelSettings(name="gru", hidden_size=2, agent_id=False))
    with pytest.raises(ValueError, match="algo.n_steps must be > 0"):
        ValueDecompositionSettings(name="vdn", n_steps=0)


def test_masac_n_step_targets_read_the_per_agent_step_counts():
    # SAC's soft value of s' cannot be set by hand as easily; check the ratio instead: with zero
    # rewards and the same next observation everywhere, a 2-step target is gamma^2 V and a 1-step
    # target gamma V (V(s') the same number), and a window ending on a termination is 0.
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=(2,))
    targets = {}
    for n_steps in (1, 2):
        torch.manual_seed(0)
        parts = build_algorithm("masac", info, SACSettings(gamma=0.5, n_steps=n_steps),
                                ModelSettings(hidden=[4], critic_hidden=[4], agent_id=False))
        batch = _trajectory([0.0] * 4, done=[False] * 4, terminated=[False, False, False, True])
        batch.set("state", torch.ones(1, 4, 2))
        batch.set(("next", "state"), torch.ones(1, 4, 2))
        stored = parts.prepare(batch).reshape(-1)
        targets[n_steps] = parts.loss._compute_target(stored).reshape(-1, 2)
    one, two = targets[1], targets[2]
    assert one.shape == (4, 2) and two.shape == (2, 2)  # n = 2 holds the last 2 steps back
    # t=0: both windows bootstrap from the same V(s'): gamma^2 V against gamma V
    torch.testing.assert_close(two[0], 0.5 * one[0])
    assert (one[0].abs() > 1e-3).all()
    # t=3 terminates: its 1-step target is the reward alone, 0
    torch.testing.assert_close(one[3], torch.zeros(2))


def test_masac_local_critic_reads_the_agents_observation_and_nothing_else():
    # algo.critic=local (independent SAC critics): changing the global state leaves every Q-value as it
    # was, where the default state-conditioned critic moves; both train through the same loss.
    info = EnvInfo(n_agents=2, n_actions=3, obs_shape=(1,), state_shape=(2,))
    batch = _trajectory([1.0, 0.0, 2.0, 0.0], done=[False] * 4, terminated=[False] * 4)
    batch.set("state", torch.zeros(1, 4, 2))
    batch.set(("next", "state"), torch.zeros(1, 4, 2))
    for critic, reads_state in (("local", False), ("state", True)):
        torch.manual_seed(0)
        parts = build_algorithm("masac", info, SACSettings(critic=critic),
                                ModelSettings(hidden=[4], critic_hidden=[4], agent_id=False))
        q_network = parts.loss.qvalue_network
        stored = parts.prepare(batch.clone()).reshape(-1)
        with parts.loss.qvalue_network_params[0].to_module(q_network):
            before = q_network(stored.clone())["agents", "action_value"]
            moved = stored.clone()
            moved.set("state", torch.full((4, 2), 5.0))
            after = q_network(moved)["agents", "action_value"]
        assert before.shape == (4, 2, 3)
        assert (not torch.allclose(before, after)) == reads_state, critic
        losses = parts.loss(stored)
        assert all(torch.isfinite(losses[name]) for name in parts.loss_terms)
        if not reads_state:  # and it trains on transitions stored without the state
            losses = parts.loss(stored.exclude("state", ("next", "state")))
            assert all(torch.isfinite(losses[name]) for name in parts.loss_terms)


def test_masac_refuses_an_unknown_critic_naming_the_choices():
    with pytest.raises(ValueError, match="critic") as error:
        SACSettings(critic="central")
    for choice in ("state", "joint_actions", "local"):
        assert choice in str(error.value)
