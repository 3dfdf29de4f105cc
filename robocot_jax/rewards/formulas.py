"""The reward formulas on embeddings: pure jnp, any leading batch dims, no encoder involved."""

from __future__ import annotations

import jax
import jax.numpy as jnp

SIMILARITIES = ("dot", "cosine")


def l2_normalize(x: jnp.ndarray, eps: float = 1e-8) -> jnp.ndarray:
    return x / jnp.maximum(jnp.linalg.norm(x, axis=-1, keepdims=True), eps)


def check_similarity(kind: str, where: str = "") -> None:
    """Raise a clear error unless `kind` is one of SIMILARITIES; `where` prefixes the message ('encoder judge: ')."""
    if kind not in SIMILARITIES:
        raise ValueError(f"{where}similarity must be one of {SIMILARITIES}; got {kind!r}")


def similarity(video: jnp.ndarray, text: jnp.ndarray, kind: str) -> jnp.ndarray:
    """video `[..., D]`, text `[P, D]` -> `[..., P]` raw dot products or cosines."""
    check_similarity(kind)
    if kind == "cosine":
        video, text = l2_normalize(video), l2_normalize(text)
    return video @ text.T


def robocot_nce(positive: jnp.ndarray, negative: jnp.ndarray, temperature: float) -> jnp.ndarray:
    """Paper eq. 3 from similarities `[..., P]`, `[..., Q]` (Q >= 1) -> `[...]`, in log space.

    r = e^m / (e^m + Σ_- e^{s-/τ}) with m = max_+ s+/τ, i.e. r = sigmoid(m - logsumexp(s-/τ)): no overflow
    for any similarity scale (raw dot products of hundreds included).
    """
    if negative.shape[-1] == 0:
        raise ValueError("robocot_nce needs at least one failure prompt; use max_positive for the no-failure ablation")
    best = jnp.max(positive, axis=-1) / temperature
    return jax.nn.sigmoid(best - jax.nn.logsumexp(negative / temperature, axis=-1))


def max_positive(positive: jnp.ndarray) -> jnp.ndarray:
    """The no-failure-prompt ablation: max_+ s(z_v, z+) (raw similarity)."""
    return jnp.max(positive, axis=-1)


def vlmrm_reward(frame: jnp.ndarray, goal: jnp.ndarray, baseline: jnp.ndarray | None, alpha: float) -> jnp.ndarray:
    """VLM-RM: R = 1 - ‖(x - g) P‖² / 2, P = α ddᵀ/‖d‖² + (1 - α) I, d = g - b.

    x = normalised frame embedding `[..., D]`; g (b) = the normalised mean of the normalised goal (baseline)
    prompt embeddings `[G, D]` (`[B, D]`).  With unit x and g, α = 0 gives R = x·g, the cosine similarity.
    """
    x = l2_normalize(frame)
    g = l2_normalize(jnp.mean(l2_normalize(goal), axis=0))
    diff = x - g
    if alpha == 0.0:
        return 1.0 - 0.5 * jnp.sum(diff**2, axis=-1)
    if baseline is None or baseline.shape[0] == 0:
        raise ValueError(f"vlmrm_reward with alpha={alpha} needs baseline prompts; got none")
    d = g - l2_normalize(jnp.mean(l2_normalize(baseline), axis=0))
    d_unit = d / jnp.maximum(jnp.linalg.norm(d), 1e-8)
    along = (diff @ d_unit)[..., None] * d_unit  # (x - g) ddᵀ/‖d‖²  (P is symmetric)
    projected = alpha * along + (1.0 - alpha) * diff
    return 1.0 - 0.5 * jnp.sum(projected**2, axis=-1)


def cosine_reward(frame: jnp.ndarray, text: jnp.ndarray) -> jnp.ndarray:
    """LIV: cosine(frame embedding `[..., D]`, text embedding `[D]`)."""
    return l2_normalize(frame) @ l2_normalize(text)
