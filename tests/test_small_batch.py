"""Small batches: the one-warehouse step on Python ints (envs/rware/one_env.py) against the reference and
against the batched tensor step it stands in for at ``num_envs=1``, and the TorchRL step pass the
batched envs skip."""

import numpy as np
import pytest
import torch
from rware_reference import PARITY_CASES, TOGGLE_HEAVY, run_parity
from tensordict import TensorDict
from torchrl.envs import EnvBase

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs.continuous import ContinuousWarehouseEnv
from warehouse_marl.envs.rware import rware_env

OPEN_LAYOUT = """
x....
.....
.....
....x
..g..
"""


@pytest.fixture
def pair(monkeypatch):
    def make(task, overrides, seed=0):
        """The same warehouse twice: stepped on Python ints, and by the batched tensor step."""
        one = RwareEnv(task, num_envs=1, seed=seed, **overrides)
        with monkeypatch.context() as patch:
            patch.setattr(rware_env, "MAX_AGENTS", 0)  # (what a batch larger than one runs)
            batched = RwareEnv(task, num_envs=1, seed=seed, **overrides)
        assert one._one_env_step is not None and batched._one_env_step is None
        return one, batched
    return make


def _assert_same_state(one: RwareEnv, batched: RwareEnv, where: str) -> None:
    n_shelves = one.rules.n_shelves
    for name, ours, theirs in zip(one._state._fields, one._state, batched._state):
        if name == "shelf_cell":  # the last entry is a write-only trash slot
            ours, theirs = ours[:, :n_shelves], theirs[:, :n_shelves]
        assert ours.dtype == theirs.dtype and torch.equal(ours, theirs), f"{where}: {name} differs"


def _step_both(one, batched, steps, probs, seed):
    rng = np.random.default_rng(seed)
    config = one.config
    tds = [env.reset() for env in (one, batched)]
    _assert_same_state(one, batched, "reset")
    for t in range(steps):
        actions = rng.choice(5, p=np.asarray(probs) / np.sum(probs), size=(1, config.n_agents))
        if config.msg_bits:
            actions = np.concatenate([actions[..., None], rng.integers(0, 2, (1, config.n_agents, config.msg_bits))],
                                     -1)
        outs = []
        for i, env in enumerate((one, batched)):
            tds[i]["agents", "action"] = torch.as_tensor(actions)
            out, tds[i] = env.step_and_maybe_reset(tds[i])
            outs.append(out["next"])
        _assert_same_state(one, batched, f"step {t}")
        for key in outs[1].keys(True, True):
            assert torch.equal(outs[0][key], outs[1][key]), f"step {t}: {key} differs"


@pytest.mark.parametrize("case_id, task, overrides, probs", PARITY_CASES, ids=[c[0] for c in PARITY_CASES])
def test_one_env_step_equals_the_batched_step(pair, case_id, task, overrides, probs):
    """Random play (with resets) from the same seed: identical states, outputs and stats every step."""
    one, batched = pair(task, overrides)
    _step_both(one, batched, 60, probs or TOGGLE_HEAVY, seed=1)


@pytest.mark.parametrize("reward_type", ["individual", "global", "twostage"])
def test_one_env_step_equals_the_batched_step_in_a_crowd(pair, reward_type):
    """An open floor nearly full of agents moving forward: chains, rotations, swaps and ties every step."""
    one, batched = pair(None, {"layout": OPEN_LAYOUT, "n_agents": 18, "request_queue_size": 1,
                                "reward_type": reward_type, "max_steps": 60})
    _step_both(one, batched, 150, (0.05, 0.7, 0.1, 0.1, 0.05), seed=2)


def _set(env, positions, directions):
    n = len(positions)
    state = TensorDict({
        "agent_pos": torch.tensor([positions]), "agent_dir": torch.tensor([directions]),
        "agent_carrying": torch.full((1, n), -1), "shelf_pos": env.get_state()["shelf_pos"],
        "request_queue": env.get_state()["request_queue"], "step_count": torch.zeros(1, dtype=torch.int64),
    }, batch_size=(1,))
    return env.set_state(state)


@pytest.mark.parametrize("case, positions, directions, expected", [
    # UP=0, DOWN=1, LEFT=2, RIGHT=3; (x, y)
    ("rotation of four commits", [(1, 1), (2, 1), (2, 2), (1, 2)], [3, 1, 2, 0], [(2, 1), (2, 2), (1, 2), (1, 1)]),
    ("swap of two does not", [(1, 1), (2, 1)], [3, 2], [(1, 1), (2, 1)]),
    ("longest chain wins the cell", [(1, 1), (3, 1), (4, 1)], [3, 2, 2], [(1, 1), (2, 1), (3, 1)]),
    ("equal chains: the lower index wins", [(1, 1), (3, 1)], [3, 2], [(2, 1), (3, 1)]),
])
def test_one_env_collisions_by_hand(pair, case, positions, directions, expected):
    """Hand-computed outcomes of the collision rules (movement.py), on both forms of the step."""
    for env in pair(None, {"layout": OPEN_LAYOUT, "n_agents": len(positions), "request_queue_size": 1}):
        env.reset()
        td = _set(env, positions, directions)
        td["agents", "action"] = torch.ones(1, len(positions), dtype=torch.int64)  # all FORWARD
        out = env.step(td)["next"]
        assert env.get_state()["agent_pos"][0].tolist() == [list(p) for p in expected], case
        ties = 1 if case.startswith("equal") else 0
        assert int(out["stats", "chain_ties"]) == ties, case


# The default tier runs the cases that reach every rule (crowds and ties, message bits, each reward
# type, an image observation); ``-m slow`` runs all of them.
ONE_ENV_CASES = ("tiny-2ag", "tiny-19ag-crowded", "msg-bits-2", "corridor-twostage", "ring-global", "image", "dict")


@pytest.mark.parametrize("case_id, task, overrides, probs", [
    case if case[0] in ONE_ENV_CASES else pytest.param(*case, marks=pytest.mark.slow) for case in PARITY_CASES
], ids=[c[0] for c in PARITY_CASES])
def test_one_env_parity_with_reference(case_id, task, overrides, probs):
    """The parity suite's cases at one env, which runs on Python ints."""
    env = RwareEnv(task, num_envs=1, seed=0, **overrides)
    assert env._one_env_step is not None
    kwargs = {"action_probs": probs} if probs else {}
    report = run_parity(env, 100, seed=4, **kwargs)
    assert report.env_steps == 100


@pytest.mark.parametrize("make", [lambda: RwareEnv("tiny-2ag", num_envs=3, seed=0, msg_bits=1),
                                  lambda: ContinuousWarehouseEnv(num_envs=3, seed=0)], ids=["rware", "continuous"])
def test_skipped_step_pass_would_change_nothing(make):
    """``_step_proc_data`` is skipped without type checks: TorchRL's pass leaves our step output as it is."""
    env = make()
    td = env.rand_step(env.reset())
    out = env._step(td)
    processed = EnvBase._step_proc_data(env, out.clone())
    assert set(processed.keys(True, True)) == set(out.keys(True, True))
    for key in out.keys(True, True):
        assert processed[key].shape == out[key].shape and torch.equal(processed[key], out[key]), key
    assert env._step_proc_data(out) is out


@pytest.mark.parametrize("make", [
    lambda: RwareEnv("tiny-2ag", num_envs=1, seed=0),
    lambda: RwareEnv("tiny-2ag", num_envs=4, seed=0, msg_bits=1, action_mask=True, max_steps=5),
    lambda: RwareEnv("tiny-2ag", num_envs=2, seed=0, include_state=False, observation_type="dict"),
    lambda: ContinuousWarehouseEnv(num_envs=2, seed=0, max_steps=5),
], ids=["rware", "rware-mask-bits", "rware-dict-no-state", "continuous"])
def test_lean_step_mdp_equals_torchrl(monkeypatch, make):
    """The env's step_mdp gives what TorchRL's _StepMDP gives, on the plain layout (lean path) and on
    one with a policy's extra key (TorchRL's path); through episode ends."""
    from torchrl.envs.utils import _StepMDP

    env = make()
    general = _StepMDP(env, exclude_action=False)
    torchrl_calls = []
    monkeypatch.setattr(EnvBase, "_step_mdp", property(lambda self: torchrl_calls.append(1) or general))
    td = env.reset()
    for step in range(12):
        td = env.step(env.rand_action(td))
        for data in (td, td.clone().set(("agents", "logits"), torch.zeros(*td["agents"].batch_size, 3))):
            ours, theirs = env._step_mdp(data), general(data)
            assert set(ours.keys(True, True)) == set(theirs.keys(True, True)), step
            assert ours.batch_size == theirs.batch_size and ours["agents"].batch_size == theirs["agents"].batch_size
            for key in theirs.keys(True, True):
                assert ours[key] is theirs[key] or torch.equal(ours[key], theirs[key]), (step, key)
        td = env.maybe_reset(env._step_mdp(td))
    assert len(torchrl_calls) == 12, "the lean path must serve the plain layout, TorchRL's the other"


@pytest.mark.parametrize("num_envs", [1, 40])  # a few actions checked as Python ints; more with aminmax
@pytest.mark.parametrize("bad", [5, -1])
def test_out_of_range_actions_are_refused_at_any_batch(num_envs, bad):
    env = RwareEnv("tiny-2ag", num_envs=num_envs, seed=0)
    td = env.reset()
    td["agents", "action"] = torch.zeros(num_envs, 2, dtype=torch.int64)
    td["agents", "action"][-1, 1] = bad
    with pytest.raises(ValueError, match=f"out of range: got values \\[{bad}\\]; valid actions are 0..4"):
        env.step(td)


@pytest.mark.parametrize("adapter_and_env", ["rware", "continuous"])
def test_adapter_state_on_demand_equals_the_torchrl_state(adapter_and_env):
    """The adapters skip the global state in their steps and compute it when state() asks: it must be
    the state the TorchRL env emits for the same step (same seed, same actions)."""
    from warehouse_marl.envs.continuous import ContinuousWarehouseParallelEnv
    from warehouse_marl.envs.rware.pettingzoo_env import RwareParallelEnv

    if adapter_and_env == "rware":
        adapter, env = RwareParallelEnv("tiny-4ag", seed=3), RwareEnv("tiny-4ag", num_envs=1, seed=3)
    else:
        adapter, env = ContinuousWarehouseParallelEnv(seed=3), ContinuousWarehouseEnv(num_envs=1, seed=3)
    adapter.reset()
    td = env.reset()
    rng = np.random.default_rng(0)
    for step in range(30):
        assert step == 0 or "state" not in adapter._last, "the step computed the global state"
        np.testing.assert_array_equal(adapter.state(), td["state"][0].numpy(), err_msg=f"step {step}")
        actions = rng.integers(0, len(env.action_enum), size=(1, env.n_agents))
        adapter.step({agent: int(actions[0, i]) for i, agent in enumerate(adapter.possible_agents)})
        td["agents", "action"] = torch.as_tensor(actions)
        td = env.step(td)["next"]


def _assert_same_tensordicts(ours, theirs, where):
    assert type(ours) is type(theirs) and ours.batch_size == theirs.batch_size, where
    assert set(ours.keys(True, True)) == set(theirs.keys(True, True)), where
    for key in theirs.keys(True, True):
        assert torch.equal(ours[key], theirs[key]), (where, key)
    for key in theirs.keys(True, False):  # nested containers keep their batch sizes
        if not isinstance(theirs[key], torch.Tensor):
            assert ours[key].batch_size == theirs[key].batch_size, (where, key)


@pytest.mark.parametrize("make", [
    lambda: RwareEnv("tiny-2ag", num_envs=1, seed=0, max_steps=4),
    lambda: RwareEnv("tiny-2ag", num_envs=3, seed=0, msg_bits=1, action_mask=True, max_steps=5),
    lambda: RwareEnv("tiny-2ag", num_envs=2, seed=0, include_state=False, observation_type="dict", max_steps=3),
    lambda: ContinuousWarehouseEnv(num_envs=2, seed=0, max_steps=5),
], ids=["rware-one", "rware-mask-bits", "rware-dict-no-state", "continuous"])
def test_lean_step_and_maybe_reset_equals_torchrl(make):
    """The env's step_and_maybe_reset gives what TorchRL's gives (both outputs, the state after), through
    episode ends and a partial reset between steps; a "next" entry in the input goes to TorchRL's."""
    ours_env, torchrl_env = make(), make()
    td_ours, td_theirs = ours_env.reset(), torchrl_env.reset()
    for step in range(12):
        if step == 2 and ours_env.num_envs > 1:  # env 0 alone restarts: the envs' episodes end apart
            for env, td in ((ours_env, td_ours), (torchrl_env, td_theirs)):
                reset = torch.zeros(env.num_envs, 1, dtype=torch.bool)
                reset[0] = True
                td.update(env.reset(td.clone().set("_reset", reset)))
        torch.manual_seed(step)  # (the same actions for both envs)
        actions = ours_env.full_action_spec.rand()
        td_ours["agents", "action"] = actions["agents", "action"].clone()
        td_theirs["agents", "action"] = actions["agents", "action"].clone()
        out_ours, td_ours = ours_env.step_and_maybe_reset(td_ours)
        out_theirs, td_theirs = EnvBase.step_and_maybe_reset(torchrl_env, td_theirs)
        _assert_same_tensordicts(out_ours, out_theirs, f"step {step}: step output")
        _assert_same_tensordicts(td_ours, td_theirs, f"step {step}: next root")
        _assert_same_tensordicts(ours_env.get_state(), torchrl_env.get_state(), f"step {step}: state")
    # An input with a preset "next" takes TorchRL's path, which lets the preset's extra keys through.
    td_ours["next"] = TensorDict({"extra": torch.ones(ours_env.num_envs)}, batch_size=ours_env.batch_size)
    out, _ = ours_env.step_and_maybe_reset(td_ours)
    assert torch.equal(out["next", "extra"], torch.ones(ours_env.num_envs))
