"""Writing RGB frames as GIF (Pillow) or MP4 (imageio-ffmpeg) files, atomically; any environment's frames."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

VIDEO_SUFFIXES = (".gif", ".mp4")


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: int = 10) -> Path:
    """Write RGB frames (each ``[h, w, 3]`` uint8, all the same shape) to ``path`` atomically.

    ``.gif`` is written with Pillow and loops forever (consecutive identical frames are merged
    into one longer frame, so the playback time is unchanged); ``.mp4`` needs imageio with
    imageio-ffmpeg (``pip install 'warehouse-marl[video]'``) and is padded to even sides for
    H.264. The video is written to a temporary file next to ``path`` and renamed over it, so
    a failure never leaves a partial file. Parent directories are created; an existing regular
    file is replaced, anything else at ``path`` (a directory, ...) raises.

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
        _import_ffmpeg_imageio()
        return _write_mp4
    raise ValueError(f"Unsupported video suffix {path.suffix!r} in {str(path)!r}; valid suffixes: {list(VIDEO_SUFFIXES)}")


def _checked_fps(fps: float) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)) \
            or not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    return float(fps)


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
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=max(10, round(1000 / fps)), loop=0)


def _import_ffmpeg_imageio():
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (imageio's FFMPEG plugin needs it)
    except ImportError as error:
        raise RuntimeError("Writing .mp4 needs imageio with imageio-ffmpeg: pip install 'warehouse-marl[video]' "
                           "(or write a .gif, which only needs Pillow)") from error
    return imageio


def _write_mp4(frames: list[np.ndarray], path: Path, fps: float) -> None:
    imageio = _import_ffmpeg_imageio()
    height, width = frames[0].shape[:2]
    # H.264 in yuv420p needs even sides; pad with white rather than let ffmpeg rescale.
    pad = ((0, height % 2), (0, width % 2), (0, 0))
    with imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                            macro_block_size=2) as writer:
        for frame in frames:
            writer.append_data(np.pad(frame, pad, constant_values=255))


