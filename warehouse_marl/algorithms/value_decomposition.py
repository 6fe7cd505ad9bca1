"""QMIX, VDN and IQL: shared per-agent Q networks trained with ``QMixerLoss``.

The three differ only in the mixer that turns the agents' chosen-action values into the value
that is regressed onto a TD target:

* QMIX: :class:`~warehouse_marl.modules.MonotonicMixer` on the global state (1- or 2-layer
  hypernetworks), team reward;
* VDN: TorchRL's ``VDNMixer`` (a sum), team reward;
* IQL: no mixing — every agent regresses its own Q-value onto its own reward.

Exploration is TorchRL's ``EGreedyModule`` with ε a pure function of the frame count
(:class:`FrameEGreedy`); targets come from a target network updated by ``HardUpdate`` (every
``target_update_interval`` updates) or ``SoftUpdate``. :class:`DecompositionLoss` adds double
Q-learning (online argmax, target evaluation) to ``QMixerLoss``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import EGreedyModule, QValueModule, VDNMixer
from torchrl.objectives import HardUpdate, SoftUpdate, ValueEstimators
from torchrl.objectives.multiagent import QMixerLoss
from torchrl.objectives.utils import distance_loss

from warehouse_marl.algorithms.base import (
    AlgorithmParts,
    EnvInfo,
    chain,
    linear_schedule,
    n_step_return_step,
    per_agent_done_step,
    register,
    reward_step,
)
from warehouse_marl.envs.keys import STATE
from warehouse_marl.modules import MonotonicMixer, make_agent_network


def epsilon_at(frames: int, eps_start: float, eps_end: float, anneal_frames: int) -> float:
    """ε after ``frames`` collected frames: linear from ``eps_start`` (frame 0) to ``eps_end`` (frame
    ``anneal_frames``), then ``eps_end``; ``anneal_frames <= 0`` means ``eps_end`` from the start."""
    return linear_schedule(frames, eps_start, eps_end, anneal_frames)


class FrameEGreedy(EGreedyModule):
    """TorchRL's ``EGreedyModule`` (masked random actions) with ε set from the frame count.

    ``EGreedyModule.step(frames)`` subtracts a float32 decrement once per frame; near ε = 1 the
    decrement (1.9e-7 for a 5M-frame anneal) is rounded to float32 spacing (6e-8) at every
    subtraction, which stretched a 5M-frame anneal to 5,228,014 frames (ε 0.094 instead of 0.05
    at 5M). Here ε is :func:`epsilon_at` of the run's frame count, computed in float64 and written
    to the module's ``eps`` buffer: it depends on nothing but the frame count, so a resumed run has
    the ε of its frame count.
    """

    def __init__(self, spec, eps_start: float, eps_end: float, anneal_frames: int, **kwargs):
        super().__init__(spec, eps_init=float(eps_start), eps_end=float(eps_end),
                         annealing_num_steps=max(1, anneal_frames), **kwargs)
        self.schedule = (float(eps_start), float(eps_end), int(anneal_frames))
        self.frames = 0

    def set_frames(self, frames: int) -> None:
        """Set ε for a run that has collected ``frames`` frames."""
        self.frames = int(frames)
        self.eps.fill_(epsilon_at(self.frames, *self.schedule))

    def step(self, frames: int = 1) -> None:
        """``frames`` more frames collected (``EGreedyModule``'s interface, for loops that count none)."""
        self.set_frames(self.frames + frames)


class DecompositionLoss(QMixerLoss):
    """``QMixerLoss`` with an optional double-Q target, exposed as :meth:`targets`.

    With ``double_q=True`` the greedy next action comes from the online network and is evaluated
    by the target network (van Hasselt et al.); with False the target is ``QMixerLoss``'s own (the
    target network's greedy value). Both choose among the actions allowed by
    ``("next", group, "action_mask")`` when the Q network has a mask (its ``QValueModule`` reads it).
    """

    def __init__(self, *args, double_q: bool = True, gamma: float = 0.99, keys: dict | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.double_q = double_q
        self.gamma = gamma
        if keys:  # before the value estimator is built, which checks its keys against the network
            self.set_keys(**keys)
        self.make_value_estimator(ValueEstimators.TD0, gamma=gamma)

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        keys = self.tensor_keys
        td = tensordict.clone(False)
        with self.local_value_network_params.to_module(self.local_value_network, preserve_module_state=False):
            self.local_value_network(td)
        chosen = td.get(keys.action_value).gather(-1, tensordict.get(keys.action).unsqueeze(-1))
        td.set(keys.local_value, chosen)
        with self.mixer_network_params.to_module(self.mixer_network, preserve_module_state=False):
            self.mixer_network(td)
        prediction = td.get(keys.global_value).squeeze(-1)
        target = self.targets(tensordict).squeeze(-1)
        with torch.no_grad():
            tensordict.set(keys.priority, (prediction - target).pow(2).unsqueeze(-1), inplace=True)
        return TensorDict({"loss": distance_loss(prediction, target, self.loss_function).mean()}, [])

    @torch.no_grad()
    def targets(self, tensordict: TensorDictBase) -> torch.Tensor:
        """TD(0) targets ``r + gamma * (1 - terminated) * V(next)``, shaped as the mixer's output:
        ``[*B, 1]`` (qmix, vdn: root ``("next", "reward" | "terminated")``) or ``[*B, n, 1]`` (iql:
        per-agent keys). A truncated step (done, not terminated) bootstraps from its next observation.
        An n-step transition (``algo.n_steps``) holds its discounted reward sum and discounts by
        ``gamma ** steps_to_next_obs``."""
        if self.double_q:
            return self._double_q_target(tensordict)
        return self.value_estimator.value_estimate(tensordict.clone(False), target_params=self._cached_target_params)

    def _double_q_target(self, tensordict: TensorDictBase) -> torch.Tensor:
        keys = self.tensor_keys
        next_td = tensordict.get("next").clone(False)
        with self.local_value_network_params.to_module(self.local_value_network, preserve_module_state=False):
            greedy = self.local_value_network(next_td.clone(False)).get(keys.action)  # masked argmax
        with self.target_local_value_network_params.to_module(self.local_value_network,
                                                              preserve_module_state=False):
            self.local_value_network(next_td)
        next_td.set(keys.local_value, next_td.get(keys.action_value).gather(-1, greedy.unsqueeze(-1)))
        with self.target_mixer_network_params.to_module(self.mixer_network, preserve_module_state=False):
            self.mixer_network(next_td)
        next_value = next_td.get(keys.global_value)
        reward = tensordict.get(("next", keys.reward))
        not_terminated = (~tensordict.get(("next", keys.terminated))).to(reward.dtype)
        # n-step transitions (algo.n_steps) say how many steps ahead "next" lies: discount gamma^k
        steps = tensordict.get(self.value_estimator.tensor_keys.steps_to_next_obs, None)
        discount = self.gamma if steps is None else self.gamma ** steps.reshape(reward.shape).to(reward.dtype)
        return reward + discount * not_terminated * next_value


def make_q_network(env: EnvInfo, model) -> TensorDictSequential:
    """Observation -> per-agent action values -> greedy action (masked if the env has a mask)."""
    keys = env.keys
    net = make_agent_network(env.obs_shape, env.n_actions, env.n_agents, model.hidden, model.activation,
                             model.agent_id, device=env.device)
    mask_key = keys.action_mask if env.action_mask else None
    return TensorDictSequential(
        TensorDictModule(net, in_keys=[keys.observation], out_keys=[keys.action_value]),
        QValueModule(action_space="categorical", action_value_key=keys.action_value, action_mask_key=mask_key,
                     out_keys=[keys.action, keys.action_value, keys.chosen_action_value]),
    )


def _build(env: EnvInfo, algo, model, mixer: str) -> AlgorithmParts:
    keys = env.keys
    local_value = keys.chosen_action_value
    recurrent = model.name == "gru"
    if recurrent and algo.n_steps > 1:
        raise ValueError(f"algo.n_steps={algo.n_steps} applies to replayed transitions (model=mlp); recurrent agents "
                         f"(model=gru) learn from replayed sequences: use algo.td_lambda for multi-step targets")
    if recurrent:
        from warehouse_marl.algorithms.recurrent import make_recurrent_q_network

        q_network = make_recurrent_q_network(env, model)
    else:
        q_network = make_q_network(env, model)
    if mixer == "qmix":
        mixer_module = TensorDictModule(
            MonotonicMixer(env.state_shape, env.n_agents, algo.mixing_embed_dim, algo.hypernet_layers,
                           algo.hypernet_embed, shared_trunk=algo.hypernet_shared_trunk, device=env.device),
            in_keys=[local_value, STATE], out_keys=["chosen_action_value"])
    elif mixer == "vdn":
        mixer_module = TensorDictModule(VDNMixer(n_agents=env.n_agents, device=env.device),
                                        in_keys=[local_value], out_keys=["chosen_action_value"])
    else:  # independent learners: every agent's own value is its own target
        mixer_module = TensorDictModule(nn.Identity(), in_keys=[local_value], out_keys=[local_value])
    loss_keys = {"action": keys.action, "action_value": keys.action_value, "local_value": local_value}
    if mixer == "iql":  # per-agent values, rewards and done flags
        loss_keys.update(global_value=local_value, reward=keys.reward, done=keys.done, terminated=keys.terminated)
        prepare = chain(per_agent_done_step(env), reward_step(env, mixer, algo.reward))
    else:
        prepare = reward_step(env, mixer, algo.reward)
    common = dict(delay_value=True, action_space="categorical", loss_function=algo.loss_function,
                  double_q=algo.double_q, gamma=algo.gamma, keys=loss_keys)
    if recurrent:
        from warehouse_marl.algorithms.recurrent import HIDDEN, RecurrentDecompositionLoss, recurrent_env_transforms

        loss = RecurrentDecompositionLoss(q_network, mixer_module, burn_in=algo.burn_in, td_lambda=algo.td_lambda,
                                          stored_hidden=algo.stored_hidden, env_info=env, **common)
        # The loss starts each window from the stored hidden state before its first step and unrolls
        # the rest itself: the collector's ("next", "rnn_hidden") is never read, and not stored.
        extra = {"sequence_replay": (algo.seq_len, algo.sequences_per_update), "unread_keys": (("next", HIDDEN),),
                 "env_transforms": lambda: recurrent_env_transforms(env, model)}
    else:
        loss = DecompositionLoss(q_network, mixer_module, **common)
        extra = {}
        prepare = chain(prepare, n_step_return_step(env, algo.n_steps, algo.gamma,
                                                    keys.reward if mixer == "iql" else "reward", loss))
    if algo.target_update == "hard":
        target_updater = HardUpdate(loss, value_network_update_interval=algo.target_update_interval)
    elif algo.target_update == "soft":
        target_updater = SoftUpdate(loss, tau=algo.target_tau)
    else:
        raise ValueError(f"target_update must be 'hard' or 'soft', got {algo.target_update!r}")
    action_spec = Categorical(env.n_actions, shape=(env.n_agents,), dtype=torch.int64, device=env.device)
    greedy = FrameEGreedy(action_spec, algo.eps_start, algo.eps_end, algo.eps_anneal_frames, action_key=keys.action,
                          action_mask_key=keys.action_mask if env.action_mask else None)
    return AlgorithmParts(
        loss=loss,
        collection_policy=TensorDictSequential(q_network, greedy),
        greedy_policy=q_network,
        off_policy=True,
        loss_terms=("loss",),
        prepare=prepare,
        target_updater=target_updater,
        exploration=greedy,
        extra_metrics=lambda: {"epsilon": float(greedy.eps)},
        **extra,
    )


@register("qmix", needs_state=True)
def build_qmix(env: EnvInfo, algo, model) -> AlgorithmParts:
    """QMIX: monotonic state-conditioned mixing of the agents' values."""
    return _build(env, algo, model, "qmix")


@register("vdn")
def build_vdn(env: EnvInfo, algo, model) -> AlgorithmParts:
    """VDN: the team value is the sum of the agents' values."""
    return _build(env, algo, model, "vdn")


@register("iql")
def build_iql(env: EnvInfo, algo, model) -> AlgorithmParts:
    """Independent Q-learning: each agent learns its own Q-function from its own reward."""
    return _build(env, algo, model, "iql")
