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

# The algorithms' settings live with their algorithms; re-exported here, their historical home.
from warehouse_marl.algorithms import (  # noqa: F401
    AlgoSettings,
    OffPolicySettings,
    PPOSettings,
    RandomSettings,
    SACSettings,
    ValueDecompositionSettings,
)
from warehouse_marl.algorithms.base import Choice, check_model, get_algorithm
from warehouse_marl.algorithms.settings import check_positive, to_choice
from warehouse_marl.envs import families  # noqa: F401  (registers the env families and their schemas)
from warehouse_marl.envs.seam import EnvSettings
from warehouse_marl.modules.agents import ACTIVATIONS
from warehouse_marl.training.metrics import LOGGERS
from warehouse_marl.training.threads import check_threads_setting


class ModelName(Choice):
    """``model.name``: feed-forward agents, or recurrent ones (qmix / vdn / iql)."""

    mlp = "mlp"
    gru = "gru"


# ``model.activation`` and ``logger.backends``: built from the tables that use them, so that a name
# added there is a valid choice here.
Activation = Choice("Activation", [(name, name) for name in ACTIVATIONS])
Activation.__doc__ = "``model.activation``: the hidden layers' activation (``modules.agents.ACTIVATIONS``)."
LoggerBackend = Choice("LoggerBackend", [(name, name) for name in LOGGERS])
LoggerBackend.__doc__ = "``logger.backends``: where metrics go besides metrics.csv (``training.metrics.LOGGERS``)."


class WandbMode(Choice):
    """``logger.wandb.mode``: wandb writes files under the run directory, or syncs to its server."""

    offline = "offline"
    online = "online"


class Communication(Choice):
    """``model.comm``: learned communication between the agents (``none``, or ``tarmac``: targeted
    soft-attention messages, warehouse_marl.modules.communication)."""

    none = "none"
    tarmac = "tarmac"


@dataclass
class ModelSettings:
    name: ModelName = ModelName.mlp  # mlp, or gru (recurrent agents for qmix / vdn / iql)
    hidden: list[int] = field(default_factory=lambda: [64, 64])
    hidden_size: int = 64  # GRU units
    critic_hidden: list[int] = field(default_factory=lambda: [64, 64])
    activation: Activation = Activation.relu
    agent_id: bool = True
    # Learned communication in the agents' network (the PPO actors, the value-decomposition agents):
    # comm_rounds exchanges per step of comm_dim-wide messages and keys, heard within comm_radius
    # (Chebyshev, in the env's position units; None: every agent hears every other).
    comm: Communication = Communication.none
    comm_rounds: int = 1
    comm_radius: float | None = None
    comm_dim: int = 32

    def __post_init__(self) -> None:
        self.name = to_choice("model", "name", self.name, ModelName)
        self.comm = to_choice("model", "comm", self.comm, Communication)
        check_positive("model", comm_rounds=self.comm_rounds, comm_dim=self.comm_dim)
        if self.comm_radius is not None:
            if self.comm == Communication.none:
                raise ValueError(f"model.comm_radius={self.comm_radius} needs model.comm=tarmac (model.comm is none)")
            if self.comm_radius < 0:
                raise ValueError(f"model.comm_radius must be >= 0 (or null: every agent hears every other), "
                                 f"got {self.comm_radius}")
        check_positive("model", hidden_size=self.hidden_size)
        self.activation = to_choice("model", "activation", self.activation, Activation)
        if not self.hidden or any(width <= 0 for width in list(self.hidden) + list(self.critic_hidden)):
            raise ValueError(f"model hidden widths must be positive, got {self.hidden} / {self.critic_hidden}")


@dataclass
class WandbSettings:
    mode: WandbMode = WandbMode.offline
    project: str = "warehouse-marl"

    def __post_init__(self) -> None:
        self.mode = to_choice("logger.wandb", "mode", self.mode, WandbMode)


@dataclass
class LoggerSettings:
    backends: list[LoggerBackend] = field(default_factory=lambda: [LoggerBackend.csv])
    wandb: WandbSettings = field(default_factory=WandbSettings)

    def __post_init__(self) -> None:
        self.backends = [to_choice("logger", "backends", backend, LoggerBackend) for backend in self.backends]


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
        check_positive("train", total_frames=self.total_frames, log_interval=self.log_interval,
                  eval_interval=self.eval_interval, eval_episodes=self.eval_episodes,
                  checkpoint_interval=self.checkpoint_interval)
        if self.stop_after_minutes is not None:  # null: no limit
            check_positive("train", stop_after_minutes=self.stop_after_minutes)
        if self.keep_checkpoints < 0:
            raise ValueError(f"train.keep_checkpoints must be >= 0, got {self.keep_checkpoints}")


# ``study.protocol``: steps per RWARE episode. The paper ran EPyMARL's gymma default time limit of
# 100 steps; the EPyMARL benchmark and RWARE itself use 500.
PROTOCOL_EPISODE_STEPS = {"paper": 100, "standard": 500}
Protocol = Choice("Protocol", [(name, name) for name in PROTOCOL_EPISODE_STEPS])
Protocol.__doc__ = "``study.protocol``: the RWARE episode length of a study (``PROTOCOL_EPISODE_STEPS``)."


def protocol_episode_steps(protocol: str) -> int:
    """Episode length of ``study.protocol`` (``paper`` 100, ``standard`` 500); a ValueError names the choices."""
    return PROTOCOL_EPISODE_STEPS[to_choice("study", "protocol", protocol, Protocol)]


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
    protocol: Protocol | None = None
    # Budgets that differ by env (conf/study/scale.yaml): frames per run by env name, frames per run by
    # algorithm name where a method's budget does not depend on the env (random, the planner: they learn
    # nothing), and a factor on both (a quick look at the whole grid: study.budget_scale=0.001). The
    # study's YAML reads them into train.total_frames through the ``study_budget`` resolver.
    budgets: dict[str, int] | None = None
    fixed_budgets: dict[str, int] | None = None
    budget_scale: float = 1.0
    # A study made of several grids (experiments x envs each; warehouse_marl.studies runs one Hydra multirun
    # per section): section name -> {"experiment": [...], "env": [...], "overrides": [...]}; ``section`` is
    # the one this run belongs to.
    sections: dict[str, Any] | None = None
    section: str | None = None

    def __post_init__(self) -> None:
        check_positive("study", seeds=self.seeds, budget_scale=self.budget_scale)
        if self.frames is not None:
            check_positive("study", frames=self.frames)
        for name, table in (("budgets", self.budgets), ("fixed_budgets", self.fixed_budgets)):
            for key, value in (table or {}).items():
                check_positive(f"study.{name}", **{key: value})
        if self.protocol is not None:
            self.protocol = to_choice("study", "protocol", self.protocol, Protocol)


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
    # torch threads of this run: "auto" (the cores this process may use, its share when a Hydra
    # launcher runs jobs side by side, less the cores other processes keep busy; re-checked at every
    # log interval: warehouse_marl.training.threads), a positive int, or None (torch's default).
    threads: int | str | None = "auto"
    experiment: str = "default"  # the experiment's name (conf/experiment/NAME.yaml), recorded for reports
    study: StudySettings | None = None  # set by warehouse-marl-study

    def __post_init__(self) -> None:
        if not isinstance(self.env, EnvSettings):
            raise ValueError("env must be chosen from the env config group (e.g. env=tiny_2ag)")
        if not self.env.name:
            self.env.name = self.env.task
        if not isinstance(self.algo, AlgoSettings):
            raise ValueError("algo must be chosen from the algo config group (e.g. algo=ippo)")
        check_model(self.algo.name, self.model.name)  # model=gru needs an algorithm with recurrent agents
        if not isinstance(self.resume, (bool, str)):
            raise ValueError(f"resume must be true/false or a path, got {self.resume!r}")
        if self.study is not None and self.study.frames not in (None, self.train.total_frames):
            # The study's directory is named by study.frames: a run training another budget would be
            # filed under the wrong one (and resume=auto would judge it by the wrong total).
            raise ValueError(f"study.frames={self.study.frames} but train.total_frames={self.train.total_frames}: "
                             "a study's runs train its budget; set train.total_frames to the same value "
                             "(conf/study/paper.yaml does, with train.total_frames: ${study.frames})")
        check_threads_setting(self.threads)


def algo_schema_for(name: str) -> type[AlgoSettings]:
    """The settings class of the registered algorithm ``name`` (to rebuild a config saved in a
    checkpoint); a ValueError lists the registered names."""
    return get_algorithm(name).settings_class
