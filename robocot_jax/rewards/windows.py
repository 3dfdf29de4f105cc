"""Where RoboCoT's windows sit in an episode, and how a clip's frames are resampled for the encoder.

An episode has n valid steps (a prefix of the padded length T; frame t is the observation after step t, and
reward t goes with it).  With stride S and window W >= S there are K = ceil(T / S) windows (static), window k:
- is given the steps  [k S, min((k+1) S, n))  -- so every valid step gets exactly one window, tail included;
- sees the frames     [max(0, e_k - W), e_k)  with e_k = min((k+1) S, n)  (its last frame is the last step it
  is given; early windows are shorter than W, clamped at frame 0);
- windows with k S >= n cover no valid step (their rewards are masked).
A clip [start, end) is resampled to F frames at indices start + round(i (len-1) / (F-1)), i = 0..F-1 (first and
last frame always included, frames repeated when len < F); F = 1 takes the last frame end - 1.
"""

from __future__ import annotations

import jax.numpy as jnp


def num_windows(num_steps: int, stride: int) -> int:
    return -(-num_steps // stride)


def episode_lengths(valid: jnp.ndarray) -> jnp.ndarray:
    """Valid steps per episode, `[..., T]` mask (a prefix) -> int32 `[...]`."""
    return jnp.sum(valid.astype(jnp.int32), axis=-1)


def window_bounds(lengths: jnp.ndarray, num_steps: int, window: int, stride: int) -> tuple[jnp.ndarray, jnp.ndarray]:
    """(starts, ends) int32 `[..., K]`: window k sees frames [starts, ends) (see the module doc)."""
    k = jnp.arange(num_windows(num_steps, stride), dtype=jnp.int32)
    ends = jnp.minimum((k + 1) * stride, lengths[..., None])
    starts = jnp.maximum(ends - window, 0)
    return starts, ends


def step_window_index(num_steps: int, stride: int) -> jnp.ndarray:
    """int32 `[T]`: the window whose reward step t receives (t // S)."""
    return jnp.arange(num_steps, dtype=jnp.int32) // stride


def resample_indices(starts: jnp.ndarray, ends: jnp.ndarray, num: int) -> jnp.ndarray:
    """int32 `[..., num]` frame indices of clips [starts, ends) (module doc); empty clips give index 0."""
    if num == 1:
        return jnp.maximum(ends - 1, 0)[..., None]
    span = jnp.maximum(ends - starts - 1, 0)[..., None].astype(jnp.float32)
    offsets = jnp.round(jnp.arange(num, dtype=jnp.float32) * span / (num - 1)).astype(jnp.int32)
    return starts[..., None] + offsets


def gather_frames(frames: jnp.ndarray, indices: jnp.ndarray) -> jnp.ndarray:
    """frames `[N, T, H, W, C]`, indices `[N, M]` -> `[N, M, H, W, C]`."""
    return jnp.take_along_axis(frames, indices[:, :, None, None, None], axis=1)
