"""Headless rendering (render_state), video writing (write_video) and record_episode."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import torch
from PIL import Image

from warehouse_marl.envs import RwareEnv
from warehouse_marl.envs import video as video_module
from warehouse_marl.envs.rware.render import (
    AGENT_COLOUR,
    GOAL_COLOUR,
    HEADING_COLOUR,
    LOADED_AGENT_COLOUR,
    REQUESTED_SHELF_COLOUR,
    SHELF_COLOUR,
    render_state,
    tile_masks,
)
from warehouse_marl.envs.rware.types import Action, Direction
from warehouse_marl.envs.video import record_episode, write_video

CELL = 24


@pytest.fixture
def env() -> RwareEnv:
    env = RwareEnv("tiny-2ag", num_envs=2, seed=0)
    env.reset()
    return env


def tile(image: np.ndarray, x: int, y: int, cell: int = CELL) -> np.ndarray:
    """The ``[cell - 1, cell - 1, 3]`` interior of cell (x, y) (grid lines excluded)."""
    return image[y * cell + 1:(y + 1) * cell, x * cell + 1:(x + 1) * cell]


def centre(image: np.ndarray, x: int, y: int, cell: int = CELL) -> tuple[int, ...]:
    return tuple(int(v) for v in image[y * cell + cell // 2, x * cell + cell // 2])


def state_with_agent_on_shelf(env: RwareEnv, shelf: int, carrying: bool, direction: Direction = Direction.UP):
    """Environment 0's state with agent 0 standing under ``shelf`` (carrying it or not)."""
    state = env.get_state()
    shelf_xy = state["shelf_pos"][0, shelf]
    if (state["agent_pos"][0, 1] == shelf_xy).all():  # keep agent 1 off that cell (shelves are never at 0, 0)
        state["agent_pos"][0, 1] = torch.tensor([0, 0])
    state["agent_pos"][0, 0] = shelf_xy
    state["agent_dir"][0, 0] = int(direction)
    state["agent_carrying"][0] = torch.tensor([shelf if carrying else -1, -1])
    env.set_state(state)  # validates the constructed state
    return env.get_state()[0]


def test_render_is_uint8_rgb_of_the_grid(env):
    image = env.render(0, cell_size=CELL)
    layout = env.layout
    assert image.dtype == np.uint8
    assert image.shape == (layout.height * CELL + 1, layout.width * CELL + 1, 3)
    small = render_state(layout, env.get_state()[1], cell_size=8)
    assert small.shape == (layout.height * 8 + 1, layout.width * 8 + 1, 3)
    # grid lines on every cell border
    assert (image[::CELL] == 0).all() and (image[:, ::CELL] == 0).all()


def test_goals_and_shelves_have_their_colours(env):
    image = env.render(0, cell_size=CELL)
    state = env.get_state()[0]
    for x, y in env.layout.goals:
        if not (state["agent_pos"] == torch.tensor([x, y])).all(-1).any():
            assert (tile(image, x, y) == GOAL_COLOUR).all()
    requested = set(state["request_queue"].tolist())
    agent_cells = {tuple(xy) for xy in state["agent_pos"].tolist()}
    for index, (x, y) in enumerate(state["shelf_pos"].tolist()):
        if (x, y) in agent_cells:
            continue
        expected = REQUESTED_SHELF_COLOUR if index in requested else SHELF_COLOUR
        assert centre(image, x, y) == expected


def test_different_states_give_different_images(env):
    state = env.get_state()
    before = env.render(0)
    x, y = state["agent_pos"][0, 0].tolist()
    target = next((nx, ny) for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1))
                  if 0 <= nx < env.layout.width and 0 <= ny < env.layout.height
                  and not (state["agent_pos"][0] == torch.tensor([nx, ny])).all(-1).any())
    state["agent_pos"][0, 0] = torch.tensor(target)
    env.set_state(state)
    after = env.render(0)
    assert not np.array_equal(before, after)
    changed_rows, changed_cols = np.nonzero((before != after).any(-1))
    # only the two cells involved changed
    cells = set(zip((changed_cols // CELL).tolist(), (changed_rows // CELL).tolist()))
    assert cells == {(x, y), target}


def test_requested_shelf_changes_colour(env):
    state = env.get_state()
    requested = int(state["request_queue"][0, 0])
    unrequested = next(s for s in range(env.layout.n_shelves) if s not in state["request_queue"][0].tolist()
                       and not (state["agent_pos"][0] == state["shelf_pos"][0, s]).all(-1).any())
    x, y = state["shelf_pos"][0, unrequested].tolist()
    assert centre(env.render(0), x, y) == SHELF_COLOUR
    state["request_queue"][0, 0] = unrequested
    env.set_state(state)
    assert centre(env.render(0), x, y) == REQUESTED_SHELF_COLOUR
    old_x, old_y = state["shelf_pos"][0, requested].tolist()
    if not (state["agent_pos"][0] == torch.tensor([old_x, old_y])).all(-1).any():
        assert centre(env.render(0), old_x, old_y) == SHELF_COLOUR


def test_carrying_a_shelf_changes_the_agent_cell_only(env):
    empty = render_state(env.layout, state_with_agent_on_shelf(env, shelf=3, carrying=False))
    loaded_state = state_with_agent_on_shelf(env, shelf=3, carrying=True)
    loaded = render_state(env.layout, loaded_state)
    x, y = loaded_state["agent_pos"][0].tolist()
    assert not np.array_equal(tile(empty, x, y), tile(loaded, x, y))
    difference = (empty != loaded).any(-1)
    difference[y * CELL + 1:(y + 1) * CELL, x * CELL + 1:(x + 1) * CELL] = False
    assert not difference.any(), "pixels outside the carrier's cell changed"
    # below the centre (the UP heading mark is above it) the body colour shows
    below = (y * CELL + CELL // 2 + 3, x * CELL + CELL // 2)
    assert tuple(empty[below]) == AGENT_COLOUR
    assert tuple(loaded[below]) == LOADED_AGENT_COLOUR


@pytest.mark.parametrize("direction, offset", [(Direction.UP, (-4, 0)), (Direction.DOWN, (4, 0)),
                                               (Direction.LEFT, (0, -4)), (Direction.RIGHT, (0, 4))])
def test_heading_mark_points_in_the_agent_direction(env, direction, offset):
    state = state_with_agent_on_shelf(env, shelf=5, carrying=False, direction=direction)
    image = render_state(env.layout, state)
    x, y = state["agent_pos"][0].tolist()
    middle = (y * CELL + CELL // 2, x * CELL + CELL // 2)
    ahead = (middle[0] + offset[0], middle[1] + offset[1])
    behind = (middle[0] - offset[0], middle[1] - offset[1])
    assert tuple(image[ahead]) == HEADING_COLOUR
    assert tuple(image[behind]) == AGENT_COLOUR


def test_render_state_needs_one_environment(env):
    with pytest.raises(ValueError, match="index the batched state"):
        render_state(env.layout, env.get_state())
    with pytest.raises(ValueError, match="cell_size"):
        render_state(env.layout, env.get_state()[0], cell_size=2)
    state = env.get_state()[0]
    state["agent_pos"][0] = torch.tensor([env.layout.width, 0])
    with pytest.raises(ValueError, match="outside"):
        render_state(env.layout, state)


def test_render_changes_neither_the_state_nor_the_cached_stencils(env):
    # Frames of a video reuse the cached stencils: a render that painted into them, or into the
    # state it reads, would corrupt every later frame.
    state = env.get_state()[0]
    before = state.clone()
    stencils = [mask.copy() for mask in tile_masks(CELL)]
    first = render_state(env.layout, state)
    second = render_state(env.layout, state)
    np.testing.assert_array_equal(first, second)
    assert (state == before).all()
    for cached, copy in zip(tile_masks(CELL), stencils):
        np.testing.assert_array_equal(cached, copy)


# ---------------------------------------------------------------------------- videos
def gif_frames(path) -> tuple[list[np.ndarray], list[int]]:
    with Image.open(path) as gif:
        assert gif.format == "GIF"
        frames, durations = [], []
        for index in range(gif.n_frames):
            gif.seek(index)
            frames.append(np.asarray(gif.convert("RGB")))
            durations.append(gif.info["duration"])
        assert gif.info.get("loop") == 0
    return frames, durations


def always(action: Action):
    def policy(tensordict):
        tensordict.set(("agents", "action"), torch.full(tensordict.get(("agents", "observation")).shape[:2],
                                                        int(action)))
        return tensordict
    return policy


def test_record_episode_writes_one_frame_per_step(tmp_path):
    env = RwareEnv("tiny-2ag", num_envs=3, seed=1, max_steps=12)
    # Turning every step changes every frame, so Pillow merges none of them.
    path = record_episode(env, tmp_path / "videos" / "nested" / "turning.gif", policy=always(Action.LEFT),
                          env_index=2, fps=20)
    assert path == tmp_path / "videos" / "nested" / "turning.gif"
    frames, durations = gif_frames(path)
    assert len(frames) == 12 + 1  # the reset frame and one per step until the time limit
    assert durations == [50] * 13
    assert frames[-1].shape == env.render(2).shape
    np.testing.assert_array_equal(frames[-1], env.render(2))  # the last frame shows the final state
    assert int(env.get_state()["step_count"][2]) == 12  # no reset after the filmed episode ended


def test_record_episode_random_policy_and_max_steps(tmp_path):
    env = RwareEnv("tiny-2ag", num_envs=2, seed=0)
    frames, durations = gif_frames(record_episode(env, tmp_path / "random.gif", max_steps=7, cell_size=10))
    # Identical consecutive frames are merged, the playback time is not.
    assert 2 <= len(frames) <= 8
    assert sum(durations) == 8 * 100
    assert frames[0].shape == (env.layout.height * 10 + 1, env.layout.width * 10 + 1, 3)
    assert int(env.get_state()["step_count"][0]) == 7


def test_record_episode_films_one_environment_and_resets_the_others(tmp_path):
    env = RwareEnv("tiny-2ag", num_envs=2, seed=0, max_steps=10)
    turning = always(Action.LEFT)
    calls = []

    def policy(tensordict):
        if not calls:  # after the reset: make env 0 finish at step 3, long before the filmed env 1
            state = env.get_state()
            state["step_count"][0] = 7
            env.set_state(state)
        calls.append(None)
        return turning(tensordict)

    frames, _ = gif_frames(record_episode(env, tmp_path / "second.gif", policy=policy, env_index=1))
    assert len(frames) == 10 + 1 and len(calls) == 10
    # env 0 was reset when it finished (3 steps in) and then stepped 7 more times
    assert env.get_state()["step_count"].tolist() == [7, 10]


def test_record_episode_rejects_bad_arguments(tmp_path):
    env = RwareEnv("tiny-2ag", num_envs=2, seed=0)
    with pytest.raises(ValueError, match="env_index"):
        record_episode(env, tmp_path / "a.gif", env_index=2)
    with pytest.raises(ValueError, match=r"\.gif"):
        record_episode(env, tmp_path / "a.avi", max_steps=1)
    endless = RwareEnv("tiny-2ag", num_envs=1, seed=0, max_steps=None)
    with pytest.raises(ValueError, match="max_steps"):
        record_episode(endless, tmp_path / "a.gif")
    assert not list(tmp_path.iterdir())


def frame(value: int, shape=(9, 7)) -> np.ndarray:
    return np.full((*shape, 3), value, dtype=np.uint8)


def test_write_video_bad_suffix(tmp_path):
    for name in ("clip.avi", "clip", "clip.png"):
        with pytest.raises(ValueError, match=r"valid suffixes: \['\.gif', '\.mp4'\]"):
            write_video([frame(0)], tmp_path / name)
    assert not list(tmp_path.iterdir())


def test_write_video_gif_roundtrip_and_suffix_case(tmp_path):
    frames = [frame(0), frame(128), frame(255)]
    path = write_video(frames, str(tmp_path / "clip.GIF"), fps=5)
    read, durations = gif_frames(path)
    assert len(read) == 3 and durations == [200] * 3
    for written, back in zip(frames, read):
        np.testing.assert_array_equal(written, back)


def test_mp4_without_ffmpeg_raises_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # makes `import imageio_ffmpeg` fail
    with pytest.raises(RuntimeError, match=r"warehouse-marl\[video\]"):
        write_video([frame(0)], tmp_path / "clip.mp4")
    assert not list(tmp_path.iterdir())


def test_mp4_with_ffmpeg(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    imageio = pytest.importorskip("imageio.v2")
    frames = [frame(value, shape=(25, 31)) for value in (0, 100, 200)]
    path = write_video(frames, tmp_path / "clip.mp4", fps=10)
    reader = imageio.get_reader(path)
    assert reader.count_frames() == 3
    reader.close()


@pytest.mark.parametrize("frames, match", [
    ([frame(0), frame(0, shape=(8, 7))], "frame 1 has shape"),
    ([frame(0), frame(0).astype(np.float32)], "dtype"),
    ([np.zeros((9, 7), dtype=np.uint8)], r"\[height, width, 3\]"),
    ([], "at least one frame"),
])
def test_bad_frames_leave_no_file(tmp_path, frames, match):
    target = tmp_path / "out" / "clip.gif"
    with pytest.raises(ValueError, match=match):
        write_video(frames, target)
    assert not target.exists()
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "clip.gif"
    write_video([frame(10), frame(20)], target)
    original = target.read_bytes()

    def broken_writer(frames, path, fps):
        path.write_bytes(b"GIF89a partial")
        raise OSError("disk full")

    monkeypatch.setattr(video_module, "_write_gif", broken_writer)
    with pytest.raises(OSError, match="disk full"):
        write_video([frame(30), frame(40)], target)
    assert target.read_bytes() == original
    assert [p.name for p in tmp_path.iterdir()] == ["clip.gif"]


def test_write_video_refuses_to_replace_a_directory(tmp_path):
    (tmp_path / "clip.gif").mkdir()
    with pytest.raises(FileExistsError, match="not a regular file"):
        write_video([frame(0)], tmp_path / "clip.gif")
    assert (tmp_path / "clip.gif").is_dir()


def test_write_video_rejects_bad_fps(tmp_path):
    for fps in (0, -1, float("nan"), True):
        with pytest.raises(ValueError, match="fps"):
            write_video([frame(0)], tmp_path / "clip.gif", fps=fps)
