"""benchmarks/shelf_handling.py: its shares and counts agree with the warehouse's own statistics."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch
from torchrl.envs.utils import ExplorationType

from warehouse_marl.envs import RwareEnv

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "shelf_handling.py"
spec = importlib.util.spec_from_file_location("shelf_handling", SCRIPT)
shelf_handling = importlib.util.module_from_spec(spec)
spec.loader.exec_module(shelf_handling)


def constant(action: int | None):
    def policy(td):
        shape = td.get(("agents", "observation")).shape[:2]
        chosen = torch.randint(0, 5, shape) if action is None else torch.full(shape, action)
        td.set(("agents", "action"), chosen)
        return td
    return policy


def test_agents_that_never_toggle_stay_empty():
    env = RwareEnv("tiny-2ag", num_envs=4, seed=0)
    row = shelf_handling.shelf_handling(constant(1), env, 100, ExplorationType.DETERMINISTIC)
    assert row["empty"] == 1.0 and row["pick-ups"] == row["put-downs"] == row["deliveries"] == 0.0


def test_random_play_counts_are_consistent():
    torch.manual_seed(0)
    env = RwareEnv("tiny-2ag", num_envs=64, seed=0)
    row = shelf_handling.shelf_handling(constant(None), env, 500, ExplorationType.RANDOM)
    assert row["empty"] + row["carrying requested"] + row["carrying unrequested"] == pytest.approx(1.0)
    assert row["pick-ups"] > 0  # random play toggles under shelves
    # A shelf is put down only after it was picked up, and delivered only while carried.
    assert row["put-downs"] <= row["pick-ups"] and row["deliveries"] <= row["pick-ups"]


def test_another_environment_family_is_refused():
    class NotAWarehouse:  # an env without the warehouse state
        def reset(self):
            return None
    with pytest.raises(SystemExit, match="not an RWARE environment"):
        shelf_handling.shelf_handling(constant(0), NotAWarehouse(), 1, ExplorationType.RANDOM)
