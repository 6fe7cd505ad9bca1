"""The settings of a training run as plain dataclasses, with value checks (no Hydra needed).

:class:`TrainConfig` gathers one env family's settings (``warehouse_marl.envs.seam.EnvSettings``),
one algorithm's (:class:`PPOSettings`, :class:`ValueDecompositionSettings` or :class:`SACSettings`),
:class:`ModelSettings`, :class:`LoggerSettings` and :class:`TrainSettings`. Each runs its checks in
``__post_init__``, so a bad value fails with a message naming the key and the valid choices, whether
the settings come from Python or from the Hydra app (``warehouse_marl.training.config`` registers
these classes as the app's structured-config schemas).

Example (no Hydra)::

    from warehouse_marl.envs import FAMILIES
    env = FAMILIES["rware"].settings_class(task="tiny-2ag")  # each env family's own settings class
    config = TrainConfig(env=env, algo=PPOSettings(num_envs=16, frames_per_batch=320),
                         train=TrainSettings(total_frames=3200), run_dir="runs/ippo")
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from warehouse_marl.algorithms.base import check_reward, default_reward
from warehouse_marl.envs import families  # noqa: F401  (registers the env families and their schemas)
from warehouse_marl.envs.seam import EnvSettings
from warehouse_marl.training.metrics import LOGGERS


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if value is None or value <= 0:
            raise ValueError(f"{owner}.{name} must be > 0, got {value}")


def _choice(owner: str, name: str, value: Any, choices) -> None:
    if value not in choices:
        raise ValueError(f"{owner}.{name}={value!r} is not valid; valid choices: {sorted(choices)}")


@dataclass
class ModelSettings:
    name: str = "mlp"  # mlp, or gru (recurrent agents for qmix / vdn / iql)
    hidden: list[int] = field(default_factory=lambda: [64, 64])
    hidden_size: int = 64  # GRU units
    critic_hidden: list[int] = field(default_factory=lambda: [64, 64])
    activation: str = "relu"
    agent_id: bool = True

    def __post_init__(self) -> None:
        _choice("model", "name", self.name, {"mlp", "gru"})
        _positive("model", hidden_size=self.hidden_size)
        _choice("model", "activation", self.activation, {"relu", "tanh", "elu"})
        if not self.hidden or any(width <= 0 for width in list(self.hidden) + list(self.critic_hidden)):
            raise ValueError(f"model hidden widths must be positive, got {self.hidden} / {self.critic_hidden}")


@dataclass
class AlgoSettings:
    """Fields every algorithm has."""

    name: str = "ippo"
    lr: float = 5e-4
    optimizer: str = "adam"
    max_grad_norm: float = 10.0
    gamma: float = 0.99
    num_envs: int = 64  # warehouses stepped together by the collector
    frames_per_batch: int = 6400  # collected per iteration: num_envs x steps
    # What the agents are trained on: "team" (the env family's team reward; every agent gets it
    # unless a mixer regresses one team value) or "individual" (each agent's own reward).
    # None: the algorithm's default, team for qmix / vdn and individual for the others.
    reward: str | None = None

    def __post_init__(self) -> None:
        if self.reward is None:
            self.reward = default_reward(self.name)
        check_reward(self.name, self.reward)
        _positive("algo", lr=self.lr, max_grad_norm=self.max_grad_norm, frames_per_batch=self.frames_per_batch,
                  num_envs=self.num_envs)
        if self.frames_per_batch % self.num_envs:
            raise ValueError(f"algo.frames_per_batch={self.frames_per_batch} must be a multiple of "
                             f"algo.num_envs={self.num_envs} (every warehouse takes the same number of steps)")
        _choice("algo", "optimizer", self.optimizer, {"adam", "rmsprop"})
        if not 0 < self.gamma <= 1:
            raise ValueError(f"algo.gamma must be in (0, 1], got {self.gamma}")


@dataclass
class OffPolicySettings(AlgoSettings):
    buffer_size: int = 200_000  # transitions
    batch_size: int = 4096  # transitions per update
    updates_per_batch: int = 1
    warmup_frames: int = 0
    standardise_rewards: bool = False  # the paper: it "kills the sparse reward signal"
    loss_function: str = "l2"
    target_update: str = "hard"
    target_update_interval: int = 200  # updates, for hard updates
    target_tau: float = 0.005  # for soft updates
    # TD(0) targets over n steps (TorchRL's MultiStepTransform): r_t + ... + γ^(n-1) r_(t+n-1) + γ^n V(s_(t+n)).
    # Recurrent agents use algo.td_lambda along their replayed sequences instead.
    n_steps: int = 1
    # Transform every replayed transition by a random symmetry of the environment (rotations and
    # mirrors of MPE's planar tasks: EnvFamily.symmetry), which maps it onto an equally likely one;
    # environments without symmetries refuse it.
    symmetry_augmentation: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        _positive("algo", buffer_size=self.buffer_size, batch_size=self.batch_size,
                  updates_per_batch=self.updates_per_batch, target_update_interval=self.target_update_interval,
                  target_tau=self.target_tau, n_steps=self.n_steps)
        _choice("algo", "target_update", self.target_update, {"hard", "soft"})
        _choice("algo", "loss_function", self.loss_function, {"l1", "l2", "smooth_l1"})


@dataclass
class ValueDecompositionSettings(OffPolicySettings):
    name: str = "qmix"
    double_q: bool = True
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_anneal_frames: int = 50_000
    mixing_embed_dim: int = 32
    hypernet_layers: int = 2
    hypernet_embed: int = 64
    hypernet_shared_trunk: bool = False  # share the hypernetworks' first layer (faster, not EPyMARL's)
    # Recurrent agents (model=gru): sequences replayed instead of transitions.
    seq_len: int = 64  # steps per replayed sequence (episodes may start inside one)
    sequences_per_update: int = 32
    burn_in: int = 0  # leading steps that only warm the hidden state up
    stored_hidden: bool = True  # start from the hidden state stored at collection (else zeros)
    td_lambda: float = 0.0  # 0: TD(0) targets; in (0, 1]: TD(lambda) along the sequence
    # "anywhere": windows start at any stored step; "episode": only at an episode start or a multiple
    # of seq_len after one (windows tile episodes, as EPyMARL's whole-episode batches; no padding).
    window_starts: str = "anywhere"

    def __post_init__(self) -> None:
        super().__post_init__()
        _choice("algo", "name", self.name, {"qmix", "vdn", "iql"})
        _positive("algo", seq_len=self.seq_len, sequences_per_update=self.sequences_per_update)
        if not 0 <= self.burn_in < self.seq_len:
            raise ValueError(f"algo.burn_in must be in 0..seq_len-1 ({self.seq_len - 1}), got {self.burn_in}")
        if not 0 <= self.td_lambda <= 1:
            raise ValueError(f"algo.td_lambda must be in [0, 1], got {self.td_lambda}")
        _choice("algo", "hypernet_layers", self.hypernet_layers, {1, 2})
        _choice("algo", "window_starts", self.window_starts, {"anywhere", "episode"})
        if not 0 <= self.eps_end <= self.eps_start <= 1:
            raise ValueError(f"need 0 <= algo.eps_end <= algo.eps_start <= 1, got {self.eps_end}, {self.eps_start}")


@dataclass
class SACSettings(OffPolicySettings):
    name: str = "masac"
    # RWARE's rewards are sparse and small: a large initial temperature drowns them (the paper's
    # MASAC "learned nothing" with defaults); these values learn the easy corridor in 300k frames.
    alpha_init: float = 0.05
    target_entropy_weight: float = 0.2
    target_update: str = "soft"
    loss_function: str = "smooth_l1"
    # What the twin Q-networks read besides the agent's observation: "state" (the global state) or
    # "joint_actions" (the state and the other agents' actions, as the paper's MASAC critic) or
    # "local" (nothing: independent critics on the agent's own observation).
    critic: str = "state"

    def __post_init__(self) -> None:
        super().__post_init__()
        _choice("algo", "name", self.name, {"masac"})
        _choice("algo", "critic", self.critic, {"state", "joint_actions", "local"})


@dataclass
class PPOSettings(AlgoSettings):
    name: str = "ippo"
    epochs: int = 4
    minibatch_size: int = 4096
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.01
    # A linear anneal of the entropy bonus from entropy_coef (frame 0) to entropy_coef_end (frame
    # entropy_anneal_frames), then constant; None: entropy_coef throughout.
    entropy_coef_end: float | None = None
    entropy_anneal_frames: int = 0
    critic_coef: float = 1.0
    gae_lambda: float = 0.95
    # How advantages are scaled before the clipped objective (see algorithms/ppo.py), measured on
    # tiny-2ag in benchmarks/README.md ("IPPO stalls and advantage scaling"):
    # "batch" (default): standardised over the whole collected batch, unless the batch holds no reward;
    # "minibatch": standardised within every minibatch (TorchRL's normalize_advantage): stalled at zero
    #   reward on 2 of 4 seeds, the critic's noise blown up to unit size in batches without reward;
    # "running": divided by the running std of all value targets seen so far;
    # "percentile": divided by max(1, the EMA'd 5-95 % range of the value targets) (DreamerV3): never
    #   amplified; learns slowly with RWARE's small returns;
    # "none": used as computed.
    advantage_scaling: str = "batch"

    def __post_init__(self) -> None:
        super().__post_init__()
        _choice("algo", "name", self.name, {"ippo", "mappo"})
        _choice("algo", "advantage_scaling", self.advantage_scaling, {"minibatch", "batch", "running", "percentile", "none"})
        _positive("algo", epochs=self.epochs, minibatch_size=self.minibatch_size, clip_epsilon=self.clip_epsilon)
        if self.entropy_coef_end is not None:
            if self.entropy_coef_end < 0:
                raise ValueError(f"algo.entropy_coef_end must be >= 0 (or null for a constant bonus), got {self.entropy_coef_end}")
            if self.entropy_anneal_frames <= 0:
                raise ValueError("algo.entropy_coef_end needs algo.entropy_anneal_frames > 0 (the frames over which "
                                 f"the bonus goes from algo.entropy_coef to it), got {self.entropy_anneal_frames}")


@dataclass
class RandomSettings(AlgoSettings):
    """``algo=random``: uniform actions among the allowed ones; nothing is learned."""

    name: str = "random"

    def __post_init__(self) -> None:
        super().__post_init__()
        _choice("algo", "name", self.name, {"random"})


@dataclass
class WandbSettings:
    mode: str = "offline"
    project: str = "warehouse-marl"

    def __post_init__(self) -> None:
        _choice("logger.wandb", "mode", self.mode, {"offline", "online"})


@dataclass
class LoggerSettings:
    backends: list[str] = field(default_factory=lambda: ["csv"])
    wandb: WandbSettings = field(default_factory=WandbSettings)

    def __post_init__(self) -> None:
        for backend in self.backends:
            _choice("logger", "backends", backend, set(LOGGERS))


@dataclass
class TrainSettings:
    total_frames: int = 10_240_000
    log_interval: int = 256_000  # frames between log rows
    eval_interval: int = 1_024_000  # frames between greedy evaluations
    eval_episodes: int = 32
    # also evaluate a stochastic policy (PPO, SAC) with sampled actions, logged as eval_sampled/...
    eval_sampled: bool = True
    checkpoint_interval: int = 2_048_000  # frames between checkpoints
    keep_checkpoints: int = 3  # periodic checkpoints kept besides last.pt
    progress_bar: bool = True
    gif: bool = True  # write a greedy evaluation episode at the end
    # Stop this invocation after so many wall-clock minutes (None: no limit), then evaluate and
    # save as at the end: the run is cut short (fewer frames than total_frames, † in reports) with
    # an evaluation at the cut, and resume=true|auto continues it later. For a compute budget.
    stop_after_minutes: float | None = None

    def __post_init__(self) -> None:
        _positive("train", total_frames=self.total_frames, log_interval=self.log_interval,
                  eval_interval=self.eval_interval, eval_episodes=self.eval_episodes,
                  checkpoint_interval=self.checkpoint_interval)
        if self.stop_after_minutes is not None:  # null: no limit
            _positive("train", stop_after_minutes=self.stop_after_minutes)
        if self.keep_checkpoints < 0:
            raise ValueError(f"train.keep_checkpoints must be >= 0, got {self.keep_checkpoints}")


# ``study.protocol``: steps per RWARE episode. The paper ran EPyMARL's gymma default time limit of
# 100 steps; the EPyMARL benchmark and RWARE itself use 500.
PROTOCOL_EPISODE_STEPS = {"paper": 100, "standard": 500}


def protocol_episode_steps(protocol: str) -> int:
    """Episode length of ``study.protocol`` (``paper`` 100, ``standard`` 500); a ValueError names the choices."""
    if protocol not in PROTOCOL_EPISODE_STEPS:
        raise ValueError(f"study.protocol={protocol!r} is not valid; valid choices: {sorted(PROTOCOL_EPISODE_STEPS)}")
    return PROTOCOL_EPISODE_STEPS[protocol]


@dataclass
class StudySettings:
    """The study a run belongs to (``warehouse-marl-study NAME``), recorded in its ``config.yaml``.

    ``frames`` and ``seeds`` are the study's budget: a study's YAML sets ``train.total_frames:
    ${study.frames}`` (conf/study/paper.yaml), or leaves each run its tuned budget with ``frames: null``
    (conf/study/mpe.yaml); :class:`TrainConfig` refuses a ``frames`` its run does not train.
    ``protocol`` (``paper`` | ``standard``) is the RWARE episode length, None for studies on other
    families. The grid entry a run is, is its ``experiment`` (:attr:`TrainConfig.experiment`).
    """

    name: str = "study"
    frames: int | None = None
    seeds: int = 3
    protocol: str | None = None

    def __post_init__(self) -> None:
        _positive("study", seeds=self.seeds)
        if self.frames is not None:
            _positive("study", frames=self.frames)
        if self.protocol is not None:
            protocol_episode_steps(self.protocol)


@dataclass
class TrainConfig:
    env: Any = None  # one of the env families' schemas, chosen by the `env` group
    algo: Any = None  # one of the algorithm schemas, chosen by the `algo` group
    model: ModelSettings = field(default_factory=ModelSettings)
    logger: LoggerSettings = field(default_factory=LoggerSettings)
    train: TrainSettings = field(default_factory=TrainSettings)
    seed: int = 0
    device: str = "cpu"
    # true: continue this run directory's last checkpoint; a run dir / .pt path; "auto": skip a
    # finished run, resume an interrupted one, else start (see warehouse_marl.studies.prepare_run_dir)
    resume: Any = False
    run_dir: str = "."
    # torch threads of this run; None: torch's default (every core). conf/config.yaml derives it
    # from the Hydra launcher so that parallel jobs share the cores instead of oversubscribing them.
    threads: int | None = None
    experiment: str = "default"  # the experiment's name (conf/experiment/NAME.yaml), recorded for reports
    study: StudySettings | None = None  # set by warehouse-marl-study

    def __post_init__(self) -> None:
        if not isinstance(self.env, EnvSettings):
            raise ValueError("env must be chosen from the env config group (e.g. env=tiny_2ag)")
        if not self.env.name:
            self.env.name = self.env.task
        if not isinstance(self.algo, AlgoSettings):
            raise ValueError("algo must be chosen from the algo config group (e.g. algo=ippo)")
        if self.model.name == "gru" and not isinstance(self.algo, ValueDecompositionSettings):
            raise ValueError(f"model=gru is supported by qmix, vdn and iql; {self.algo.name} uses model=mlp")
        if not isinstance(self.resume, (bool, str)):
            raise ValueError(f"resume must be true/false or a path, got {self.resume!r}")
        if self.study is not None and self.study.frames not in (None, self.train.total_frames):
            # The study's directory is named by study.frames: a run training another budget would be
            # filed under the wrong one (and resume=auto would judge it by the wrong total).
            raise ValueError(f"study.frames={self.study.frames} but train.total_frames={self.train.total_frames}: "
                             "a study's runs train its budget; set train.total_frames to the same value "
                             "(conf/study/paper.yaml does, with train.total_frames: ${study.frames})")
        if self.threads is not None and self.threads <= 0:
            raise ValueError(f"threads must be a positive number of torch threads (or null for torch's default), "
                             f"got {self.threads}")


def algo_schema_for(name: str) -> type[AlgoSettings]:
    """The schema of algorithm ``name`` (to rebuild a config saved in a checkpoint)."""
    for schema, names in ((PPOSettings, ("ippo", "mappo")), (ValueDecompositionSettings, ("qmix", "vdn", "iql")),
                          (SACSettings, ("masac",)), (RandomSettings, ("random",))):
        if name in names:
            return schema
    raise ValueError(f"Unknown algorithm {name!r}")
