"""The single-file examples (examples/*.py) run top to bottom and, at their default budgets, learn.

Each example's ``main(argv)`` is run in this process: on a tiny budget in the default tier (the
script works end to end: collect, update, print progress, evaluate greedily), and at its default
budget in the ``learning`` tier, where its greedy evaluation must be far above the untrained
policy's (the thresholds of tests/test_learning.py for the same corridor warehouse).
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
# tiny budgets: a few batches of a few warehouses
TINY = {"ippo_rware": ["--frames", "200", "--num-envs", "8", "--max-steps", "10", "--minibatch-size", "40",
                       "--eval-episodes", "4"],
        "qmix_rware": ["--frames", "200", "--num-envs", "8", "--max-steps", "10", "--batch-size", "32",
                       "--eval-episodes", "4"],
        "torchrl_qmix_external": ["--frames", "200", "--num-envs", "8", "--max-steps", "10", "--batch-size", "32",
                                  "--eval-episodes", "4"],
        "torchrl_mappo_external": ["--frames", "200", "--num-envs", "8", "--max-steps", "10", "--minibatch-size",
                                   "40", "--eval-episodes", "4"]}
LEARNED = {"ippo_rware": 2.0, "qmix_rware": 1.0, "torchrl_mappo_external": 2.0}  # greedy team return per 50-step episode; random play ~0.06


def load_example(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", sorted(TINY))
def test_example_runs_end_to_end_on_a_tiny_budget(name, capsys):
    result = load_example(name).main([*TINY[name], "--seed", "3"])
    output = capsys.readouterr().out
    batch = 8 * 10  # whole batches of 10 steps (IPPO: one 10-step episode) of 8 warehouses
    assert result["frames"] == math.ceil(int(TINY[name][1]) / batch) * batch
    assert f"frames {result['frames']:>9,} |" in output  # the last batch's progress line
    assert f"greedy team return {result['greedy_return']:.2f} per episode" in output
    assert 0 <= result["greedy_return"] <= 50 and 0 <= result["untrained_return"] <= 50


@pytest.mark.parametrize("name", sorted(TINY))
def test_example_rejects_an_unknown_flag(name, capsys):
    with pytest.raises(SystemExit) as exit_info:
        load_example(name).main(["--framez", "10"])
    assert exit_info.value.code == 2 and "--framez" in capsys.readouterr().err


@pytest.mark.learning
@pytest.mark.parametrize("name", sorted(LEARNED))
def test_example_learns_at_its_default_budget(name):
    result = load_example(name).main([])
    assert result["greedy_return"] >= LEARNED[name], f"{name}: greedy team return {result['greedy_return']:.2f}"
    assert result["greedy_return"] > 5 * max(result["untrained_return"], 0.1)


@pytest.mark.parametrize("name", ["torchrl_qmix_external", "torchrl_mappo_external"])
def test_the_external_examples_import_nothing_of_ours_but_the_env_constructor(name):
    import ast

    tree = ast.parse((EXAMPLES / f"{name}.py").read_text())
    ours = [(node.module, [alias.name for alias in node.names]) for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("warehouse_marl")]
    ours += [(alias.name, []) for node in ast.walk(tree) if isinstance(node, ast.Import)
             for alias in node.names if alias.name.startswith("warehouse_marl")]
    assert ours == [("warehouse_marl.envs", ["RwareEnv"])]
