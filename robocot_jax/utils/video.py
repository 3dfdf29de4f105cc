"""Write uint8 frames [T, H, W, 3] as MP4 (imageio-ffmpeg installed) or GIF (Pillow) otherwise; read such a GIF back.

Pillow merges identical consecutive GIF frames into one frame of the summed duration (a parked hand gives long
runs of them), so GIF frames carry their duration in milliseconds and `read_gif_frames` expands them again."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def has_ffmpeg() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401

        return True
    except ImportError:
        return False


FPS = 20  # frames per second of the videos written, and the frame duration `read_gif_frames` counts in


def write_video(path_without_suffix: str | Path, frames: np.ndarray, fps: int = FPS) -> Path:
    """Returns the written path (suffix .mp4 or .gif)."""
    import imageio.v2 as imageio

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"video frames must be uint8 [T, H, W, 3]; got {frames.dtype} {frames.shape}")
    if has_ffmpeg():
        path = Path(f"{path_without_suffix}.mp4")
        imageio.mimwrite(path, list(frames), fps=fps, macro_block_size=1)
    else:
        path = Path(f"{path_without_suffix}.gif")
        imageio.mimwrite(path, list(frames), duration=1000.0 / fps, loop=0)  # Pillow reads milliseconds
    return path


def read_gif_frames(path: str | Path, fps: int = FPS) -> np.ndarray:
    """uint8 [T, H, W, 3] of a `write_video` GIF, each stored frame repeated duration / (1000 / fps) times (merged
    duplicates restored).  GIFs written before durations were stored (duration 0) come back as stored."""
    from PIL import Image, ImageSequence

    frames = []
    with Image.open(path) as im:
        for frame in ImageSequence.Iterator(im):
            repeats = max(1, round((frame.info.get("duration") or 0) * fps / 1000.0))
            frames += [np.asarray(frame.convert("RGB"))] * repeats
    return np.stack(frames)
