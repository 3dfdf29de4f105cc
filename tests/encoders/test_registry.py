"""Encoder registry and shared preprocessing."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from robocot_jax.encoders import ENCODERS, get_encoder
from robocot_jax.encoders.preprocess import center_crop_square, compute_dtype, preprocess_frames


def test_registry_builds_and_rejects():
    assert {"clip", "default"} <= set(ENCODERS)
    assert get_encoder("default", vocab=["a"]).name == "default"
    assert get_encoder("clip").num_frames == 1
    with pytest.raises(ValueError, match=r"unknown encoder 'vip'; registered: \["):
        get_encoder("vip")


def test_preprocess_crop_resize_normalise():
    frames = np.zeros((1, 4, 6, 3), np.uint8)
    frames[:, :, 1:5] = 255  # the centre 4x4 square is white, the 1-pixel side bands black
    crop = center_crop_square(jnp.asarray(frames))
    assert crop.shape == (1, 4, 4, 3) and int(crop.min()) == 255
    # no resize at the target size; (1 - 0.5) / 0.5 = 1
    out = preprocess_frames(jnp.asarray(frames), size=4, mean=(0.5,) * 3, std=(0.5,) * 3)
    np.testing.assert_allclose(out, 1.0)
    big = preprocess_frames(jnp.asarray(frames), size=8, mean=(0.0,) * 3, std=(1.0,) * 3, dtype=jnp.bfloat16)
    assert big.shape == (1, 8, 8, 3) and big.dtype == jnp.bfloat16
    np.testing.assert_allclose(np.asarray(big, np.float32), 1.0, atol=1e-2)  # constant image stays constant
    with pytest.raises(ValueError, match="resize method must be one of"):
        preprocess_frames(jnp.asarray(frames), size=8, mean=(0,) * 3, std=(1,) * 3, method="area")
    with pytest.raises(ValueError, match="dtype must be 'fp32' or 'bf16'; got 'fp16'"):
        compute_dtype("fp16")


def test_shipped_weights_name_the_assets_folder_or_none():
    from robocot_jax.encoders import shipped_weights

    assert (shipped_weights("default") / "params.safetensors").is_file()  # the shipped default encoder
    assert shipped_weights("clip") is None  # no CLIP weights ship (none can be downloaded here)
    with pytest.raises(ValueError, match=r"unknown encoder 'vip'; registered: \["):
        shipped_weights("vip")
