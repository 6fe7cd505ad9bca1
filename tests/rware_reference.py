"""Drive the reference package ``rware==2.0.0`` in lockstep with :class:`RwareEnv`.

Used only by the tests and by ``benchmarks/parity_report.py``. One batched ``RwareEnv`` of ``B``
environments runs against ``B`` reference ``Warehouse`` instances; after every step the states,
observations, rewards and done flags are compared.

* Newly drawn requests come from the reference's numpy RNG: :func:`follow_reference_rng` feeds
  the same draws to ``RwareEnv.replacement_draws``, so request queues match exactly.
* An equal-length longest-chain tie is the one allowed divergence (the reference's choice depends
  on networkx's iteration order): the step must agree on every agent outside the tied components
  and move the same number of agents inside them; then the state is resynced and counted.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import networkx as nx
import numpy as np
import rware.warehouse as rw
import torch
from tensordict import TensorDict

from warehouse_marl.envs import PARAMETER_NAMES, RwareEnv
from warehouse_marl.envs.rware.types import ImageLayer, ObservationType

# The reference writes these two layers with [x, y] transposed (and crashes when y >= width);
# ours are indexed [y, x]. They are checked separately, not against the reference.
TRANSPOSED_LAYERS = (ImageLayer.AGENT_DIRECTION, ImageLayer.AGENT_LOAD)


def make_reference(env: RwareEnv) -> rw.Warehouse:
    config = env.config
    kwargs = {name: getattr(config, name) for name in PARAMETER_NAMES}
    kwargs["reward_type"] = rw.RewardType[config.reward_type.name]
    kwargs["observation_type"] = rw.ObservationType[config.observation_type.name]
    kwargs["image_observation_layers"] = [rw.ImageLayer[layer.name] for layer in config.image_observation_layers]
    return rw.Warehouse(**kwargs)


def reference_state(ref: rw.Warehouse) -> dict[str, np.ndarray]:
    """The reference's state in the fields of :meth:`RwareEnv.get_state`."""
    return {
        "agent_pos": np.array([[a.x, a.y] for a in ref.agents], dtype=np.int64),
        "agent_dir": np.array([a.dir.value for a in ref.agents], dtype=np.int64),
        "agent_carrying": np.array([a.carrying_shelf.id - 1 if a.carrying_shelf else -1 for a in ref.agents]),
        "shelf_pos": np.array([[s.x, s.y] for s in ref.shelfs], dtype=np.int64).reshape(-1, 2),
        "request_queue": np.array([s.id - 1 for s in ref.request_queue], dtype=np.int64),
        "step_count": np.array(ref._cur_steps, dtype=np.int64),
        "inactive_steps": np.array(ref._cur_inactive_steps, dtype=np.int64),
        "agent_has_delivered": np.array([a.has_delivered for a in ref.agents], dtype=bool),
        "agent_message": np.array([a.message for a in ref.agents], dtype=np.float32).reshape(len(ref.agents), -1),
    }


def stack_states(states: list[dict[str, np.ndarray]], device) -> TensorDict:
    return TensorDict({k: torch.as_tensor(np.stack([s[k] for s in states])) for k in states[0]},
                      batch_size=(len(states),), device=device)


def reference_observation(env: RwareEnv, obs: tuple):
    """The reference's per-agent observation tuple as our ``("agents", "observation")`` layout
    for one environment (tensor, or nested dict of tensors)."""
    config = env.config
    obs_type = config.observation_type
    if obs_type in (ObservationType.FLATTENED, ObservationType.IMAGE):
        return torch.as_tensor(np.stack(obs))
    if obs_type == ObservationType.IMAGE_DICT:
        return {"image": torch.as_tensor(np.stack([o["image"] for o in obs])),
                "features": torch.as_tensor(np.stack([o["features"] for o in obs]))}
    own = {
        "location": torch.as_tensor(np.stack([o["self"]["location"] for o in obs]).astype(np.int64)),
        "carrying_shelf": torch.tensor([o["self"]["carrying_shelf"] for o in obs]),
        "direction": torch.tensor([o["self"]["direction"] for o in obs]),
        "on_highway": torch.tensor([o["self"]["on_highway"] for o in obs]),
    }
    sensors = {
        key: torch.tensor([[cell[key][0] if isinstance(cell[key], list) else cell[key] for cell in o["sensors"]]
                           for o in obs])
        for key in ("has_agent", "direction", "has_shelf", "shelf_requested")
    }
    if config.msg_bits:
        sensors["local_message"] = torch.tensor(np.array([[cell["local_message"] for cell in o["sensors"]] for o in obs]),
                                                dtype=torch.float32)
    return {"self": own, "sensors": sensors}


def tied_agents(ref: rw.Warehouse, actions: np.ndarray) -> set[int]:
    """Agents in components whose longest chain is not unique, for the reference's next step.

    This rebuilds the move graph exactly as ``Warehouse.step`` does (same cancellation rule) and
    counts longest paths per acyclic component.
    """
    grid_agents, grid_shelves = ref.grid[rw._LAYER_AGENTS], ref.grid[rw._LAYER_SHELFS]
    graph = nx.DiGraph()
    for agent, action in zip(ref.agents, actions):
        requested = rw.Action(int(action[0] if np.ndim(action) else action))
        saved, agent.req_action = agent.req_action, requested
        start, target = (agent.x, agent.y), agent.req_location(ref.grid_size)
        agent.req_action = saved
        occupant = grid_agents[target[1], target[0]]
        if (agent.carrying_shelf and start != target and grid_shelves[target[1], target[0]]
                and not (occupant and ref.agents[occupant - 1].carrying_shelf)):
            target = start
        graph.add_edge(start, target)
    tied: set[int] = set()
    for nodes in nx.weakly_connected_components(graph):
        component = graph.subgraph(nodes)
        if not nx.is_directed_acyclic_graph(component):
            continue
        length, count = {}, {}
        for node in nx.topological_sort(component):
            preds = list(component.predecessors(node))
            if not preds:
                length[node], count[node] = 0, 1
                continue
            best = max(length[p] for p in preds)
            length[node] = best + 1
            count[node] = sum(count[p] for p in preds if length[p] == best)
        root = max(length, key=length.get)
        if count[root] > 1:
            tied |= {int(grid_agents[y, x]) - 1 for x, y in nodes if grid_agents[y, x]}
    return tied


def _compare(name: str, ours, theirs, env_index: int, step: int) -> None:
    if isinstance(theirs, dict):
        for key in theirs:
            _compare(f"{name}.{key}", ours[key], theirs[key], env_index, step)
        return
    ours = ours.cpu()
    theirs = torch.as_tensor(theirs).to(ours.dtype)
    if ours.shape != theirs.shape or not torch.equal(ours, theirs):
        diff = (ours != theirs).nonzero()[:5].tolist() if ours.shape == theirs.shape else "shape"
        raise AssertionError(f"parity mismatch in {name}, env {env_index}, step {step}: at {diff}\n"
                             f"ours={ours}\nreference={theirs}")


def _observation_of(env: RwareEnv, td: TensorDict, index: int):
    obs = td["agents", "observation"][index]
    config = env.config
    if config.observation_type == ObservationType.IMAGE:
        return _drop_transposed_layers(env, obs)
    if config.observation_type == ObservationType.IMAGE_DICT:
        return {"image": _drop_transposed_layers(env, obs["image"]), "features": obs["features"]}
    if config.observation_type == ObservationType.DICT:
        return obs.to_dict()
    return obs


def _drop_transposed_layers(env: RwareEnv, image: torch.Tensor) -> torch.Tensor:
    keep = [i for i, layer in enumerate(env.config.image_observation_layers) if layer not in TRANSPOSED_LAYERS]
    return image[:, keep]


@dataclass
class ParityReport:
    env_steps: int = 0
    deliveries: int = 0
    tie_steps: int = 0
    episodes: int = 0


def follow_reference_rng(env: RwareEnv, refs: list[rw.Warehouse]) -> None:
    """Make the next step's request replacements use the reference's own random draws.

    ``Warehouse.step`` calls ``np_random.choice(candidates)`` once per delivery, over the
    ``S - R`` unrequested shelves in index order. Drawing the same from a copy of its generator
    gives the rank of each replacement before the reference takes it.
    """
    n_shelves, queue_size = env.layout.n_shelves, env.config.request_queue_size
    n_goals = len(env.layout.goals)
    n_candidates = n_shelves - queue_size
    rows = []
    for ref in refs:
        if queue_size == 0:
            rows.append([0.0] * n_goals)
            continue
        rng = copy.deepcopy(ref.np_random)
        rows.append([(rng.choice(n_candidates) + 0.5) / n_candidates for _ in range(n_goals)])
    draws = torch.tensor(rows, dtype=torch.float32)
    env.replacement_draws = lambda: draws


def run_parity(env: RwareEnv, steps: int, seed: int = 0,
               action_probs=(0.1, 0.5, 0.15, 0.15, 0.1)) -> ParityReport:
    """Step ``env`` and ``env.num_envs`` reference warehouses together; raise on any mismatch."""
    config = env.config
    B, n = env.num_envs, config.n_agents
    refs = [make_reference(env) for _ in range(B)]
    rng = np.random.default_rng(seed)
    report = ParityReport()
    obs_refs = [ref.reset(seed=int(rng.integers(2**31)))[0] for ref in refs]
    td = env.set_state(stack_states([reference_state(r) for r in refs], env.device))
    for i in range(B):
        _compare("reset observation", _observation_of(env, td, i), _reference_view(env, obs_refs[i]), i, 0)
    check_global_state(env, td, refs)
    for t in range(1, steps + 1):
        moves = rng.choice(5, p=np.asarray(action_probs) / np.sum(action_probs), size=(B, n))
        if config.msg_bits:
            bits = rng.integers(0, 2, size=(B, n, config.msg_bits))
            actions = np.concatenate([moves[..., None], bits], -1)
        else:
            actions = moves
        ties = [tied_agents(ref, actions[i]) for i, ref in enumerate(refs)]
        before = env.get_state()
        follow_reference_rng(env, refs)
        results = [ref.step(list(actions[i]) if config.msg_bits else actions[i].tolist()) for i, ref in enumerate(refs)]
        out = env.step(TensorDict({"agents": {"action": torch.as_tensor(actions, device=env.device)}},
                                  batch_size=(B,), device=env.device))["next"]
        ours = env.get_state().cpu()
        report.env_steps += B
        resync = False
        for i, ref in enumerate(refs):
            theirs = reference_state(ref)
            tied = ties[i]
            rewards = out["agents", "reward"][i, :, 0].cpu()
            ref_rewards = torch.tensor(results[i][1], dtype=torch.float32)
            report.deliveries += int(out["stats", "deliveries"][i, 0])
            if tied:
                # Another longest chain may carry another agent onto a goal: with global rewards
                # that changes everyone's reward, and it changes the queue and the counters.
                report.tie_steps += 1
                resync = True
                _check_tie_step(ours[i], theirs, before[i].cpu(), tied, i, t)
                if config.reward_type.name != "GLOBAL":
                    untied = [a for a in range(n) if a not in tied]
                    _compare("reward (untied agents)", rewards[untied], ref_rewards[untied], i, t)
            else:
                for key in ("agent_pos", "agent_dir", "agent_carrying", "shelf_pos", "agent_has_delivered",
                            "agent_message", "request_queue", "step_count", "inactive_steps"):
                    _compare(key, ours[i][key], theirs[key], i, t)
                _compare("reward", rewards, ref_rewards, i, t)
            _compare("done", out["done"][i, 0].cpu(), torch.tensor(results[i][2]), i, t)
            _compare("terminated", out["terminated"][i, 0].cpu(), torch.tensor(False), i, t)
        if bool(out["done"].any()):
            report.episodes += int(out["done"].sum())
            for i, ref in enumerate(refs):
                if results[i][2]:
                    obs, _ = ref.reset(seed=int(rng.integers(2**31)))
                    results[i] = (obs, *results[i][1:])
            resync = True
        if resync:
            out = env.set_state(stack_states([reference_state(r) for r in refs], env.device))
        for i in range(B):
            _compare("observation", _observation_of(env, out, i), _reference_view(env, results[i][0]), i, t)
        check_global_state(env, out, refs)
    env.replacement_draws = None
    return report


def _reference_view(env: RwareEnv, obs):
    theirs = reference_observation(env, obs)
    config = env.config
    if config.observation_type == ObservationType.IMAGE:
        return _drop_transposed_layers(env, theirs)
    if config.observation_type == ObservationType.IMAGE_DICT:
        return {"image": _drop_transposed_layers(env, theirs["image"]), "features": theirs["features"]}
    return theirs


def _check_tie_step(ours: TensorDict, theirs: dict, before: TensorDict, tied: set[int], env_index: int, step: int):
    n = ours["agent_pos"].shape[0]
    untied = [a for a in range(n) if a not in tied]
    for key in ("agent_pos", "agent_dir", "agent_carrying", "agent_has_delivered"):
        _compare(f"{key} (untied agents)", ours[key][untied], torch.as_tensor(theirs[key])[untied], env_index, step)
    tied_list = sorted(tied)
    moved_ours = (ours["agent_pos"][tied_list] != before["agent_pos"][tied_list]).any(-1).sum()
    moved_ref = (torch.as_tensor(theirs["agent_pos"])[tied_list] != before["agent_pos"][tied_list]).any(-1).sum()
    if moved_ours != moved_ref:
        raise AssertionError(f"tie step {step}, env {env_index}: {int(moved_ours)} tied agents moved here, "
                             f"{int(moved_ref)} in the reference (a longest chain has one length)")


def check_global_state(env: RwareEnv, td: TensorDict, refs: list[rw.Warehouse]) -> None:
    """Compare the ``"state"`` channels with the reference's own global image and agents."""
    if "state" not in td.keys():
        return
    layers = [rw.ImageLayer.SHELVES, rw.ImageLayer.REQUESTS, rw.ImageLayer.AGENTS, rw.ImageLayer.GOALS]
    for i, ref in enumerate(refs):
        image = ref.get_global_image(image_layers=layers, recompute=True)
        state = td["state"][i].cpu()
        for ours_channel, theirs in zip((0, 1, 2, 5), image):
            _compare(f"state channel {ours_channel}", state[ours_channel], torch.as_tensor(theirs), i, -1)
        heading = torch.zeros(ref.grid_size, dtype=torch.uint8)
        load = torch.zeros(ref.grid_size, dtype=torch.uint8)
        for agent in ref.agents:
            heading[agent.y, agent.x] = agent.dir.value + 1
            load[agent.y, agent.x] = int(agent.carrying_shelf is not None)
        _compare("state heading", state[3], heading, i, -1)
        _compare("state load", state[4], load, i, -1)


# ----------------------------------------------------------------------------- the parity matrix
# Hand-written layouts: shelves right next to the goals, so random play delivers often.
CORRIDOR_LAYOUT = """
xxxxx
.....
..g..
xxxxx
"""
RING_LAYOUT = """
g.x.x.g
.......
x.x.x.x
.......
g.....g
"""
# Square, because the reference's AGENT_DIRECTION / AGENT_LOAD layers index [x, y] and crash
# on any agent with y >= width (or x >= height).
SQUARE_LAYOUT = """
x.xx.xx.
x.xx.xx.
........
x.xx.xx.
x.xx.xx.
........
........
...gg...
"""
# A 31 x 25 warehouse, beyond the reference's registered sizes.
WIDE_LAYOUT = "\n".join(
    "".join("g" if (y == 30 and x in (11, 12, 13)) else ("x" if (x % 4 in (1, 2) and y % 6 not in (0, 5) and y < 28) else ".")
            for x in range(25))
    for y in range(31)
)

# (case id, task, overrides, action probabilities or None for the default)
TOGGLE_HEAVY = (0.1, 0.35, 0.15, 0.15, 0.25)
PARITY_CASES = [
    ("tiny-1ag", "tiny-1ag", {}, None),
    ("tiny-1ag-hard-empty-queue", "tiny-1ag-hard", {}, None),
    ("tiny-2ag", "tiny-2ag", {}, None),
    ("tiny-4ag-easy", "tiny-4ag-easy", {}, TOGGLE_HEAVY),
    ("tiny-19ag-crowded", "tiny-19ag", {}, None),
    ("small-4ag-hard", "small-4ag-hard", {}, None),
    ("small-4ag-global", "small-4ag", {"reward_type": "global"}, None),
    ("medium-6ag", "rware-medium-6ag-v2", {}, None),
    ("medium-19ag-easy", "medium-19ag-easy", {}, None),
    ("large-8ag-hard-v1", "rware-large-8ag-hard-v1", {}, None),
    ("sensor-2", "tiny-4ag", {"sensor_range": 2}, None),
    ("sensor-3", "small-4ag", {"sensor_range": 3}, None),
    ("normalised", "tiny-4ag", {"normalised_coordinates": True}, None),
    ("msg-bits-2", "tiny-4ag", {"msg_bits": 2}, None),
    ("inactivity-25", "tiny-4ag", {"max_inactivity_steps": 25}, None),
    ("short-episodes", "tiny-3ag", {"max_steps": 40}, None),
    ("image", "rware-img-tiny-4ag-v2", {}, None),
    ("image-not-directional", "rware-img-Nd-tiny-4ag-v2", {}, None),
    ("image-sensor-2-all-layers", None, {"layout": SQUARE_LAYOUT, "n_agents": 5, "request_queue_size": 5,
                                         "observation_type": "image", "sensor_range": 2,
                                               "image_observation_layers": ["shelves", "requests", "agents",
                                                                            "agent_direction", "agent_load",
                                                                            "goals", "accessible"]}, TOGGLE_HEAVY),
    ("image-dict", "rware-imgdict-tiny-4ag-v2", {}, None),
    ("dict", "tiny-4ag", {"observation_type": "dict", "msg_bits": 1}, None),
    ("corridor-twostage", None, {"layout": CORRIDOR_LAYOUT, "n_agents": 4, "request_queue_size": 4,
                                 "reward_type": "twostage"}, TOGGLE_HEAVY),
    ("ring-global", None, {"layout": RING_LAYOUT, "n_agents": 6, "request_queue_size": 3,
                           "reward_type": "global"}, TOGGLE_HEAVY),
    ("wide-32ag", None, {"layout": WIDE_LAYOUT, "n_agents": 32, "request_queue_size": 16}, None),
]
