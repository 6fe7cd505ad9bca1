"""Optimisation of an algorithm's loss, off-policy (replay) or on-policy (advantages, epochs)."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase

from warehouse_marl.algorithms import AlgorithmParts
from warehouse_marl.training.replay import Compactor, make_replay_buffer
from warehouse_marl.training.sequence_replay import SequenceReplay

OPTIMIZERS = {"adam": torch.optim.Adam, "rmsprop": torch.optim.RMSprop}
# Scalars some losses report next to the terms being minimised, worth logging.
REPORTED = ("entropy", "clip_fraction", "kl_approx", "explained_variance", "alpha")
# TorchRL losses keep some settings as buffers, which their state_dict (and so a checkpoint)
# holds beside the learned weights: PPO's clip_epsilon, entropy_coeff and critic_coeff, SAC's
# alpha_init and target_entropy, every value estimator's gamma and lmbda. A resumed run uses the
# values configured now for these (and the configured learning rate), not the checkpoint's.
CONFIGURED_BUFFERS = frozenset({"clip_epsilon", "entropy_coeff", "critic_coeff", "alpha_init", "target_entropy",
                                "gamma", "lmbda"})


class Learner:
    """Turns collected batches into parameter updates.

    Off-policy: the prepared batch is stored (compact observations) and ``updates_per_batch``
    minibatches of ``batch_size`` transitions are sampled once ``warmup_frames`` are stored.
    On-policy: advantages are computed with the loss's value estimator, then ``epochs`` passes of
    shuffled minibatches of ``minibatch_size`` transitions; the batch is then dropped.
    ``augment`` (off-policy) transforms every sampled minibatch before its update.
    """

    def __init__(self, parts: AlgorithmParts, algo: Any, compact: Compactor, device: torch.device,
                 total_frames: int | None = None,
                 augment: Callable[[TensorDictBase], TensorDictBase] | None = None):
        if algo.optimizer not in OPTIMIZERS:
            raise ValueError(f"Unknown optimizer {algo.optimizer!r}; valid choices: {sorted(OPTIMIZERS)}")
        self.parts, self.algo, self.device = parts, algo, device
        self.compact = compact
        self.augment = augment  # applied to every sampled minibatch (e.g. PlanarSymmetry.augment)
        # A policy without a loss (algo=random) has nothing to optimise.
        self.optimizer = None if parts.loss is None else OPTIMIZERS[algo.optimizer](parts.loss.parameters(), lr=algo.lr)
        self.updates = 0
        self.buffer = None
        # A buffer larger than the run's frames never evicts anything: allocating only what the run
        # can fill learns exactly the same (storage is preallocated on the first write).
        capacity = algo.buffer_size if parts.off_policy else 0
        if total_frames is not None and capacity > total_frames:
            capacity = total_frames + algo.frames_per_batch
        if parts.sequence_replay is not None:
            self.buffer = SequenceReplay(max(capacity // algo.num_envs, parts.sequence_replay[0]),
                                         algo.num_envs, compact, aligned=algo.window_starts == "episode")
        elif parts.off_policy:
            self.buffer = make_replay_buffer(capacity, algo.batch_size)

    def learn(self, batch: TensorDictBase) -> dict[str, float]:
        if self.parts.loss is None:
            return {}
        batch = self.parts.prepare(batch)
        if self.parts.off_policy:
            return self._learn_off_policy(batch)
        return self._learn_on_policy(batch)

    def _learn_off_policy(self, batch: TensorDictBase) -> dict[str, float]:
        sequences = self.parts.sequence_replay
        if sequences is not None:
            self.buffer.extend(batch)
            ready = self.buffer.filled >= sequences[0] and len(self.buffer) >= self.algo.warmup_frames
        else:
            if batch.batch_size.numel():  # (empty while n-step returns wait for their first n steps)
                self.buffer.extend(self.compact(batch))
            ready = len(self.buffer) >= max(self.algo.warmup_frames, self.algo.batch_size)
        if not ready:
            return {}
        sums: dict[str, float] = defaultdict(float)
        for _ in range(self.algo.updates_per_batch):
            if sequences is not None:
                sample = self.buffer.sample(sequences[1], sequences[0]).to(self.device)
            else:
                sample = self.buffer.sample().to(self.device)
            if self.augment is not None:
                sample = self.augment(sample)
            if self.algo.standardise_rewards:
                self._standardise(sample)
            for key, value in self._step(sample).items():
                sums[key] += value
        return {key: value / self.algo.updates_per_batch for key, value in sums.items()}

    @staticmethod
    def _standardise(sample: TensorDictBase) -> None:
        """EPyMARL-style reward standardisation over the sampled minibatch."""
        for key in sample.keys(include_nested=True, leaves_only=True):
            if isinstance(key, tuple) and key[0] == "next" and key[-1] == "reward":
                reward = sample.get(key)
                sample.set(key, (reward - reward.mean()) / (reward.std() + 1e-5))

    def _learn_on_policy(self, batch: TensorDictBase) -> dict[str, float]:
        loss = self.parts.loss
        with torch.no_grad():
            loss.value_estimator(batch, params=loss.critic_network_params,
                                 target_params=loss.target_critic_network_params)
            if self.parts.after_advantages is not None:  # e.g. PPO's advantage scaling (algo.advantage_scaling)
                self.parts.after_advantages(batch)
        flat = batch.reshape(-1)
        size = min(self.algo.minibatch_size, flat.shape[0])
        sums: dict[str, float] = defaultdict(float)
        steps = 0
        for _ in range(self.algo.epochs):
            order = torch.randperm(flat.shape[0], device=flat.device)
            for start in range(0, flat.shape[0] - size + 1, size):
                for key, value in self._step(flat[order[start:start + size]]).items():
                    sums[key] += value
                steps += 1
        return {key: value / max(steps, 1) for key, value in sums.items()}

    def _step(self, sample: TensorDictBase) -> dict[str, float]:
        """One gradient step on the sum of the algorithm's loss terms."""
        output = self.parts.loss(sample)
        total = sum(output.get(term) for term in self.parts.loss_terms)
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(self.parts.loss.parameters(), self.algo.max_grad_norm)
        self.optimizer.step()
        if self.parts.target_updater is not None:
            self.parts.target_updater.step()
        self.updates += 1
        metrics = {term: float(output.get(term).detach()) for term in self.parts.loss_terms}
        metrics.update({key: float(output.get(key).float().mean()) for key in REPORTED if key in output.keys()})
        metrics["grad_norm"] = float(grad_norm)
        return metrics

    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {"updates": self.updates}
        if self.parts.loss is not None:
            state.update(loss=self.parts.loss.state_dict(), optimizer=self.optimizer.state_dict())
        if self.parts.exploration is not None:
            state["exploration"] = self.parts.exploration.state_dict()
        if hasattr(self.parts.target_updater, "counter"):
            state["target_counter"] = self.parts.target_updater.counter
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore learned state (weights, optimiser moments, counters) from a checkpoint; settings
        held in buffers (:data:`CONFIGURED_BUFFERS`) and the learning rate keep their configured values."""
        if self.parts.loss is not None:
            configured = {key: value.clone() for key, value in self.parts.loss.state_dict().items()
                          if key.rsplit(".", 1)[-1] in CONFIGURED_BUFFERS}
            self.parts.loss.load_state_dict({**state["loss"], **configured})
            learning_rates = [group["lr"] for group in self.optimizer.param_groups]
            self.optimizer.load_state_dict(state["optimizer"])
            for group, lr in zip(self.optimizer.param_groups, learning_rates):
                group["lr"] = lr
        self.updates = state["updates"]
        if self.parts.exploration is not None and "exploration" in state:
            # (the Trainer then sets ε from the resumed frame count: ε depends on nothing else)
            self.parts.exploration.load_state_dict(state["exploration"])
        if "target_counter" in state:
            self.parts.target_updater.counter = state["target_counter"]
