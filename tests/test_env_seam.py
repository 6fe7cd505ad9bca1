"""The environment seam: MPE (mpe2) and VMAS through TorchRL, specs read by EnvInfo, lossless replay."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs.utils import check_env_specs
from training_app import train_in_process

from warehouse_marl.envs import ConcatAgentObservations, EnvInfo, MultiAgentKeys, RwareEnv
from warehouse_marl.envs.mpe import MpeEnv, make_torchrl_mpe
from warehouse_marl.envs.mpe.env import make_parallel_env, wrap_with_torchrl
from warehouse_marl.evaluate import evaluate_checkpoint
from warehouse_marl.training.replay import Compactor, compact_dtype

SPREAD = {"N": 3, "local_ratio": 0.5, "max_cycles": 25}
ALGORITHMS = ("ippo", "mappo", "qmix", "vdn", "iql", "masac")
QUICK_MPE = ["env=mpe_simple_spread", "train.total_frames=400", "train.log_interval=200", "train.eval_interval=400",
             "train.eval_episodes=2", "train.checkpoint_interval=400", "train.progress_bar=false",
             "algo.num_envs=4", "algo.frames_per_batch=100"]
QUICK_ALGO = {"ippo": ["algo.minibatch_size=50"], "mappo": ["algo.minibatch_size=50"], "qmix": ["algo.batch_size=32"],
              "vdn": ["algo.batch_size=32"], "iql": ["algo.batch_size=32"], "masac": ["algo.batch_size=32"]}


# ---------------------------------------------------------------------------- MPE
@pytest.mark.parametrize("backend", ["batched", "torchrl"])
def test_mpe_env_specs(backend):
    env = MpeEnv("simple_spread", num_envs=3, seed=0, **SPREAD) if backend == "batched" else \
        make_torchrl_mpe("simple_spread", 3, seed=0, **SPREAD)
    check_env_specs(env)
    rollout = env.rollout(30, break_when_any_done=False)
    assert rollout["agents", "observation"].shape == (3, 30, 3, 18)
    assert rollout["state"].shape == (3, 30, 54)
    assert rollout["next", "agents", "reward"].shape == (3, 30, 3, 1)
    # The time limit is a truncation at step 25 (and auto-reset continues the batch).
    assert rollout["next", "truncated"][:, 24].all() and not rollout["next", "terminated"].any()
    info = EnvInfo.from_env(env)
    assert (info.group, info.n_agents, info.n_actions, info.obs_shape, info.state_shape) == \
        ("agents", 3, 5, (18,), (54,))
    assert info.per_agent_done and not info.action_mask


def test_batched_mpe_matches_torchrl_pettingzoo_wrapper():
    """Step for step, MpeEnv gives what TorchRL's own PettingZooWrapper gives for the same mpe2 env."""
    ours = MpeEnv("simple_spread", num_envs=1, seed=7, **SPREAD)
    theirs = wrap_with_torchrl(make_parallel_env("simple_spread", **SPREAD), seed=7)
    ours.reset()  # PettingZooWrapper(seed=7) resets once with the seed when built; match that reset
    a, b = ours.reset(), theirs.reset()
    torch.testing.assert_close(a["agents", "observation"][0], b["agents", "observation"])
    generator = torch.Generator().manual_seed(0)
    for step in range(60):  # crosses two episode ends
        actions = torch.randint(0, 5, (3,), generator=generator)
        a["agents", "action"] = actions[None]
        b["agents", "action"] = actions
        a_step, a = ours.step_and_maybe_reset(a)
        b_step, b = theirs.step_and_maybe_reset(b)
        for key in (("agents", "observation"), ("agents", "reward"), ("agents", "done"), ("done",), ("truncated",),
                    ("state",)):
            torch.testing.assert_close(a_step[("next",) + key][0], b_step[("next",) + key],
                                       msg=f"{key} differs at step {step}")
        torch.testing.assert_close(a["agents", "observation"][0], b["agents", "observation"])


def test_mpe_bad_input_names_the_choices():
    with pytest.raises(ValueError, match="unknown MPE task 'simple_sprad'.*simple_spread"):
        MpeEnv("simple_sprad")
    with pytest.raises(ValueError, match=r"no parameter\(s\) \['n_landmarks'\]; valid parameters: \['N'"):
        MpeEnv("simple_spread", n_landmarks=3)
    with pytest.raises(ValueError, match="agents of different kinds"):
        MpeEnv("simple_speaker_listener")
    env = MpeEnv("simple_spread", num_envs=2, **SPREAD)
    td = env.reset()
    td["agents", "action"] = torch.zeros(2, 3)
    with pytest.raises(ValueError, match=r"integer indices of shape \[2, 3\]"):
        env._step(td)


def test_mpe_renders_without_a_display():
    env = MpeEnv("simple_spread", num_envs=2, **SPREAD)
    env.reset()
    frame = env.render(1)
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype.name == "uint8" and frame.std() > 0


# ---------------------------------------------------------------------------- EnvInfo and the state
def test_env_info_refuses_what_training_cannot_use():
    with pytest.raises(ValueError, match="tensor observations.*flattened"):
        EnvInfo.from_env(RwareEnv("tiny-2ag", observation_type="dict"))
    info = EnvInfo.from_env(RwareEnv("tiny-2ag", include_state=False, action_mask=True))
    assert info.state_shape is None and info.action_mask and not info.per_agent_done


def test_concatenated_observations_as_state():
    from torchrl.envs import TransformedEnv

    env = TransformedEnv(RwareEnv("tiny-2ag", num_envs=4, include_state=False), ConcatAgentObservations(MultiAgentKeys()))
    check_env_specs(env)
    td = env.rollout(5)
    torch.testing.assert_close(td["state"], td["agents", "observation"].flatten(-2))
    assert EnvInfo.from_env(env).state_shape == (2 * 71,)


# ---------------------------------------------------------------------------- compact replay
def _info(obs_spec) -> EnvInfo:
    return EnvInfo(keys=MultiAgentKeys(), n_agents=2, n_actions=5, obs_shape=(3,), obs_dtype=obs_spec.dtype,
                   state_shape=None, state_dtype=None, action_mask=False, per_agent_done=False,
                   device=torch.device("cpu"))


def _batch(values: torch.Tensor) -> TensorDict:
    agents = TensorDict({"observation": values}, batch_size=values.shape[:3])
    return TensorDict({"agents": agents, "next": {"agents": agents.clone()}}, batch_size=values.shape[:2])


def test_compaction_follows_the_spec_and_refuses_a_lossy_cast():
    bounded = Bounded(0.0, 10.0, shape=(4, 2, 3))
    spec = Composite({"agents": Composite({"observation": bounded}, shape=(4, 2))}, shape=(4,))
    assert compact_dtype(bounded, integer_valued=True) == torch.uint8
    assert compact_dtype(bounded, integer_valued=False) == torch.float32
    assert compact_dtype(Unbounded(shape=(4, 2, 3)), integer_valued=True) == torch.float32
    assert compact_dtype(Bounded(0.0, 300.0, shape=(4, 2, 3)), integer_valued=True) == torch.float32
    compact = Compactor(_info(bounded), spec, integer_valued=True)
    integers = torch.randint(0, 11, (4, 5, 2, 3)).float()
    stored = compact(_batch(integers))
    assert stored["agents", "observation"].dtype == torch.uint8
    torch.testing.assert_close(stored["agents", "observation"].float(), integers.reshape(20, 2, 3))
    floats = integers + 0.25
    with pytest.raises(ValueError, match=r"cannot store \('agents', 'observation'\) as torch.uint8 without loss"):
        compact(_batch(floats))
    keep = Compactor(_info(bounded), spec, integer_valued=False)(_batch(floats))
    assert keep["agents", "observation"].dtype == torch.float32


def test_rware_replay_is_compact_and_mpe_replay_is_not():
    from warehouse_marl.envs.mpe.family import MpeFamily, MpeSettings
    from warehouse_marl.envs.rware.family import RwareFamily, RwareSettings

    rware = RwareFamily(RwareSettings(name="tiny", task="tiny-2ag"))
    env = rware.make(4, seed=0, device="cpu", state=True)
    compact = Compactor(EnvInfo.from_env(env), env.observation_spec, rware.integer_observations())
    stored = compact(env.rollout(3, break_when_any_done=False))
    assert stored["agents", "observation"].dtype == torch.uint8 and stored["state"].dtype == torch.uint8
    mpe = MpeFamily(MpeSettings(name="spread", task="simple_spread"))
    env = mpe.make(2, seed=0, device="cpu", state=True)
    stored = Compactor(EnvInfo.from_env(env), env.observation_spec, mpe.integer_observations())(env.rollout(3))
    assert stored["agents", "observation"].dtype == torch.float32


# ---------------------------------------------------------------------------- training on MPE (in process)
@pytest.mark.parametrize("algo", ALGORITHMS)
def test_every_algorithm_trains_on_mpe(algo, tmp_path, capsys):
    run_dir = tmp_path / algo
    train_in_process(f"algo={algo}", *QUICK_MPE, *QUICK_ALGO[algo], run_dir=run_dir)
    assert f"{algo} on mpe_simple_spread (mpe simple_spread" in capsys.readouterr().out  # the app's closing line
    for name in ("config.yaml", "metrics.csv", "checkpoints/last.pt", "eval_episode.gif", "learning_curve.png"):
        assert (run_dir / name).is_file(), name
    text = (run_dir / "metrics.csv").read_text()
    assert "eval/team_return" in text and "eval/agent_return" in text and "deliveries" not in text
    if algo == "masac":  # the evaluation app rebuilds an MPE run from its checkpoint
        results = evaluate_checkpoint(run_dir, episodes=3, gif=str(tmp_path / "eval.gif"))
        assert "eval/agent_return" in results and (tmp_path / "eval.gif").is_file()


@pytest.mark.parametrize("critic", ["joint_actions", "local"])
def test_masac_with_another_critic_trains_and_evaluates(critic, tmp_path):
    run_dir = tmp_path / critic
    train_in_process("algo=masac", f"algo.critic={critic}", *QUICK_MPE, *QUICK_ALGO["masac"], run_dir=run_dir)
    assert "eval/agent_return" in evaluate_checkpoint(run_dir, episodes=3, gif="none")


def test_mpe_with_gru_agents(tmp_path):
    train_in_process("algo=qmix", "model=gru", "algo.seq_len=25", "algo.sequences_per_update=4", *QUICK_MPE,
          run_dir=tmp_path / "gru")


def test_an_env_without_state_refuses_qmix_and_trains_ippo(tmp_path):
    with pytest.raises(SystemExit, match="qmix needs a global 'state'") as refused:
        train_in_process("algo=qmix", "env.state=none", *QUICK_MPE, *QUICK_ALGO["qmix"], run_dir=tmp_path / "q")
    assert "env.state=concat" in str(refused.value)
    train_in_process("algo=ippo", "env.state=none", *QUICK_MPE, *QUICK_ALGO["ippo"], run_dir=tmp_path / "i")
    train_in_process("algo=qmix", "env.state=concat", *QUICK_MPE, *QUICK_ALGO["qmix"], run_dir=tmp_path / "c")


def test_masac_needs_a_state_only_with_a_centralised_critic(tmp_path):
    with pytest.raises(SystemExit, match="masac needs a global 'state'") as refused:
        train_in_process("algo=masac", "algo.critic=state", "env.state=none", *QUICK_MPE, *QUICK_ALGO["masac"],
              run_dir=tmp_path / "state")
    assert "algo.critic=local" in str(refused.value)
    run_dir = tmp_path / "local"
    train_in_process("algo=masac", "algo.critic=local", "env.state=none", *QUICK_MPE, *QUICK_ALGO["masac"], run_dir=run_dir)
    assert (run_dir / "checkpoints" / "last.pt").is_file()


# The references that learn nothing are written for one env family by design (issue 29): the centralised
# planner (algo=planner) plans under RWARE's rules, the straight-line script (algo=scripted) steers in the
# continuous warehouse. They are the only modules that may know a family; the training loop and every
# learning algorithm may not.
FAMILY_SPECIFIC = {"planner.py": "rware", "planning.py": "rware", "scripted.py": "continuous"}


def test_no_training_or_algorithm_module_names_an_env_family():
    root = Path(__file__).resolve().parents[1] / "warehouse_marl"
    families = sorted(path.parent.name for path in (root / "envs").glob("*/__init__.py"))
    assert {"rware", "continuous"} <= set(families)
    for folder in ("training", "algorithms"):
        for path in (root / folder).glob("*.py"):
            text = path.read_text()
            for family in families:
                if folder == "algorithms" and FAMILY_SPECIFIC.get(path.name) == family:
                    continue
                assert f"envs.{family}" not in text, f"{folder}/{path.name} reaches into envs.{family}"
            assert "RwareEnv" not in text or FAMILY_SPECIFIC.get(path.name) == "rware", f"{path.name} names RwareEnv"


# ---------------------------------------------------------------------------- VMAS
def test_vmas_through_the_seam(tmp_path):
    pytest.importorskip("vmas")
    from warehouse_marl.envs.vmas import VmasFamily, VmasSettings

    family = VmasFamily(VmasSettings(name="nav", task="navigation"))
    env = family.make(8, seed=0, device="cpu", state=False)
    info = EnvInfo.from_env(env)
    assert info.group == "agents" and info.n_actions == 9 and info.state_shape is None
    for algo in ("ippo", "qmix"):
        train_in_process(f"algo={algo}", "env=vmas_navigation", *QUICK_MPE[1:], *QUICK_ALGO[algo], "algo.num_envs=4",
              run_dir=tmp_path / algo)
    with pytest.raises(ValueError, match="unknown VMAS scenario 'navigatoin'"):
        VmasFamily(VmasSettings(name="x", task="navigatoin"))


@pytest.mark.learning
def test_masac_learns_simple_spread(tmp_path):
    """MASAC beats random play on simple_spread within a CI budget.

    Random play scores about -81 per episode (benchmarks/mpe_references.py, 200 episodes) and a
    constant action about -114; 100 greedy evaluation episodes have a standard error of ~2.
    """
    final = train_in_process("env=mpe_simple_spread", "algo=masac", "train.total_frames=12000",
                             "train.eval_interval=12000", "train.gif=false", "train.progress_bar=false",
                             run_dir=tmp_path / "masac")["eval/team_return"]
    assert final > -72, f"MASAC greedy team return {final:.1f} after 12k steps (random: -81)"


def test_team_reward_counts_a_shared_delivery_once():
    from warehouse_marl.envs.rware.family import RwareFamily, RwareOverrides, RwareSettings

    reward = torch.tensor([[[1.0], [1.0]]])  # one delivery paid to both agents
    shared = RwareFamily(RwareSettings(name="g", task="tiny-2ag", overrides=RwareOverrides(reward_type="global")))
    assert shared.team_reward(reward).item() == 1.0
    individual = RwareFamily(RwareSettings(name="i", task="tiny-2ag"))
    assert individual.team_reward(torch.tensor([[[1.0], [0.0]]])).item() == 1.0
    two_stage = RwareFamily(RwareSettings(name="t", task="tiny-2ag", overrides=RwareOverrides(reward_type="two_stage")))
    assert two_stage.team_reward(torch.tensor([[[0.5], [0.5]]])).item() == 1.0


def test_families_refuse_what_they_cannot_do():
    from warehouse_marl.envs.mpe.family import MpeFamily, MpeSettings

    with pytest.raises(ValueError, match="no action masks: set env.action_mask=false"):
        MpeFamily(MpeSettings(name="m", task="simple_spread", action_mask=True))
    with pytest.raises(ValueError, match="env.state='nowhere' is not valid; valid choices"):
        MpeSettings(name="m", task="simple_spread", state="nowhere")
    with pytest.raises(ValueError, match="unknown MPE task 'simple_sprad'"):
        MpeFamily(MpeSettings(name="m", task="simple_sprad"))
    pytest.importorskip("vmas")
    from warehouse_marl.envs.vmas import VmasFamily, VmasSettings

    with pytest.raises(ValueError, match="no native global state: use env.state=concat"):
        VmasFamily(VmasSettings(name="v", task="navigation", state="native"))
