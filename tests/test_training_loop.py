"""The training loop in-process: metrics.csv (appended, read back with pandas), the slow-run warning,
the thread count re-checked at every log row, resume."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_module

from warehouse_marl.training import Trainer, load_checkpoint, register_schemas, to_settings
from warehouse_marl.training.metrics import MetricsTable, RunMetrics, read_metrics, slowdown_warning
from warehouse_marl.training.threads import available_cpus

register_schemas()

SHORT_RUN = ["env=easy_corridor", "algo=ippo", "algo.num_envs=16", "algo.frames_per_batch=320",
             "algo.minibatch_size=320", "train.total_frames=1280", "train.log_interval=320",
             "train.eval_interval=640", "train.eval_episodes=2", "train.eval_sampled=false",
             "train.checkpoint_interval=640", "train.progress_bar=false", "train.gif=false"]


@pytest.fixture
def keep_torch_threads():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def settings(run_dir: Path, *overrides: str):
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        return to_settings(compose(config_name="config", overrides=[f"run_dir={run_dir}", *SHORT_RUN, *overrides]))


# ---------------------------------------------------------------------------------------------- metrics.csv
def test_metrics_rows_are_appended_and_the_header_widens_when_a_column_appears(tmp_path):
    path = tmp_path / "metrics.csv"
    table = MetricsTable(path)
    table.append({"frames": 320, "train/fps": 1000.5, "train/updates": 4})
    table.append({"frames": 640, "train/fps": 900.25, "train/updates": 8})
    table.append({"frames": 640, "eval/team_return": 1.5})
    table.append({"frames": 960, "train/fps": 950.0, "train/updates": 12})
    assert path.read_text().splitlines() == [
        "frames,train/fps,train/updates,eval/team_return",
        "320,1000.5,4,", "640,900.25,8,", "640,,,1.5", "960,950.0,12,"]
    loaded = read_metrics(path)
    assert list(loaded["frames"]) == [320, 640, 640, 960] and loaded["frames"].dtype.kind == "i"
    assert loaded["eval/team_return"].dropna().tolist() == [1.5]


def test_a_resumed_table_drops_the_rows_after_the_checkpoint_and_keeps_the_others_as_written(tmp_path):
    path = tmp_path / "metrics.csv"
    first = MetricsTable(path)
    for frames in (320, 640, 960):
        first.append({"frames": frames, "train/fps": frames / 3, "train/updates": frames // 80})
    first.append({"frames": 960, "eval/team_return": 0.1})
    kept = path.read_text().splitlines()[:3]
    resumed = MetricsTable(path)
    resumed.truncate_after(640)
    resumed.append({"frames": 960, "train/fps": 7.0, "train/updates": 12})
    lines = path.read_text().splitlines()
    assert lines[:3] == kept and lines[0].endswith(",eval/team_return"), "earlier rows keep their text"
    assert lines[3:] == ["960,7.0,12,"]


def test_a_run_far_below_its_best_speed_warns_with_the_likely_cause(tmp_path):
    assert slowdown_warning(fps=400, best_fps=1000, cause="x") is None
    warning = slowdown_warning(fps=300, best_fps=1000, cause="other processes use 1.0 of the 2 cores")
    assert "300 frames/s, 30% of this run's best 1,000" in warning and "other processes use 1.0" in warning

    metrics = RunMetrics(tmp_path, 10_000, 0, [], progress_bar=False, slowdown_cause=lambda: "a busy core")
    for frames, fps in ((1, 50.0), (2, 1000.0), (3, 900.0)):  # the first row is warm-up: not a best
        metrics.log({"train/fps": fps}, frames)
        assert metrics.warning is None
    metrics.log({"train/fps": 200.0}, 4)
    assert "20% of this run's best 1,000" in metrics.warning and "a busy core" in metrics.warning
    metrics.log({"eval/team_return": 1.0}, 4)  # an evaluation row says nothing about speed
    assert metrics.warning is not None
    metrics.log({"train/fps": 800.0}, 5)
    assert metrics.warning is None
    metrics.close()


# ---------------------------------------------------------------------------------------------- the Trainer
def test_auto_threads_are_rechecked_at_every_log_row_of_a_real_run(tmp_path, keep_torch_threads):
    trainer = Trainer(settings(tmp_path / "run"))
    trainer.run()
    table = read_metrics(tmp_path / "run" / "metrics.csv")
    training_rows = table["train/fps"].notna().sum()
    assert training_rows == 4  # 1280 frames, a row every 320
    history = trainer.threads.history
    assert len(history) == 1 + training_rows, "one decision at the start, one per log row"
    assert all(1 <= threads <= available_cpus() for threads in history)
    assert torch.get_num_threads() == history[-1]
    assert load_checkpoint(tmp_path / "run" / "checkpoints" / "last.pt")["threads"] == history, "recorded"
    assert trainer.threads.busy_elsewhere is not None and trainer.threads.busy_elsewhere >= 0


def test_an_explicit_thread_count_holds_for_the_whole_run(tmp_path, keep_torch_threads):
    trainer = Trainer(settings(tmp_path / "run", "threads=1", "train.total_frames=640"))
    trainer.run()
    assert trainer.threads.history == [1, 1, 1]


def test_a_resumed_run_continues_its_metrics(tmp_path, keep_torch_threads):
    run_dir = tmp_path / "run"
    Trainer(settings(run_dir, "threads=1", "train.total_frames=640")).run()
    before = (run_dir / "metrics.csv").read_text().splitlines()
    final = Trainer(settings(run_dir, "threads=1", "train.total_frames=1280", "resume=true")).run()
    lines = (run_dir / "metrics.csv").read_text().splitlines()
    table = read_metrics(run_dir / "metrics.csv")
    # the rows up to the checkpoint (640 frames, its final evaluation included) stay as written; the
    # evaluation due at 640 (skipped then: the run ended there) comes at 960
    assert lines[:len(before)] == before
    assert list(table["frames"]) == [320, 640, 640, 960, 960, 1280, 1280]
    assert table["eval/team_return"].iloc[-1] == pytest.approx(final["eval/team_return"])
