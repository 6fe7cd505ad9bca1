"""Recurrent agents: memory, episode boundaries inside sequences, burn-in, sequence replay."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Compose, EnvBase, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from warehouse_marl.algorithms import EnvInfo, build_algorithm
from warehouse_marl.modules.recurrent import MultiAgentGRU
from warehouse_marl.training.config import ModelSettings, ValueDecompositionSettings
from warehouse_marl.training.learner import Learner
from warehouse_marl.training.replay import Compactor
from warehouse_marl.training.sequence_replay import SequenceReplay


class CueRecallEnv(EnvBase):
    """A cue (one of two) is shown only at the first step; at the last step, choosing the action
    equal to the cue pays 1. The other steps look identical whatever the cue, so a feed-forward
    policy's last action cannot depend on it: it wins at most half of the episodes on average.

    Keys as RwareEnv's: ``("agents", "observation")`` ``[B, 1, 3]`` = [cue 0 shown, cue 1 shown, answer now].
    """

    def __init__(self, num_envs: int, length: int = 5, seed: int = 0):
        super().__init__(batch_size=torch.Size([num_envs]))
        self.length = length
        self._generator = torch.Generator().manual_seed(seed)
        self.cue = torch.zeros(num_envs, dtype=torch.long)
        self.t = torch.zeros(num_envs, dtype=torch.long)
        B = num_envs
        self.full_observation_spec = Composite(
            agents=Composite(observation=Unbounded(shape=(B, 1, 3)), shape=(B, 1)), shape=(B,))
        self.full_action_spec = Composite(
            agents=Composite(action=Categorical(5, shape=(B, 1), dtype=torch.long), shape=(B, 1)), shape=(B,))
        self.full_reward_spec = Composite(agents=Composite(reward=Unbounded(shape=(B, 1, 1)), shape=(B, 1)), shape=(B,))
        self.full_done_spec = Composite({k: Categorical(2, shape=(B, 1), dtype=torch.bool)
                                         for k in ("done", "terminated", "truncated")}, shape=(B,))

    def _observation(self) -> torch.Tensor:
        obs = torch.zeros(self.batch_size[0], 1, 3)
        first = self.t == 0
        obs[first, 0, self.cue[first]] = 1.0
        obs[self.t == self.length - 1, 0, 2] = 1.0
        return obs

    def _reset(self, tensordict=None, **kwargs):
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        mask = torch.ones(self.batch_size[0], dtype=torch.bool) if reset is None else reset.view(-1)
        fresh = torch.randint(0, 2, self.cue.shape, generator=self._generator)
        self.cue = torch.where(mask, fresh, self.cue)
        self.t = torch.where(mask, 0, self.t)
        done = torch.zeros(self.batch_size[0], 1, dtype=torch.bool)
        agents = TensorDict({"observation": self._observation()}, batch_size=(*self.batch_size, 1))
        return TensorDict({"agents": agents, "done": done, "terminated": done.clone(), "truncated": done.clone()},
                          batch_size=self.batch_size)

    def _step(self, tensordict):
        action = tensordict.get(("agents", "action"))[:, 0]
        last = self.t == self.length - 1
        reward = (last & (action == self.cue)).float().view(-1, 1, 1)
        self.t = self.t + 1
        done = (self.t >= self.length).view(-1, 1)
        agents = TensorDict({"observation": self._observation(), "reward": reward}, batch_size=(*self.batch_size, 1))
        return TensorDict({"agents": agents, "done": done, "terminated": done.clone(),
                           "truncated": torch.zeros_like(done)}, batch_size=self.batch_size)

    def _set_seed(self, seed):
        self._generator.manual_seed(seed or 0)


def train_on_cue_recall(model: str, frames: int = 60_000, seed: int = 0) -> float:
    """IQL on the cue task with ``model`` agents; returns the greedy success rate on 2,000 episodes."""
    torch.manual_seed(seed)
    info = EnvInfo(n_agents=1, n_actions=5, obs_shape=(3,), state_shape=None, action_mask=False,
                   device=torch.device("cpu"))
    algo = ValueDecompositionSettings(name="iql", lr=3e-3, num_envs=64, frames_per_batch=320, buffer_size=20_000,
                                      batch_size=256, eps_anneal_frames=frames // 2, target_update_interval=50,
                                      seq_len=10, sequences_per_update=32, gamma=0.9)
    model_cfg = ModelSettings(name=model, hidden=[32, 32], hidden_size=32, agent_id=False)
    parts = build_algorithm("iql", info, algo, model_cfg)

    def env(num_envs, env_seed):
        transforms = parts.env_transforms()
        base = CueRecallEnv(num_envs, seed=env_seed)
        return TransformedEnv(base, Compose(*transforms)) if transforms else base

    train_env = env(64, seed)
    compact = Compactor(info, train_env.observation_spec, integer_valued=False, unread=parts.unread_keys)
    learner = Learner(parts, algo, compact, info.device)

    collector = Collector(train_env, parts.collection_policy, frames_per_batch=320, total_frames=frames,
                          trust_policy=True)
    for batch in collector:
        parts.exploration.step(batch.numel())
        learner.learn(batch)
    collector.shutdown()
    if model == "gru":  # the hidden state after each step is the loss's own business: never stored
        stored = learner.buffer.data.keys(include_nested=True)
        assert "rnn_hidden" in stored and ("next", "rnn_hidden") not in stored
    test = env(2000, seed + 1)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = test.rollout(5, parts.greedy_policy, break_when_any_done=False)
    return float(rollout["next", "agents", "reward"].sum((1, 2, 3)).mean())


def test_gru_solves_a_memory_task_that_a_feed_forward_agent_cannot():
    mlp = train_on_cue_recall("mlp")
    gru = train_on_cue_recall("gru")
    assert mlp <= 0.6, f"a feed-forward policy cannot beat chance here, got {mlp:.2f}"
    assert gru >= 0.9, f"the GRU agent should remember the cue, got {gru:.2f}"


def _recurrent_loss(burn_in: int = 0):
    info = EnvInfo(n_agents=2, n_actions=5, obs_shape=(6,), state_shape=(3, 2, 2), action_mask=False,
                   device=torch.device("cpu"))
    algo = ValueDecompositionSettings(name="qmix", burn_in=burn_in, seq_len=8)
    parts = build_algorithm("qmix", info, algo, ModelSettings(name="gru", hidden_size=16))
    # Distinct target weights, so that the target network's own computation is visible.
    for value in parts.loss.target_local_value_network_params.values(True, True):
        value.add_(0.1 * torch.randn_like(value))
    return parts.loss


def _sequences(n: int = 3, length: int = 8) -> TensorDict:
    generator = torch.Generator().manual_seed(0)
    obs = torch.randn(n, length, 2, 6, generator=generator)
    next_obs = torch.cat([obs[:, 1:], torch.randn(n, 1, 2, 6, generator=generator)], 1)
    state = torch.randint(0, 2, (n, length, 3, 2, 2), generator=generator, dtype=torch.uint8)
    zeros = torch.zeros(n, length, 1, dtype=torch.bool)
    return TensorDict({
        "agents": {"observation": obs, "action": torch.randint(0, 5, (n, length, 2), generator=generator)},
        "state": state, "is_init": zeros.clone(), "rnn_hidden": torch.randn(n, length, 2, 16, generator=generator),
        "next": {"agents": {"observation": next_obs}, "state": state.roll(-1, 1),
                 "reward": torch.rand(n, length, 1, generator=generator), "done": zeros.clone(),
                 "terminated": zeros.clone()},
    }, batch_size=[n, length])


def test_target_network_resets_at_an_episode_start_inside_a_sequence():
    loss = _recurrent_loss()
    td = _sequences()
    td["is_init"][0, 4] = True  # sequence 0: a new episode starts at step 4
    td["next", "done"][0, 3] = True
    hidden = loss._unroll(td, loss.target_local_value_network_params)
    targets = loss.targets(td)
    changed = td.clone()
    changed["agents", "observation"][:, :4] += 1.0  # rewrite the history before step 4
    changed["rnn_hidden"][:, 0] += 1.0
    hidden_changed = loss._unroll(changed, loss.target_local_value_network_params)
    targets_changed = loss.targets(changed)
    # Sequence 0 starts over at step 4: the target network forgot everything before it.
    assert torch.equal(hidden[0, 4:], hidden_changed[0, 4:])
    assert torch.equal(targets[0, 4:], targets_changed[0, 4:])
    # Sequence 1 has no boundary: its later targets depend on the earlier steps.
    assert not torch.allclose(hidden[1, 4:], hidden_changed[1, 4:])
    assert not torch.allclose(targets[1, 4:], targets_changed[1, 4:])


def test_next_values_reused_from_the_sequence_equal_an_extra_gru_step():
    loss = _recurrent_loss(burn_in=2)
    td = _sequences()
    td["is_init"][0, 5] = True  # an episode ends at step 4 of sequence 0: its next observation is its own
    td["next", "done"][0, 4] = True
    td["next", "agents", "observation"][0, 4] = torch.randn(2, 6)
    td["is_init"][2, 3] = True
    td["next", "done"][2, 2] = True
    td["next", "agents", "observation"][2, 2] = torch.randn(2, 6)
    reused = loss.targets(td)
    loss.reuse_next_hidden = False
    assert torch.allclose(reused, loss.targets(td), atol=1e-6)


def test_burn_in_steps_get_no_gradient():
    loss = _recurrent_loss(burn_in=3)
    td = _sequences()
    obs = td["agents", "observation"].requires_grad_(True)
    loss(td)["loss"].backward()
    assert obs.grad[:, :3].abs().max() == 0, "burn-in observations must not receive gradient"
    assert obs.grad[:, 3:].abs().sum() > 0


@pytest.mark.parametrize("starts", [[(0, 0), (0, 3), (1, 5)], [(0, 0)], []],
                         ids=["episode starts inside", "starts only at step 0", "no starts"])
def test_fused_sequence_equals_step_by_step(starts):
    gru = MultiAgentGRU(4, 6)
    x = torch.randn(2, 7, 3, 4)
    hidden0 = torch.randn(2, 3, 6)
    is_init = torch.zeros(2, 7, 1, dtype=torch.bool)
    for sequence, step in starts:
        is_init[sequence, step] = True
    fused = gru.sequence(x, is_init, hidden0)
    h, steps = hidden0, []
    for t in range(7):
        h = gru.step(x[:, t], h, is_init[:, t])
        steps.append(h)
    assert torch.allclose(fused, torch.stack(steps, 1), atol=1e-6)


def test_sequence_replay_windows_are_consecutive_and_never_cross_the_write_cursor():
    replay = SequenceReplay(capacity_steps=12, num_envs=3, compact=lambda batch: batch.reshape(-1),
                            generator=torch.Generator().manual_seed(0))
    for batch_index in range(5):  # 5 batches of 5 steps into 12 slots: wraps around twice
        step = torch.arange(5) + 5 * batch_index
        env = torch.arange(3)[:, None]
        replay.extend(TensorDict({"step": step.expand(3, 5).clone(), "env": env.expand(3, 5).clone()},
                                 batch_size=[3, 5]))
    sample = replay.sample(200, 6)
    assert (sample["step"].diff(dim=1) == 1).all(), "a window must be consecutive steps"
    assert (sample["env"] == sample["env"][:, :1]).all(), "a window must stay in one environment"
    assert sample["step"].min() >= 25 - 12, "only the last 12 steps are kept"


def test_episode_aligned_windows_tile_the_episodes():
    """``aligned=True``: a window starts at an episode start or a multiple of seq_len after one, across
    batch boundaries and the ring buffer's wrap; with 6-step episodes and 3-step windows no window
    holds an episode start after its first step (the GRU then needs no padded segments)."""
    replay = SequenceReplay(capacity_steps=20, num_envs=2, compact=lambda batch: batch.reshape(-1),
                            generator=torch.Generator().manual_seed(0), aligned=True)
    offsets = torch.tensor([0, 4])[:, None]  # env 1's episodes start 4 steps later
    for batch_index in range(7):  # batches of 5 steps: episodes and batches out of step; wraps
        step = torch.arange(5) + 5 * batch_index
        episode_step = (step - offsets) % 6
        if batch_index == 0:  # the first step of a stream is an episode start (the collector's reset)
            episode_step[1, :4] = torch.arange(4)
        replay.extend(TensorDict({"step": step.expand(2, 5).clone(), "episode_step": episode_step,
                                  "is_init": (episode_step == 0).unsqueeze(-1)}, batch_size=[2, 5]))
    sample = replay.sample(400, 3)
    assert (sample["step"].diff(dim=1) == 1).all() and sample["step"].min() >= 35 - 20
    assert (sample["episode_step"][:, 0] % 3 == 0).all(), "windows start on an episode's 3-step tile"
    assert not sample["is_init"][:, 1:].any(), "no episode starts inside a window"
    assert len(set(sample["step"][:, 0].tolist())) > 3, "several start positions are used"


def test_aligned_windows_fall_back_to_anywhere_when_no_stored_window_starts_a_tile():
    replay = SequenceReplay(capacity_steps=5, num_envs=1, compact=lambda batch: batch.reshape(-1), aligned=True)
    for first in (0, 3):  # one 6-step episode; the buffer keeps its steps 1..5: no 4-step window starts a tile
        replay.extend(TensorDict({"step": torch.arange(first, first + 3)[None],
                                  "is_init": (torch.arange(first, first + 3) == 0).view(1, 3, 1)}, batch_size=[1, 3]))
    assert set(replay.sample(50, 4)["step"][:, 0].tolist()) == {1, 2}
