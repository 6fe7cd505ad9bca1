"""Experiment presets compose into valid settings for the algorithms and models they name."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module

from warehouse_marl.training import register_schemas, to_settings

register_schemas()


def settings(*overrides: str):
    with initialize_config_module(config_module="warehouse_marl.conf", version_base="1.3"):
        return to_settings(compose(config_name="config", overrides=["run_dir=/tmp/unused", *overrides]))


@pytest.mark.parametrize("model", ["mlp", "gru"])
@pytest.mark.parametrize("algo", ["qmix", "vdn", "iql"])
def test_paper_presets_differ_in_the_epsilon_schedule(algo, model):
    default = settings(f"algo={algo}", f"model={model}", "experiment=paper_default")
    optimized = settings(f"algo={algo}", f"model={model}", "experiment=paper_optimized")
    assert (default.algo.eps_anneal_frames, optimized.algo.eps_anneal_frames) == (50_000, 5_000_000)
    assert (default.train.total_frames, optimized.train.total_frames) == (2_000_000, 20_000_000)
    # 32 episodes of 500 steps per update in the default preset, for transitions and for sequences.
    assert default.algo.batch_size == default.algo.seq_len * default.algo.sequences_per_update == 16_000
    assert default.algo.lr == optimized.algo.lr == 5e-4


def test_fast_recurrent_qmix_preset_selects_its_algorithm_and_model():
    config = settings("experiment=qmix_gru_fast")
    assert (config.algo.name, config.model.name) == ("qmix", "gru")
    assert config.algo.td_lambda == 0.8 and config.algo.eps_anneal_frames == 2_000_000


def test_value_decomposition_preset_with_an_actor_critic_algorithm_names_the_bad_key():
    with pytest.raises(Exception, match="batch_size.* not in .PPOSettings"):
        settings("algo=ippo", "experiment=paper_default")


@pytest.mark.parametrize(("overrides", "mask"), [
    (("algo=ippo",), True),  # the main job
    (("algo=mappo",), True),
    (("algo=ippo", "variant=ippo"), True),  # a study's grid entry
    (("algo=ippo", "env=small_4ag"), False),  # measured on tiny-2ag only
    (("algo=qmix",), False),
    (("algo=ippo", "env.action_mask=false"), False),  # the command line wins
])
def test_ppo_on_tiny_2ag_gets_the_action_mask_it_was_measured_with(overrides, mask):
    assert settings(*overrides).env.action_mask is mask
