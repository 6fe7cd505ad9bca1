"""Every algorithm learns the easy corridor warehouse (conf/env/easy_corridor.yaml).

Three shelves next to one goal, two agents, 50-step episodes: a uniformly random policy scores
about 0.06 deliveries per episode (measured in ``test_random_policy_scores_near_zero``); each
algorithm must reach a greedy team return far above that within a CI-sized budget.
"""

from __future__ import annotations

import csv

import pytest
from hydra import compose, initialize_config_module

from warehouse_marl.envs import RwareEnv
from warehouse_marl.training import Trainer, register_schemas, to_settings

register_schemas()

COMMON = ["env=easy_corridor", "logger=none", "train.progress_bar=false", "train.gif=false",
          "train.eval_episodes=64"]
# Budgets and settings for a fast learning signal on two CPU cores.
OFF_POLICY = ["algo.num_envs=32", "algo.frames_per_batch=320", "algo.batch_size=256", "algo.updates_per_batch=4",
              "algo.buffer_size=100000", "algo.lr=1e-3"]
LEARNING = {
    "ippo": (["algo.num_envs=64", "algo.frames_per_batch=6400", "algo.minibatch_size=3200", "algo.lr=1e-3"],
             400_000, 2.0),
    "mappo": (["algo.num_envs=64", "algo.frames_per_batch=6400", "algo.minibatch_size=3200", "algo.lr=1e-3"],
              400_000, 2.0),
    "qmix": (OFF_POLICY + ["algo.eps_anneal_frames=150000", "algo.target_update_interval=200"], 300_000, 1.0),
    "vdn": (OFF_POLICY + ["algo.eps_anneal_frames=150000", "algo.target_update_interval=200"], 300_000, 1.0),
    "iql": (OFF_POLICY + ["algo.eps_anneal_frames=150000", "algo.target_update_interval=200"], 400_000, 1.0),
    # MASAC with 1-step targets scored 0.50 at one torch thread and passed at two: another thread count
    # splits float sums differently (the q-loss differs in its 10th digit by 3,200 frames), the runs then
    # diverge, and 1-step soft targets learned this sparse reward too slowly for 300k frames to be sure.
    # 3-step targets carry a delivery back faster: at one thread the training return passes 1.0 by 120k
    # frames and greedy scores 13.97 at 300k. threads=1 (not auto, which follows the machine's load):
    # the same run on every machine.
    "masac": (OFF_POLICY + ["algo.n_steps=3", "threads=1"], 300_000, 1.0),
    "qmix-gru": (OFF_POLICY + ["model=gru", "algo.eps_anneal_frames=150000", "algo.target_update_interval=200",
                               "algo.seq_len=25", "algo.sequences_per_update=16"], 300_000, 1.0),
}


def make_trainer(algo: str, overrides: list[str], total_frames: int, run_dir, seed: int = 0) -> Trainer:
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=[
            f"algo={algo}", *COMMON, *overrides, f"train.total_frames={total_frames}",
            f"train.log_interval={max(total_frames // 10, 1)}", f"train.eval_interval={total_frames}",
            f"train.checkpoint_interval={total_frames}", f"seed={seed}", f"run_dir={run_dir}"])
    return Trainer(to_settings(cfg))


def test_random_policy_scores_near_zero():
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        cfg = compose(config_name="config", overrides=["env=easy_corridor"])
    overrides = {key: value for key, value in cfg.env.overrides.items() if value is not None}
    env = RwareEnv(cfg.env.task, num_envs=1024, seed=0, **overrides)
    rollout = env.rollout(50, break_when_any_done=False)
    assert rollout["next", "agents", "reward"].sum((1, 2, 3)).mean() < 0.15


@pytest.mark.learning
@pytest.mark.parametrize("algo", sorted(LEARNING))
def test_algorithm_learns(algo, tmp_path):
    overrides, frames, threshold = LEARNING[algo]
    trainer = make_trainer(algo.split("-")[0], overrides, frames, tmp_path)
    final = trainer.run()
    assert final["eval/team_return"] >= threshold, f"{algo} greedy team return {final['eval/team_return']:.2f}"


def _metrics_without_timing(run_dir, seed: int) -> list[dict[str, str]]:
    # A fixed thread count: threads=auto follows the machine's load, and float sums split over another
    # number of threads round differently, so only runs with the same count are bit-identical.
    make_trainer("qmix", LEARNING["qmix"][0] + ["threads=1"], 3200, run_dir, seed=seed).run()
    with open(run_dir / "metrics.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    timings = ("fps", "wall_time", "ms_per_step")  # clock readings: the only columns a seed does not fix
    return [{k: v for k, v in row.items() if not any(t in k for t in timings)} for row in rows]


def test_same_seed_gives_identical_metrics(tmp_path):
    first = _metrics_without_timing(tmp_path / "a", seed=3)
    second = _metrics_without_timing(tmp_path / "b", seed=3)
    other = _metrics_without_timing(tmp_path / "c", seed=4)
    assert len(first) >= 5 and first == second
    assert first != other, "a different seed must change the run"
