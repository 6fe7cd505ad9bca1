"""Every env family as other TorchRL-based code expects it (issue 31, part 3): ``group_map``,
``max_steps``, ``render(mode="rgb_array")``, ``state_format`` and the ``("stats", ...)`` counters
(``env.info_keys``), each on every family, with their bad-input paths and ``check_env_specs``.

RWARE, the continuous warehouse and MPE run here; Unity runs through mlagents-envs' real
``UnityEnvironment`` over the scripted scene of tests/unity_mock.py where the ``unity`` extra is
installed (else it skips); VMAS (TorchRL's own ``VmasEnv``, built by our family) where vmas is.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
import torch
from torchrl.envs import Compose, ExcludeTransform, RemoveEmptySpecs, TransformedEnv
from torchrl.envs.utils import MarlGroupMapType, check_env_specs

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.continuous import ContinuousWarehouseEnv
from warehouse_marl.envs.interop import StateFormat
from warehouse_marl.envs.keys import STATS
from warehouse_marl.envs.spec_info import find_group

OURS = ("rware", "continuous", "mpe", "unity")  # the families whose env classes are ours
FAMILIES = (*OURS, "vmas")


@contextlib.contextmanager
def open_env(family: str, *, num_envs: int = 2, limit: int | None = None, **kwargs):
    """An env of ``family`` (``limit``: its episode length, under the family's own name for it)."""
    if family == "rware":
        yield RwareEnv("tiny-2ag", num_envs=num_envs, seed=0, **({"max_steps": limit} if limit else {}), **kwargs)
    elif family == "continuous":
        yield ContinuousWarehouseEnv(num_envs=num_envs, seed=0, **({"max_steps": limit} if limit else {}), **kwargs)
    elif family == "mpe":
        pytest.importorskip("mpe2")
        from warehouse_marl.envs.mpe.env import MpeEnv

        env = MpeEnv("simple_spread", num_envs=num_envs, seed=0, **({"max_cycles": limit} if limit else {}),
                     **kwargs)
        yield env
        env.close()
    elif family == "unity":
        from warehouse_marl.envs.unity.env import import_mlagents

        try:
            import_mlagents()
        except ImportError as error:
            pytest.skip(f"needs the unity extra: {error}")
        import unity_mock

        from warehouse_marl.envs.unity import UnityWarehouseEnv

        with unity_mock.patched_unity(record_stats=True):
            env = UnityWarehouseEnv("mock-build", num_envs=num_envs, return_state=True, stats=["deliveries"],
                                    **({"max_steps": limit} if limit else {}), **kwargs)
            yield env
            env.close()
    else:
        pytest.importorskip("vmas")
        from warehouse_marl.envs.vmas import VmasFamily, VmasOverrides, VmasSettings

        settings = VmasSettings(name="vmas_navigation", overrides=VmasOverrides(max_steps=limit), **kwargs)
        yield VmasFamily(settings).make(num_envs, seed=0, device="cpu", state=False)


def agent_count(env) -> int:
    return env.full_action_spec[find_group(env), "action"].shape[1]


# ---------------------------------------------------------------------- group_map
@pytest.mark.parametrize("family", FAMILIES)
def test_group_map_is_torchrls_all_in_one_group_of_the_envs_agents(family):
    with open_env(family) as env:
        group_map = env.group_map
        (group,) = group_map
        names = group_map[group]
        assert group == find_group(env) == "agents"
        assert len(names) == agent_count(env) and len(set(names)) == len(names)
        assert group_map == MarlGroupMapType.ALL_IN_ONE_GROUP.get_group_map(names)
        if family in ("rware", "continuous", "mpe", "vmas"):  # VMAS's and mpe2's own naming
            assert names == [f"agent_{index}" for index in range(agent_count(env))]
        else:  # TorchRL's UnityMLAgentsWrapper names agents by their ML-Agents id
            assert names == sorted(names, key=lambda name: int(name.rsplit("_", 1)[1]))
        if family in OURS:  # (TorchRL's VmasEnv hands out its own dict)
            names.append("intruder")
            assert "intruder" not in env.group_map[group], "a caller's edit must not reach the env"


# ---------------------------------------------------------------------- max_steps
@pytest.mark.parametrize("family", FAMILIES)
def test_max_steps_is_the_episode_length(family):
    with open_env(family, limit=7) as env:
        assert env.max_steps == 7
        rollout = env.rollout(10, break_when_any_done=False)
        done = rollout["next", "done"][0, :, 0]
        assert done[:7].tolist() == [False] * 6 + [True], "the first episode ends at step max_steps"


@pytest.mark.parametrize("family", OURS)
def test_max_steps_is_read_only(family):
    with open_env(family, limit=7) as env, pytest.raises(AttributeError, match="max_steps is read-only: build a new"):
        env.max_steps = 3
    assert env.max_steps == 7


def test_rware_max_steps_follows_the_config_and_none_means_no_time_limit():
    assert RwareEnv("tiny-2ag").max_steps == 500  # rware's default episode
    env = RwareEnv("tiny-2ag", max_steps=None, max_inactivity_steps=9)
    assert env.max_steps is None and env.episode_limit == 9


# ---------------------------------------------------------------------- render(mode=...)
@pytest.mark.parametrize("family", ("rware", "continuous", "mpe", "vmas"))
def test_render_takes_gym_and_vmas_style_mode(family):
    with open_env(family) as env:
        env.reset()
        frame = env.render(mode="rgb_array")
        assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        if family != "vmas":  # ours: the mode is an alias of the default call
            np.testing.assert_array_equal(frame, env.render())


@pytest.mark.parametrize("family", OURS)
def test_render_refuses_another_mode_naming_the_valid_one(family):
    with open_env(family) as env:
        env.reset()
        with pytest.raises(ValueError, match=r"render mode 'human' is not supported.*valid choices: \['rgb_array'\]"):
            env.render(mode="human")


def test_unity_render_says_why_it_cannot_draw():
    with open_env("unity") as env, pytest.raises(NotImplementedError, match="vector observations only"):
        env.render(mode="rgb_array")


# ---------------------------------------------------------------------- state_format
@pytest.mark.parametrize("num_envs", [1, 3], ids=["one-env-path", "batched"])
def test_rware_flat_state_is_the_grid_flattened_to_float32(num_envs):
    grid_env = RwareEnv("tiny-2ag", num_envs=num_envs, seed=5)
    flat_env = RwareEnv("tiny-2ag", num_envs=num_envs, seed=5, state_format="flat")
    assert flat_env.state_format == StateFormat.flat and grid_env.state_format == StateFormat.grid
    spec = flat_env.observation_spec["state"]
    height, width = grid_env.layout.height, grid_env.layout.width
    assert spec.shape == (num_envs, 6 * height * width) and spec.dtype == torch.float32
    torch.manual_seed(0)
    grid_rollout = grid_env.rollout(20, break_when_any_done=False)
    torch.manual_seed(0)
    flat_rollout = flat_env.rollout(20, break_when_any_done=False)
    for key in ("state", ("next", "state")):
        grid, flat = grid_rollout[key], flat_rollout[key]
        assert grid.dtype == torch.uint8 and flat.dtype == torch.float32
        torch.testing.assert_close(flat, grid.flatten(-3).float(), rtol=0, atol=0)
        assert torch.equal(flat.view(*flat.shape[:2], 6, height, width).to(torch.uint8), grid)
    # everything else is the same rollout
    torch.testing.assert_close(flat_rollout.exclude("state", ("next", "state")),
                               grid_rollout.exclude("state", ("next", "state")), rtol=0, atol=0)
    assert torch.equal(flat_env.set_state(grid_env.get_state())["state"], grid_env.set_state(grid_env.get_state())
                       ["state"].flatten(1).float())
    check_env_specs(flat_env)


@pytest.mark.parametrize("family", OURS)
def test_flat_state_is_accepted_by_every_family_and_is_a_float32_vector(family):
    with open_env(family, state_format="flat") as env:
        assert env.state_format == StateFormat.flat
        spec = env.observation_spec["state"]
        assert spec.dtype == torch.float32 and len(spec.shape) == 2
        check_env_specs(env)
        assert env.reset()["state"].shape == spec.shape


@pytest.mark.parametrize("family", ("continuous", "mpe", "unity"))
def test_grid_state_is_refused_where_the_state_is_flat_already(family):
    with pytest.raises(ValueError, match=r"state_format='grid' is not available .* flat vector already; valid choices: "
                                         r"\['flat'\]"):
        with open_env(family, state_format="grid"):
            pass


@pytest.mark.parametrize("family", OURS)
def test_an_unknown_state_format_is_refused_naming_the_valid_ones(family):
    valid = r"\['grid', 'flat'\]" if family == "rware" else r"\['flat'\]"
    with pytest.raises(ValueError, match=rf"state_format='flatten' is not valid .*valid choices: {valid}"):
        with open_env(family, state_format="flatten"):
            pass


# ---------------------------------------------------------------------- the ("stats", ...) counters
@pytest.mark.parametrize("family", OURS)
def test_info_keys_name_the_counters_and_excluding_them_leaves_valid_specs(family):
    with open_env(family) as env:
        observation_keys = set(env.observation_spec.keys(True, True))
        expected = {key for key in observation_keys if key[0] == STATS} if family != "mpe" else set()
        assert set(env.info_keys) == expected and (family == "mpe" or expected), "every counter, nothing else"
        assert all(key in observation_keys for key in env.info_keys)
        model_inputs = [key for key in env.observation_keys if key not in env.info_keys]  # the documented recipe
        assert ("agents", "observation") in model_inputs and "state" in model_inputs
        assert not [key for key in model_inputs if isinstance(key, tuple) and key[0] == STATS]
        stripped = TransformedEnv(env, Compose(ExcludeTransform(*env.info_keys), RemoveEmptySpecs())) \
            if env.info_keys else env
        assert not [key for key in stripped.observation_spec.keys(True, True) if key[0] == STATS]
        check_env_specs(stripped)
        rollout = stripped.rollout(3)
        assert STATS not in rollout["next"].keys() and ("next", "agents", "observation") in rollout.keys(True)


@pytest.mark.parametrize("family", ("rware", "continuous"))
def test_the_counters_still_reach_the_trainers_keys(family):
    from warehouse_marl.envs.seam import make_family

    settings_class = {"rware": "warehouse_marl.envs.rware.family:RwareSettings",
                      "continuous": "warehouse_marl.envs.continuous.family:ContinuousSettings"}[family]
    module, name = settings_class.split(":")
    settings = getattr(__import__(module, fromlist=[name]), name)(name=family)
    built = make_family(settings)
    env = built.make(2, seed=0, device="cpu", state=True)
    assert built.present_stats(env) == built.stats == tuple(key for _, key in env.info_keys)
    rollout = env.rollout(4)
    for name in built.stats:
        assert rollout["next", STATS, name].shape == (2, 4, 1) and rollout["next", STATS, name].dtype == torch.int64


# ---------------------------------------------------------------------- env.state_format in the apps
def test_env_state_format_is_a_config_key_that_hydra_checks(tmp_path):
    from hydra.errors import ConfigCompositionException
    from training_app import compose_settings

    from warehouse_marl.envs.seam import make_family

    settings = compose_settings("env=easy_corridor", "env.state_format=flat", run_dir=tmp_path / "flat")
    assert settings.env.state_format is StateFormat.flat
    env = make_family(settings.env).make(2, seed=0, device="cpu", state=True)
    assert env.observation_spec["state"].dtype == torch.float32 and len(env.observation_spec["state"].shape) == 2
    assert compose_settings(run_dir=tmp_path / "default").env.state_format is StateFormat.grid  # RWARE's default
    with pytest.raises(ConfigCompositionException) as error:
        compose_settings("env.state_format=flatten", run_dir=tmp_path / "bad")
    assert "Invalid value 'flatten', expected one of [grid, flat]" in str(error.value.__cause__)
    continuous = compose_settings("env=continuous_warehouse", "env.state_format=grid", run_dir=tmp_path / "grid")
    with pytest.raises(ValueError, match=r"state_format='grid' is not available for continuous environments "
                                         r"\(env.state_format\).*valid choices: \['flat'\]"):
        make_family(continuous.env)


@pytest.mark.parametrize("algo, sizes", [
    ("qmix", ["algo.batch_size=32", "algo.num_envs=8", "algo.frames_per_batch=80"]),
    ("mappo", ["algo.num_envs=8", "algo.frames_per_batch=80", "algo.minibatch_size=40"]),
])
def test_our_mixer_and_critic_train_on_the_flat_state(algo, sizes, tmp_path):
    import csv

    from training_app import train_in_process

    final = train_in_process(f"algo={algo}", "env=easy_corridor", "env.state=native", "env.state_format=flat",
                             "train.total_frames=160", "train.log_interval=80", "train.eval_interval=160",
                             "train.eval_episodes=2", "train.checkpoint_interval=160", "train.progress_bar=false",
                             "train.gif=false", *sizes, run_dir=tmp_path)
    assert {"eval/team_return", "eval/deliveries", "eval/blocked_moves"} <= set(final), "the stats as before"
    with open(tmp_path / "metrics.csv", newline="") as handle:
        losses = [float(value) for row in csv.DictReader(handle) for key, value in row.items()
                  if key.startswith("loss/") and value]
    assert losses and all(np.isfinite(losses))
