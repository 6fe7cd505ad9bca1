"""Unity ML-Agents scenes behind the environment seam: ``conf/env/unity_warehouse.yaml``.

``warehouse-marl-train env=unity_warehouse env.file_name=<build>`` trains on a Unity build whose
agents have the Behavior Name ``env.task`` (``QMIXWarehouse``, the paper's scene, by default).
mlagents-envs is imported only when an env is built (the ``unity`` extra).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torchrl.envs import EnvBase

from warehouse_marl.envs.arguments import integer_at_least, non_negative_int, one_of
from warehouse_marl.envs.seam import EnvFamily, EnvSettings, register_family
from warehouse_marl.envs.unity.env import PAPER_MAX_STEPS, REWARD_SIGNALS  # env.py imports mlagents only when used


@dataclass
class UnitySettings(EnvSettings):
    """Where the Unity scene runs and how the adapter talks to it.

    Attributes:
        task: the Behavior Name of the agents to train (``Behavior Parameters`` in the scene).
        overrides: environment parameters (name -> float) sent to the scene through ML-Agents'
            ``EnvironmentParametersChannel`` (read there with ``Academy.Instance.EnvironmentParameters``).
        file_name: the Unity build (None: the Editor, which serves one copy: ``algo.num_envs=1``,
            ``train.eval_episodes=1``, and evaluation shares it with training).
        worker_id: ML-Agents worker id of the first copy; the training copies take ``worker_id ..
            worker_id + algo.num_envs - 1`` and the evaluation copies the next ``train.eval_episodes``.
        base_port: None for ML-Agents' default (5005 for builds, 5004 for the Editor); copy ``w``
            listens on ``base_port + w``.
        no_graphics: run builds headless (``-nographics -batchmode``).
        time_scale: Unity's ``Time.timeScale`` (20 as ML-Agents trains; 1 is real time).
        timeout_wait: seconds to wait for each build to connect.
        max_steps: decisions per episode (the adapter truncates there; evaluation runs this many).
        reward_signal: ``reward`` (the agents' own), ``group_reward`` (their group's) or ``both``.
        additional_args: extra command-line arguments for each build.
        log_folder: absolute folder for the builds' player logs (None: Unity's default place).
        max_copies: the most Unity processes the family launches in all (training, evaluation):
            a guard against the grid envs' batch sizes (``algo.num_envs=512``) launching hundreds.
        stats: keys the scene records with ``Academy.Instance.StatsRecorder`` (e.g. ``deliveries``,
            with ``StatAggregationMethod.Sum``) to log per episode as ``train/<name>``, ``eval/<name>``.
    """

    family: str = "unity"
    task: str = "QMIXWarehouse"
    state: str = "concat"
    overrides: dict[str, float] = field(default_factory=dict)
    file_name: str | None = None
    worker_id: int = 0
    base_port: int | None = None
    no_graphics: bool = True
    time_scale: float = 20.0
    timeout_wait: int = 60
    max_steps: int = PAPER_MAX_STEPS
    reward_signal: str = "both"
    additional_args: list[str] = field(default_factory=list)
    log_folder: str | None = None
    max_copies: int = 32
    stats: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        super().__post_init__()
        one_of("env.reward_signal", self.reward_signal, REWARD_SIGNALS)
        integer_at_least("env.max_steps", self.max_steps, 1)
        non_negative_int("env.worker_id", self.worker_id)
        integer_at_least("env.max_copies", self.max_copies, 1)


@register_family
class UnityFamily(EnvFamily):
    """A Unity ML-Agents scene through :class:`~warehouse_marl.envs.unity.env.UnityWarehouseEnv`.

    Every :meth:`make` launches its own copies on fresh worker ids (so the training and the
    evaluation envs never share a port), except with the Editor (``file_name=None``), which
    serves one copy: then the one connection is shared by every :meth:`make`.
    """

    name = "unity"
    settings_class = UnitySettings
    supports_action_mask = True  # the scene's own masks (WriteDiscreteActionMask)

    def __init__(self, settings: UnitySettings):
        super().__init__(settings)
        from warehouse_marl.envs.unity.env import import_mlagents

        import_mlagents()  # a missing or broken extra fails at start, naming the fix
        self.stats = tuple(settings.stats)  # this scene's statistics (the seam's per-family list)
        self._next_worker = settings.worker_id
        self._editor_env = None

    def make(self, num_envs: int, *, seed: int, device: torch.device | str, state: bool) -> EnvBase:
        from warehouse_marl.envs.unity.env import UnityWarehouseEnv

        settings = self.settings
        if settings.file_name is None:
            if num_envs != 1:
                raise ValueError(f"env.file_name=None connects to the Unity Editor, which serves one copy, but "
                                 f"{num_envs} were asked for: set algo.num_envs=1 and train.eval_episodes=1 "
                                 f"(or build the scene and set env.file_name to run several)")
            if self._editor_env is not None:
                return self._editor_env.share()
        launched = self._next_worker - settings.worker_id
        if launched + num_envs > settings.max_copies:
            raise ValueError(f"{num_envs} more Unity copies (after {launched}) would pass env.max_copies="
                             f"{settings.max_copies}: each copy is a Unity process, and the trainer launches "
                             f"algo.num_envs for training plus train.eval_episodes for evaluation. Lower those "
                             f"(conf/tuning/unity_warehouse_<algo>.yaml: 4 + 4) or raise env.max_copies")
        env = UnityWarehouseEnv(
            settings.file_name, behavior_name=settings.task, num_envs=num_envs, worker_id=self._next_worker,
            base_port=settings.base_port, seed=seed, no_graphics=settings.no_graphics,
            time_scale=settings.time_scale, timeout_wait=settings.timeout_wait, max_steps=settings.max_steps,
            reward_signal=settings.reward_signal, additional_args=list(settings.additional_args),
            log_folder=settings.log_folder, environment_parameters=dict(self.parameters),
            return_state=False, action_mask=settings.action_mask, stats=self.stats, device=str(device),
            state_format=settings.state_format)
        if settings.file_name is None:
            self._editor_env = env
        else:
            self._next_worker += num_envs
        return env

    def episode_limit(self) -> int:
        return self.settings.max_steps

    def shared_reward(self) -> bool:
        return self.settings.reward_signal == "group_reward"  # every agent is paid its group's reward

    def describe(self) -> str:
        where = self.settings.file_name or "the Unity Editor"
        return f"{self.settings.name} (unity behavior {self.settings.task} in {where})"
