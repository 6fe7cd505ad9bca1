"""Episode videos of any environment: play one episode, write its RGB frames as a GIF or an MP4.

Files are written with imageio's v3 API (``imageio.v3.imwrite``): GIFs through its Pillow plugin
(no ffmpeg needed), MP4s through its FFMPEG plugin (the ``video`` extra: imageio-ffmpeg). What is
ours: the atomic write (a temporary file renamed over the target, so a failure never leaves a
partial video or loses an existing one), the checks before an episode is played, and the episode
loop that films one environment of a batch while the others are reset as they finish.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from warehouse_marl.envs.arguments import index_in, non_negative_int, positive_number

VIDEO_SUFFIXES = (".gif", ".mp4")


# ---------------------------------------------------------------------------- files
def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: float = 10) -> Path:
    """Write RGB frames (each ``[h, w, 3]`` uint8, all the same shape) to ``path`` atomically.

    ``.gif`` loops forever (consecutive identical frames are merged into one longer frame, so the
    playback time is unchanged); ``.mp4`` needs imageio-ffmpeg (``pip install 'warehouse-marl[video]'``)
    and is padded with white to even sides for H.264. Parent directories are created; an existing
    regular file is replaced, anything else at ``path`` (a directory, ...) raises.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: unknown suffix, bad fps or bad frames.
        RuntimeError: ``.mp4`` without imageio-ffmpeg.
        FileExistsError: ``path`` exists and is not a regular file.
    """
    path = Path(path)
    writer = _video_writer(path)
    fps = _checked_fps(fps)
    frames = _checked_frames(frames)
    _check_destination(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(handle)
    try:
        writer(frames, Path(temporary), fps)
        # mkstemp creates the file 0600; give the video the mode a plain open() would.
        os.chmod(temporary, 0o666 & ~_current_umask())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def _video_writer(path: Path) -> Callable[[list[np.ndarray], Path, float], None]:
    """The writer for ``path``'s suffix; checks its dependencies before any frame is drawn."""
    suffix = path.suffix.lower()
    if suffix == ".gif":
        return _write_gif
    if suffix == ".mp4":
        _require_ffmpeg()
        return _write_mp4
    raise ValueError(f"Unsupported video suffix {path.suffix!r} in {str(path)!r}; valid suffixes: {list(VIDEO_SUFFIXES)}")


def _checked_fps(fps: float) -> float:
    return positive_number("fps", fps)


def _checked_frames(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    frames = [np.asarray(frame) for frame in frames]
    if not frames:
        raise ValueError("write_video needs at least one frame")
    first = frames[0]
    if first.ndim != 3 or first.shape[2] != 3 or first.dtype != np.uint8:
        raise ValueError(f"frames must be [height, width, 3] uint8 RGB arrays, got frame 0 of shape "
                         f"{list(first.shape)} and dtype {first.dtype}")
    for index, frame in enumerate(frames):
        if frame.shape != first.shape or frame.dtype != np.uint8:
            raise ValueError(f"all frames must have frame 0's shape {list(first.shape)} and dtype uint8; frame "
                             f"{index} has shape {list(frame.shape)} and dtype {frame.dtype}")
    return frames


def _check_destination(path: Path) -> None:
    if path.exists() and not path.is_file():
        raise FileExistsError(f"{str(path)!r} exists and is not a regular file; refusing to replace it")
    if path.parent.exists() and not path.parent.is_dir():
        raise FileExistsError(f"the parent {str(path.parent)!r} of {str(path)!r} is not a directory")


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_gif(frames: list[np.ndarray], path: Path, fps: float) -> None:
    import imageio.v3 as iio

    iio.imwrite(path, frames, extension=".gif", plugin="pillow", duration=max(10, round(1000 / fps)), loop=0)


def _require_ffmpeg() -> None:
    try:
        import imageio_ffmpeg  # noqa: F401  (imageio's FFMPEG plugin needs it)
    except ImportError as error:
        raise RuntimeError("Writing .mp4 needs imageio-ffmpeg: pip install 'warehouse-marl[video]' "
                           "(or write a .gif, which needs no ffmpeg)") from error


def _write_mp4(frames: list[np.ndarray], path: Path, fps: float) -> None:
    import imageio.v3 as iio

    height, width = frames[0].shape[:2]
    # H.264 in yuv420p needs even sides; pad with white rather than let ffmpeg rescale.
    pad = ((0, 0), (0, height % 2), (0, width % 2), (0, 0))
    iio.imwrite(path, np.pad(np.stack(frames), pad, constant_values=255), extension=".mp4", plugin="FFMPEG",
                fps=fps, codec="libx264", macro_block_size=2)


# ---------------------------------------------------------------------------- episodes
def record_episode(env: EnvBase, path: str | Path, render: Callable[[EnvBase], np.ndarray] | None = None,
                   policy: Callable[[TensorDictBase], TensorDictBase] | None = None, max_steps: int | None = None,
                   *, env_index: int = 0, fps: float = 10, **render_options) -> Path:
    """Reset ``env``, play one episode of environment ``env_index`` and write it as a video.

    All ``B`` environments step together; the others are reset when they finish first. The video
    holds the reset frame and one frame per step, up to and including the step where environment
    ``env_index`` is done (or ``max_steps`` steps). The policy acts deterministically
    (``ExplorationType.DETERMINISTIC``).

    Args:
        env: any TorchRL env of batch ``[B]`` (a ``TransformedEnv`` too).
        path: ``.gif`` or ``.mp4`` destination (see :func:`write_video`).
        render: ``render(env) -> [h, w, 3]`` uint8; None calls ``env.render(env_index, **render_options)``
            (RWARE's ``cell_size``, the continuous warehouse's ``pixels_per_metre`` / ``lidar``).
        policy: TorchRL-style callable: takes the root tensordict ``[B]`` and returns it with the
            action set (e.g. a TensorDictModule). None: uniformly random actions.
        max_steps: stop after this many steps; None runs until ``env_index`` is done, which needs an
            env that declares an ``episode_limit`` (RWARE, the continuous warehouse).
        env_index: which environment of the batch to film.
        fps: frames per second of the video.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    path = Path(path)
    _video_writer(path)  # fail on a bad suffix or a missing dependency before playing
    _checked_fps(fps)
    env_index = index_in("env_index", env_index, env.batch_size[0] if env.batch_size else 1)
    step_limit = _episode_step_limit(env, max_steps)
    if render is None:
        def render(env: EnvBase) -> np.ndarray:
            return env.render(env_index, **render_options)
    frames = _play_and_render(env, policy or env.rand_action, step_limit, env_index, render)
    return write_video(frames, path, fps=fps)


def _episode_step_limit(env: EnvBase, max_steps: int | None) -> int | None:
    if max_steps is not None:
        return non_negative_int("max_steps", max_steps)
    base = getattr(env, "base_env", env)
    if getattr(base, "episode_limit", None) is None:
        raise ValueError("the env declares no episode_limit (no time or inactivity limit), so its episodes "
                         "may never end: pass max_steps")
    return None


def _play_and_render(env: EnvBase, policy: Callable[[TensorDictBase], TensorDictBase], step_limit: int | None,
                     env_index: int, render: Callable[[EnvBase], np.ndarray]) -> list[np.ndarray]:
    """Frames of environment ``env_index`` from a fresh reset until it is done or ``step_limit``."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        tensordict = env.reset()
        frames = [render(env)]
        steps = 0
        while step_limit is None or steps < step_limit:
            tensordict = policy(tensordict)
            if not isinstance(tensordict, TensorDictBase):
                raise TypeError(f"policy must return the tensordict with the action set, got "
                                f"{type(tensordict).__name__}")
            # step + render before any reset: the final frame must show the finished state.
            tensordict = env.step(tensordict)
            steps += 1
            frames.append(render(env))
            if bool(tensordict.get(("next", "done"))[env_index].any()):
                break
            tensordict = env.maybe_reset(step_mdp(tensordict))
    return frames
