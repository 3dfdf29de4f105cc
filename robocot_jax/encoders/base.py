"""The one video/text encoder interface every reward and judge uses.

An `Encoder` bundles pure functions over a params pytree:
- `encode_video(params, frames)`: frames uint8 `[B, T, H, W, 3]` (raw 0-255 RGB, any H, W accepted by
  the encoder's preprocessing) -> float32 `[B, D]`. Preprocessing (resize, crop, normalise) happens
  inside and is documented per encoder.
- `encode_text(params, tokens)`: int32 `[P, L]` -> float32 `[P, D]`.
- `tokenize(texts)`: list of strings -> int32 numpy `[P, L]` (host side, done once per run).
- `num_frames`: the clip length T the video tower expects.  Image encoders (CLIP) have 1: `encode_video`
  takes `[B, 1, H, W, 3]`, and the reward decides how a video maps to frames (per-frame rewards, or a
  window's last frame / mean of resampled frame embeddings: `RewardConfig.image_pooling`).
- `similarity`: "dot" (raw dot product, S3D/VideoCLIP) or "cosine" (normalised, CLIP-style).
Both encode functions are jit-compatible and vmap-compatible.  `dtype` selects bf16 or fp32 compute.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

import jax.numpy as jnp
import numpy as np

Params = Any


@dataclasses.dataclass(frozen=True)
class Encoder:
    name: str
    init: Callable[[Any], Params]  # key -> params (random init, for tests and training from scratch)
    encode_video: Callable[[Params, jnp.ndarray], jnp.ndarray]
    encode_text: Callable[[Params, jnp.ndarray], jnp.ndarray]
    tokenize: Callable[[Sequence[str]], np.ndarray]
    num_frames: int
    embed_dim: int
    similarity: str = "dot"  # "dot" | "cosine"
    min_size: int = 32  # smallest H/W accepted


def nce_temperature(encoder: Encoder, params: Params):
    """τ for softmax/NCE over `encoder`'s similarities (eq. 3, the encoder judge): 1 for raw dot products (the
    paper's τ = 1 with VideoCLIP/S3D); for cosine encoders the model's own learned temperature 1/exp(logit_scale)
    (capped at scale 100 as in CLIP training), else 0.01. At τ = 1, cosines in [-1, 1] squeeze eq. 3 into a
    narrow band; the learned scale is what the encoder's contrastive training calibrated."""
    if encoder.similarity == "dot":
        return 1.0
    if isinstance(params, dict) and "logit_scale" in params:
        return 1.0 / jnp.exp(jnp.clip(jnp.asarray(params["logit_scale"], jnp.float32), 0.0, jnp.log(100.0)))
    return 0.01


def check_frames(frames: jnp.ndarray, *, num_frames: int | None, min_size: int, name: str) -> None:
    """Raise ValueError naming the expected layout when frames are not uint8 [B, T, H, W, 3]."""
    shape = tuple(frames.shape)
    expected = f"uint8 [B, {num_frames if num_frames else 'T'}, H, W, 3] with H, W >= {min_size}"
    if frames.ndim != 5 or shape[-1] != 3:
        raise ValueError(f"{name}: frames must be {expected}; got shape {shape}")
    if frames.dtype != jnp.uint8:
        raise ValueError(f"{name}: frames must be {expected}; got dtype {frames.dtype}")
    if num_frames is not None and shape[1] != num_frames:
        raise ValueError(f"{name}: frames must be {expected}; got T={shape[1]} in shape {shape}")
    if shape[2] < min_size or shape[3] < min_size:
        raise ValueError(f"{name}: frames must be {expected}; got H, W = {shape[2]}, {shape[3]}")
