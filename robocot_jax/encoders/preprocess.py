"""Frame preprocessing shared by every encoder, in JAX (jit/vmap friendly, static shapes).

The one pipeline: uint8 `[..., H, W, 3]` -> centre square crop (side min(H, W)) -> resize to `size x size`
(`jax.image.resize`, bicubic by default, antialiased when shrinking) -> float in [0, 1] -> `(x - mean) / std`.
Cropping first and then resizing places the same pixels as "resize the short side, then centre-crop"
(the torchvision/CLIP order) up to interpolation at the border; it never resizes pixels that are thrown away.
When the crop already has the target size the resize is skipped (no interpolation at all).
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)
HALF = (0.5, 0.5, 0.5)  # maps [0, 1] to [-1, 1]
RESIZE_METHODS = ("nearest", "bilinear", "bicubic", "lanczos3")


def center_crop_square(frames: jnp.ndarray) -> jnp.ndarray:
    """Centre crop `[..., H, W, C]` to `[..., S, S, C]` with S = min(H, W)."""
    height, width = frames.shape[-3], frames.shape[-2]
    side = min(height, width)
    top, left = (height - side) // 2, (width - side) // 2
    return frames[..., top : top + side, left : left + side, :]


def resize_square(frames: jnp.ndarray, size: int, method: str = "bicubic") -> jnp.ndarray:
    """Resize square float frames `[..., S, S, C]` to `[..., size, size, C]` (no-op when S == size)."""
    if method not in RESIZE_METHODS:
        raise ValueError(f"resize method must be one of {RESIZE_METHODS}; got {method!r}")
    if frames.shape[-3] != frames.shape[-2]:
        raise ValueError(f"resize_square needs square frames; got shape {tuple(frames.shape)}")
    if frames.shape[-3] == size:
        return frames
    shape = (*frames.shape[:-3], size, size, frames.shape[-1])
    return jax.image.resize(frames, shape, method=method, antialias=True)


def normalize(frames01: jnp.ndarray, mean: Sequence[float], std: Sequence[float]) -> jnp.ndarray:
    """`(x - mean) / std` per channel on float frames in [0, 1]."""
    mean_arr = jnp.asarray(mean, dtype=frames01.dtype)
    std_arr = jnp.asarray(std, dtype=frames01.dtype)
    return (frames01 - mean_arr) / std_arr


def preprocess_frames(
    frames: jnp.ndarray,
    *,
    size: int,
    mean: Sequence[float],
    std: Sequence[float],
    method: str = "bicubic",
    dtype: jnp.dtype = jnp.float32,
) -> jnp.ndarray:
    """uint8 `[..., H, W, 3]` -> normalised `dtype` `[..., size, size, 3]` (the pipeline in the module doc).

    Interpolation runs in float32 (bf16 resizing loses too much); the result is cast to `dtype` at the end.
    """
    x = center_crop_square(frames).astype(jnp.float32) / 255.0
    x = resize_square(x, size, method)
    if method != "nearest" and x.shape[-3] != frames.shape[-3]:
        x = jnp.clip(x, 0.0, 1.0)  # bicubic/lanczos overshoot
    return normalize(x, mean, std).astype(dtype)


def compute_dtype(name: str) -> jnp.dtype:
    """"fp32" | "bf16" -> the jnp dtype; anything else is an error naming the allowed values."""
    table = {"fp32": jnp.float32, "float32": jnp.float32, "bf16": jnp.bfloat16, "bfloat16": jnp.bfloat16}
    if name not in table:
        raise ValueError(f"dtype must be 'fp32' or 'bf16'; got {name!r}")
    return table[name]
