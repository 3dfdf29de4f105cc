"""The MJX-Warp physics backend: clear errors where it cannot run; on a CUDA GPU, the env steps with it."""

from __future__ import annotations

import importlib.util

import jax
import numpy as np
import pytest

from robocot_jax.envs import physics, physics_warp


def _cuda() -> bool:
    try:
        return bool(jax.devices("cuda")) and importlib.util.find_spec("warp") is not None
    except RuntimeError:
        return False


def test_warp_is_a_listed_backend_and_sizes_are_checked():
    assert physics.check_backend("warp") == "warp"
    assert physics_warp.WarpSizes(max_worlds=16, contacts_per_world=8).naconmax == 128
    with pytest.raises(ValueError, match="max_worlds"):
        physics_warp.WarpSizes(max_worlds=0)


@pytest.mark.skipif(_cuda(), reason="checks the error raised where MJX-Warp cannot run")
def test_warp_backend_without_gpu_raises_a_clear_error():
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>")
    with pytest.raises(RuntimeError, match="physics backend 'warp' needs"):
        physics.put_model(model, "warp")


@pytest.mark.slow
@pytest.mark.skipif(not _cuda(), reason="MJX-Warp needs a CUDA GPU and warp-lang")
def test_env_steps_with_warp_physics():
    """drawer-open on MJX-Warp: batched reset + 20 random steps stay finite and the hand moves."""
    from robocot_jax import envs

    env = envs.make("drawer-open-v3", backend="warp")
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), 8))
    step = jax.jit(jax.vmap(env.step))
    start = np.asarray(state.obs[:, :3])
    for i in range(20):
        actions = jax.random.uniform(jax.random.key(i), (8, 4), minval=-1.0, maxval=1.0)
        state = step(state, actions)
    obs = np.asarray(state.obs)
    assert np.isfinite(obs).all()
    assert np.abs(obs[:, :3] - start).max() > 1e-3
