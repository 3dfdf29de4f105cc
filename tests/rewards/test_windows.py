"""Window placement: every valid step gets exactly one window, whose frames include that step's frame."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from robocot_jax.rewards import windows
from robocot_jax.rewards.config import RewardConfig


def test_hand_worked_example():
    # T = 40 padded, n = 37 valid, W = 30, S = 16: K = ceil(40/16) = 3 windows,
    # ends e_k = min(16(k+1), 37) = [16, 32, 37], starts max(0, e - 30) = [0, 2, 7].
    starts, ends = windows.window_bounds(jnp.array(37), 40, 30, 16)
    np.testing.assert_array_equal(starts, [0, 2, 7])
    np.testing.assert_array_equal(ends, [16, 32, 37])
    idx = np.asarray(windows.step_window_index(40, 16))
    assert idx[15] == 0 and idx[16] == 1 and idx[36] == 2  # the tail steps 32..36 get window 2 (not a copy)


@pytest.mark.parametrize("window,stride", [(30, 16), (16, 16), (5, 2), (8, 3), (1, 1), (40, 7)])
def test_every_step_exactly_once(window, stride):
    # Window k's bounds depend on k and n only, so the bounds for a padded length T are the first ceil(T/S)
    # of those for T = 500: one call covers every n in 0..500 (incl. n < W and n not a multiple of S).
    for total in [1, 2, 15, 16, 17, 31, 77, 500]:
        shape = jax.eval_shape(lambda n: windows.window_bounds(n, total, window, stride)[0], jnp.zeros(3, jnp.int32))
        assert shape.shape == (3, -(-total // stride))
    lengths = np.arange(501)
    starts, ends = (np.asarray(a) for a in windows.window_bounds(jnp.asarray(lengths), 500, window, stride))
    idx = np.asarray(windows.step_window_index(500, stride))
    k = np.arange(starts.shape[1])
    for length, s, e in zip(lengths, starts, ends):
        steps = np.arange(length)[:, None]
        owners = (k * stride <= steps) & (steps < e)  # window k is given steps [kS, e_k)
        assert np.all(owners.sum(1) == 1) and np.all(np.argmax(owners, 1) == idx[:length]), length
        assert np.all((s[idx[:length]] <= steps[:, 0]) & (steps[:, 0] < e[idx[:length]]))  # sees its frame
        assert np.all(e - s <= window) and np.all(e <= length) and np.all(s >= 0)
        assert np.all((e - s == window) | (s == 0))  # full length unless clamped at frame 0


def test_resample_indices():
    # clip [2, 32), F = 4: span 29, offsets round(i 29 / 3) = [0, 10, 19, 29] -> [2, 12, 21, 31]
    np.testing.assert_array_equal(windows.resample_indices(jnp.array(2), jnp.array(32), 4), [2, 12, 21, 31])
    np.testing.assert_array_equal(windows.resample_indices(jnp.array(2), jnp.array(32), 1), [31])  # last frame
    # short clip [0, 2) to 4 frames: round([0, 1/3, 2/3, 1]) = [0, 0, 1, 1]
    np.testing.assert_array_equal(windows.resample_indices(jnp.array(0), jnp.array(2), 4), [0, 0, 1, 1])
    np.testing.assert_array_equal(windows.resample_indices(jnp.array(0), jnp.array(0), 3), [0, 0, 0])  # empty


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="stride <= window"):
        RewardConfig(window=8, stride=16)
    with pytest.raises(ValueError, match="method must be one of"):
        RewardConfig(method="vip")
    with pytest.raises(ValueError, match="temperature must be > 0, or 0 for the encoder's default"):
        RewardConfig(temperature=-1.0)
    with pytest.raises(ValueError, match="vlmrm_alpha must be in"):
        RewardConfig(vlmrm_alpha=1.5)
    assert (RewardConfig().window, RewardConfig().stride, RewardConfig().temperature) == (30, 16, 0.0)
