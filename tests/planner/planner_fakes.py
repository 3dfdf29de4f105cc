"""A tiny fake `Encoder` whose verdicts the judge tests can predict from a frame's colour."""

import jax.numpy as jnp
import numpy as np

from robocot_jax.encoders.base import Encoder


def fake_encoder(similarity="dot"):
    """Video embedding = (mean red, mean blue) / 255 * 10; text "... is open" -> (1, 0), anything else -> (0, 1)."""
    table = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

    def encode_video(params, frames):
        rgb = frames.astype(jnp.float32).mean(axis=(1, 2, 3)) / 255.0
        return params["scale"] * jnp.stack([rgb[:, 0], rgb[:, 2]], axis=-1)

    return Encoder(name="fake", init=lambda key: {"scale": jnp.float32(10.0)}, encode_video=encode_video,
                   encode_text=lambda params, tokens: table[tokens[:, 0]],
                   tokenize=lambda texts: np.array([[1 if "is open" in t else 2] for t in texts], np.int32),
                   num_frames=2, embed_dim=2, similarity=similarity, min_size=8)
