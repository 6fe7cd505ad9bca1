"""RwareEnv as a TorchRL environment: specs, transforms, collectors, resets, state, seeding."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs import RewardSum, StepCounter, TransformedEnv, check_env_specs
from torchrl.envs.utils import step_mdp

from warehouse_marl.envs import Action, RwareEnv
from warehouse_marl.envs.continuous import ContinuousWarehouseEnv


def random_actions(env: RwareEnv, generator: torch.Generator | None = None) -> torch.Tensor:
    return torch.randint(0, 5, (env.num_envs, env.n_agents), generator=generator)


def rollout(env: RwareEnv, steps: int, seed: int = 0) -> list[TensorDict]:
    generator = torch.Generator().manual_seed(seed)
    td = env.reset()
    out = []
    for _ in range(steps):
        td["agents", "action"] = random_actions(env, generator)
        td, next_td = env.step_and_maybe_reset(td)
        out.append(td)
        td = next_td
    return out


@pytest.mark.parametrize("overrides", [
    {},
    {"observation_type": "image"},
    {"observation_type": "image", "image_observation_directional": False},
    {"observation_type": "image_dict"},
    {"observation_type": "dict"},
    {"observation_type": "dict", "msg_bits": 2, "normalised_coordinates": True},
    {"msg_bits": 2},
    {"sensor_range": 2, "action_mask": True},
], ids=lambda o: "-".join(f"{k}={v}" for k, v in o.items()) or "default")
def test_check_env_specs(overrides):
    overrides = dict(overrides)
    action_mask = overrides.pop("action_mask", False)
    env = RwareEnv("tiny-2ag", num_envs=3, seed=0, action_mask=action_mask, **overrides)
    check_env_specs(env)


def test_keys_and_shapes():
    env = RwareEnv("small-4ag", num_envs=5, seed=0, action_mask=True)
    td = env.rand_step(env.reset())
    assert td["agents", "observation"].shape == (5, 4, 71)
    assert td["agents", "observation"].dtype == torch.float32
    assert td["agents", "action"].shape == (5, 4)
    assert td["next", "agents", "reward"].shape == (5, 4, 1)
    assert td["next", "agents", "action_mask"].shape == (5, 4, 5)
    for key in ("done", "terminated", "truncated"):
        assert td["next", key].shape == (5, 1) and td["next", key].dtype == torch.bool
    assert td["next", "state"].shape == (5, 6, 20, 10) and td["next", "state"].dtype == torch.uint8
    for key in ("deliveries", "blocked_moves", "idle_agents", "chain_ties"):
        assert td["next", "stats", key].shape == (5, 1)


def test_transforms_and_collector():
    env = TransformedEnv(RwareEnv("tiny-2ag", num_envs=4, seed=0, max_steps=30),
                         RewardSum(in_keys=[("agents", "reward")], out_keys=[("agents", "episode_reward")]))
    env.append_transform(StepCounter())
    check_env_specs(env)
    data = env.rollout(35, break_when_any_done=False)
    assert data["next", "step_count"].max() == 30
    assert data.shape == (4, 35)
    collector = Collector(env, policy=None, frames_per_batch=4 * 20, total_frames=4 * 60)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 3
    assert batches[0]["next", "agents", "reward"].shape == (4, 20, 2, 1)
    assert "episode_reward" in batches[0]["next", "agents"].keys()


def test_time_limit_is_truncation_and_auto_reset():
    env = RwareEnv("tiny-2ag", num_envs=3, seed=0, max_steps=10)
    steps = rollout(env, 25)
    truncated = torch.stack([s["next", "truncated"] for s in steps])[:, :, 0]
    assert truncated[9].all() and truncated[19].all() and truncated.sum() == 6
    assert not torch.stack([s["next", "terminated"] for s in steps]).any()
    assert torch.equal(env.get_state()["step_count"], torch.full((3,), 5))


def test_partial_reset_only_touches_selected_envs():
    env = RwareEnv("tiny-4ag", num_envs=4, seed=0)
    rollout(env, 7)
    before = env.get_state()
    reset_mask = torch.tensor([[True], [False], [True], [False]])
    env.reset(TensorDict({"_reset": reset_mask}, batch_size=[4]))
    after = env.get_state()
    assert torch.equal(after["step_count"], torch.tensor([0, 7, 0, 7]))
    for key in after.keys():
        assert torch.equal(after[key][1], before[key][1]) and torch.equal(after[key][3], before[key][3])
    assert (after["agent_carrying"][[0, 2]] == -1).all()


def test_seed_determinism():
    a = rollout(RwareEnv("tiny-4ag-easy", num_envs=8, seed=7), 40)
    b = rollout(RwareEnv("tiny-4ag-easy", num_envs=8, seed=7), 40)
    c = rollout(RwareEnv("tiny-4ag-easy", num_envs=8, seed=8), 40)
    assert all((x == y).all() for x, y in zip(a, b))
    assert not all(torch.equal(x["agents", "observation"], y["agents", "observation"]) for x, y in zip(a, c))
    env = RwareEnv("tiny-4ag-easy", num_envs=8)
    env.set_seed(7)
    d = rollout(env, 40)
    assert all((x == y).all() for x, y in zip(a, d))


def test_get_state_set_state_roundtrip_reproduces_the_future():
    env = RwareEnv("tiny-4ag-easy", num_envs=6, seed=3)
    rollout(env, 30)
    saved = env.get_state()
    env.set_seed(11)
    future_a = rollout_from_current(env, 20)
    obs = env.set_state(saved)
    assert torch.equal(env.get_state()["agent_pos"], saved["agent_pos"])
    assert obs["agents", "observation"].shape == (6, 4, 71)
    env.set_seed(11)
    future_b = rollout_from_current(env, 20)
    assert all((x == y).all() for x, y in zip(future_a, future_b))


def rollout_from_current(env: RwareEnv, steps: int) -> list[TensorDict]:
    generator = torch.Generator().manual_seed(0)
    out = []
    for _ in range(steps):
        td = TensorDict({"agents": {"action": random_actions(env, generator)}}, batch_size=[env.num_envs])
        out.append(env.step(td)["next"])
    return out


def test_invariants_under_random_play():
    env = RwareEnv(None, num_envs=16, seed=0, layout="x.x.x\nx...x\n..g..\nx.g.x", n_agents=5,
                   request_queue_size=3, max_steps=50)
    highways = torch.as_tensor(env.layout.highways)
    generator = torch.Generator().manual_seed(1)
    td = env.reset()
    total_deliveries = 0
    for _ in range(300):
        td["agents", "action"] = torch.multinomial(torch.tensor([1.0, 3.0, 1.0, 1.0, 2.0]), 16 * 5, True,
                                                   generator=generator).view(16, 5)
        td, td_next = env.step_and_maybe_reset(td)
        state = env.get_state()
        pos, shelves = state["agent_pos"], state["shelf_pos"]
        flat = pos[..., 1] * env.layout.width + pos[..., 0]
        assert (flat.sort(1).values.diff(dim=1) > 0).all(), "two agents share a cell"
        shelf_flat = shelves[..., 1] * env.layout.width + shelves[..., 0]
        assert (shelf_flat.sort(1).values.diff(dim=1) > 0).all(), "two shelves share a cell"
        carrying = state["agent_carrying"]
        carried_pos = shelves.gather(1, carrying.clamp(min=0)[..., None].expand(-1, -1, 2))
        assert (carried_pos == pos)[carrying >= 0].all(), "a carried shelf left its carrier"
        n_shelves = shelves.shape[1]
        standing = torch.ones(16, n_shelves + 1, dtype=torch.bool)
        standing.scatter_(1, torch.where(carrying >= 0, carrying, n_shelves), False)
        standing = standing[:, :n_shelves]
        on_highway = highways[shelves[..., 1], shelves[..., 0]]
        assert not (on_highway & standing).any(), "a shelf was dropped on a highway"
        queue = state["request_queue"]
        assert (queue.sort(1).values.diff(dim=1) > 0).all(), "a shelf is requested twice"
        reward = td["next", "agents", "reward"].sum((1, 2))
        deliveries = td["next", "stats", "deliveries"][:, 0]
        assert torch.equal(reward, deliveries.float()), "individual rewards must count deliveries"
        total_deliveries += int(deliveries.sum())
        td = td_next
    assert total_deliveries > 0


def test_action_mask_marks_only_no_op_actions():
    env = RwareEnv("tiny-4ag", num_envs=64, seed=0, action_mask=True)
    td = env.reset()
    generator = torch.Generator().manual_seed(0)
    checked = 0
    for _ in range(60):
        mask = td["agents", "action_mask"]
        before = env.get_state()
        actions = random_actions(env, generator)
        td["agents", "action"] = actions
        td = step_mdp(env.step(td))
        after = env.get_state()
        masked = ~mask.gather(-1, actions[..., None])[..., 0]
        for key in ("agent_pos", "agent_dir", "agent_carrying"):
            changed = (after[key] != before[key])
            changed = changed.any(-1) if changed.dim() == 3 else changed
            assert not (changed & masked).any(), f"a masked action changed {key}"
        checked += int(masked.sum())
    assert checked > 100
    assert td["agents", "action_mask"][..., Action.NOOP].all()


def test_compiled_dynamics_match_eager():
    eager = rollout(RwareEnv("tiny-4ag-easy", num_envs=32, seed=5, max_steps=30), 40)
    compiled = rollout(RwareEnv("tiny-4ag-easy", num_envs=32, seed=5, max_steps=30, compile_dynamics=True), 40)
    assert all((x == y).all() for x, y in zip(eager, compiled))


def test_many_agents_on_a_large_custom_layout():
    env = RwareEnv(None, num_envs=4, seed=0, shelf_columns=9, shelf_rows=4, column_height=8, n_agents=100,
                   request_queue_size=50)
    td = env.rand_step(env.reset())
    assert td["next", "agents", "observation"].shape == (4, 100, 71)
    pos = env.get_state()["agent_pos"]
    assert (pos[..., 1] * env.layout.width + pos[..., 0]).sort(1).values.diff(dim=1).gt(0).all()


@pytest.mark.gpu
def test_runs_on_cuda():
    env = RwareEnv("tiny-2ag", num_envs=256, device="cuda", seed=0)
    check_env_specs(env)
    td = env.reset()
    for _ in range(10):
        td["agents", "action"] = torch.randint(0, 5, (256, 2), device="cuda")
        _, td = env.step_and_maybe_reset(td)
    assert td["agents", "observation"].device.type == "cuda"


@pytest.mark.parametrize("family_name", ["rware", "continuous"])
def test_the_seam_restores_the_rng_of_either_warehouse_under_transforms(family_name):
    # An exact resume restores the env's generator through the family, whatever wraps the env.
    from warehouse_marl.envs import make_family
    from warehouse_marl.envs.continuous.family import ContinuousSettings
    from warehouse_marl.envs.rware.family import RwareSettings

    settings = RwareSettings(name="r") if family_name == "rware" else ContinuousSettings(name="c")
    family = make_family(settings)
    env = TransformedEnv(family.make(4, seed=3, device="cpu", state=True), StepCounter())
    env.reset()
    saved = family.rng_state(env)
    first = env.base_env.reset().get(("agents", "observation"))
    family.set_rng_state(env, saved)
    torch.testing.assert_close(env.base_env.reset().get(("agents", "observation")), first)


@pytest.mark.parametrize("make_env, n_actions", [
    (lambda: RwareEnv("tiny-2ag", num_envs=2, seed=0), 5),
    (lambda: ContinuousWarehouseEnv(num_envs=2, seed=0), 6),
], ids=["rware", "continuous"])
def test_out_of_range_actions_name_the_range_of_the_action_spec(make_env, n_actions):
    env = make_env()
    td = env.reset()
    assert env.full_action_spec["agents", "action"].space.n == n_actions
    td["agents", "action"] = torch.full((2, env.n_agents), n_actions, dtype=torch.int32)
    with pytest.raises(ValueError, match=rf"out of range: got values \[{n_actions}, .*0\.\.{n_actions - 1} \(0=NOOP"):
        env.step(td)
    td["agents", "action"] = torch.full((2, env.n_agents), n_actions - 1, dtype=torch.int32)
    assert env.step(td)["next", "agents", "reward"].shape == (2, env.n_agents, 1)  # int32 is accepted
