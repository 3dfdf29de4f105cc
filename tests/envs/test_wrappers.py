"""Batched wrapper: auto-reset with fresh randomisation, episode stats, shape errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from robocot_jax import envs
from robocot_jax.envs.wrappers import BatchedEnv


# The wrapper is pure JAX over any backend's state; CI runs it on the native backend, whose compile is about half
# MJX's (2-core CPU, cold cache, same load: 127.6 s native vs 239.9 s MJX); `pytest -m slow` runs it on MJX too.
@pytest.mark.parametrize("backend", ["native", pytest.param("jax", marks=pytest.mark.slow)])
def test_auto_reset_and_episode_stats(backend):
    env = BatchedEnv(envs.make("drawer-open-v3", episode_length=3, backend=backend), num_envs=2)
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    step = jax.jit(env.step)
    first_vecs = np.asarray(state.info["rand_vec"])
    assert first_vecs[0, 0] != first_vecs[1, 0]  # each env draws its own layout
    actions = jnp.tile(jnp.array([[0.0, 0.0, 1.0, -1.0]]), (2, 1))
    returns = np.zeros(2)
    for t in range(3):
        state = step(state, actions)
        returns += np.asarray(state.reward)
    assert np.all(np.asarray(state.done) == 1) and np.all(np.asarray(state.truncation) == 1)
    np.testing.assert_allclose(np.asarray(state.metrics["episode_return"]), returns, rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(state.metrics["episode_length"]), [3, 3])
    # the state was reset: step counter 0, a new layout, hand back at its reset position
    assert np.all(np.asarray(state.info["step"]) == 0)
    assert not np.allclose(np.asarray(state.info["rand_vec"]), first_vecs)
    assert not np.allclose(np.asarray(state.info["final_obs"]), np.asarray(state.obs))
    state = step(state, actions)
    np.testing.assert_allclose(np.asarray(state.metrics["episode_return"]), np.asarray(state.reward), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(state.metrics["episode_length"]), [1, 1])
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 4\)"):
        env.step(state, jnp.zeros((3, 4)))
