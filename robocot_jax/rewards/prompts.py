"""`PromptEmbeddings`: the text side of every reward, embedded once per run on the host and passed in."""

from __future__ import annotations

from typing import Sequence

import flax.struct
import jax
import jax.numpy as jnp

from robocot_jax.encoders.base import Encoder, Params


@flax.struct.dataclass
class PromptEmbeddings:
    """Text embeddings `[N, D]` (float32).  A pytree: pass it to jitted reward functions as an argument.

    instruction: `[1, D]` the coarse task instruction (RoboCLIP, LIV, VLM-RM goal, the no-CoT ablation).
    positives:   `[P, D]` chain-of-thought sub-goal prompts z+ (RoboCoT).
    negatives:   `[Q, D]` failure prompts z- (RoboCoT; Q may be 0).
    baselines:   `[B, D]` VLM-RM baseline prompts (B may be 0).
    """

    instruction: jnp.ndarray
    positives: jnp.ndarray
    negatives: jnp.ndarray
    baselines: jnp.ndarray


def embed_prompts(
    encoder: Encoder,
    params: Params,
    instruction: str,
    positives: Sequence[str] = (),
    negatives: Sequence[str] = (),
    baselines: Sequence[str] = (),
) -> PromptEmbeddings:
    """Tokenise and encode all prompts in one `encode_text` call; empty groups become `[0, D]`."""
    if not isinstance(instruction, str) or not instruction.strip():
        raise ValueError(f"embed_prompts: instruction must be a non-empty string; got {instruction!r}")
    groups = [[instruction], list(positives), list(negatives), list(baselines)]
    for name, group in zip(("positives", "negatives", "baselines"), groups[1:]):
        if any(not isinstance(t, str) for t in group):
            raise ValueError(f"embed_prompts: {name} must be strings; got {group!r}")
    texts = [t for group in groups for t in group]
    tokens = jnp.asarray(encoder.tokenize(texts))
    embedded = jax.jit(encoder.encode_text)(params, tokens).astype(jnp.float32)
    bounds = [0]
    for group in groups:
        bounds.append(bounds[-1] + len(group))
    parts = [embedded[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    return PromptEmbeddings(*parts)
