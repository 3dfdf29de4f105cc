"""Window placement: every valid step gets exactly one window, whose frames include that step's frame."""

from __future__ import annotations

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
    for total in list(range(1, 50)) + [77, 128, 500]:
        for length in sorted({0, 1, total // 2, total - 1, total}):
            starts, ends = (np.asarray(a) for a in windows.window_bounds(jnp.array(length), total, window, stride))
            k = np.arange(len(starts))
            given_from, given_to = k * stride, ends  # window k is given steps [kS, e_k)
            idx = np.asarray(windows.step_window_index(total, stride))
            assert len(starts) == -(-total // stride)
            for t in range(length):
                owners = np.flatnonzero((given_from <= t) & (t < given_to))
                assert owners.tolist() == [idx[t]], (total, length, t)
                assert starts[idx[t]] <= t < ends[idx[t]]  # the window sees the step's frame
            assert np.all(ends - starts <= window) and np.all(ends <= max(length, 0)) and np.all(starts >= 0)
            assert np.all((ends - starts == window) | (starts == 0))  # full length unless clamped at frame 0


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
    with pytest.raises(ValueError, match="temperature must be > 0"):
        RewardConfig(temperature=0.0)
    with pytest.raises(ValueError, match="vlmrm_alpha must be in"):
        RewardConfig(vlmrm_alpha=1.5)
    assert (RewardConfig().window, RewardConfig().stride, RewardConfig().temperature) == (30, 16, 1.0)
