"""The native physics backend: C MuJoCo behind jax.pure_callback equals a plain MuJoCo loop, under jit and
nested vmap, for any thread count, with per-env body positions; in the env it tracks MetaWorld."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from robocot_jax.config import TrainConfig, validate
from robocot_jax.envs import physics
from robocot_jax.envs.metaworld import parity, reference
from robocot_jax.envs.physics_native import NativeStepper

# A ball that falls onto a wall body the env would move per episode (body 2), pushed by an actuator.
XML = """<mujoco><option timestep="0.005"/>
  <worldbody><geom type="plane" size="2 2 .1"/>
    <body name="ball" pos="0 0 .1"><freejoint/><geom name="b" size=".05" mass=".1"/></body>
    <body name="wall" pos=".2 0 .1"><geom type="box" size=".02 .3 .1"/></body>
    <body name="slider" pos="0 .5 .05"><joint name="s" type="slide" axis="1 0 0"/><geom size=".04" mass=".2"/></body>
  </worldbody><actuator><motor joint="s" gear="1"/></actuator></mujoco>"""


def _reference(qpos, qvel, ctrl, wall, nsteps):
    """Plain MuJoCo, one env at a time, with the state cast to float32 between calls as the backend does."""
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    model.body_pos[2] = wall
    data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, ctrl
    for _ in range(nsteps):
        mujoco.mj_step(model, data)
    return data.qpos.astype(np.float32)


def test_native_stepper_equals_plain_mujoco_under_jit_and_nested_vmap():
    model = mujoco.MjModel.from_xml_string(XML)
    d0 = mjx.make_data(model)
    rng = np.random.default_rng(0)
    seeds, envs, nsteps = 2, 3, 20
    qpos = np.broadcast_to(model.qpos0, (seeds, envs, model.nq)).astype(np.float32).copy()
    qpos[..., 0] += rng.uniform(0.05, 0.2, (seeds, envs))  # ball x: some hit the wall, some not
    qvel = rng.normal(0, 0.5, (seeds, envs, model.nv)).astype(np.float32)
    ctrl = rng.uniform(-1, 1, (seeds, envs, model.nu)).astype(np.float32)
    walls = np.stack([np.full((seeds, envs), x) for x in (0.2, 0.0, 0.1)], -1).astype(np.float32)
    walls[..., 0] = rng.uniform(0.15, 0.3, (seeds, envs))
    results = []
    for threads in (1, 3):
        stepper = NativeStepper(model, np.array([2]), nsteps, threads=threads)

        def one(q, v, c, w):
            return stepper(d0.replace(qpos=q, qvel=v, ctrl=c), w[None]).qpos

        out = jax.jit(jax.vmap(jax.vmap(one)))(qpos, qvel, ctrl, walls)
        results.append(np.asarray(out))
    np.testing.assert_array_equal(results[0], results[1])  # thread count does not change results
    for s in range(seeds):
        for e in range(envs):
            want = _reference(qpos[s, e], qvel[s, e], ctrl[s, e], walls[s, e], nsteps)
            np.testing.assert_allclose(results[0][s, e], want, atol=1e-6)
    moved = results[0][..., 0] - qpos[..., 0]
    assert np.ptp(moved) > 1e-3, "envs with different states/walls should end in different places"


def test_native_stepper_rejects_bad_sizes():
    model = mujoco.MjModel.from_xml_string(XML)
    with pytest.raises(ValueError, match="nsteps"):
        NativeStepper(model, np.array([], np.int64), 0)
    with pytest.raises(ValueError, match="threads"):
        NativeStepper(model, np.array([], np.int64), 1, threads=-1)


def test_backend_names_and_auto_resolution():
    assert "native" in physics.BACKENDS
    assert physics.resolve_backend("auto") == ("native" if jax.default_backend() == "cpu" else "jax")
    with pytest.raises(ValueError, match="native"):
        physics.resolve_backend("bullet")
    with pytest.raises(ValueError, match="physics must be one of"):
        validate(dataclasses.replace(TrainConfig(), physics="bullet"))


def test_native_env_tracks_metaworld_hand():
    """button-press-topdown on the native backend: MetaWorld's reset obs and 50 shared random actions."""
    from robocot_jax import envs

    env = envs.make("button-press-topdown-v3", backend="native", native_threads=2)
    ref = reference.reference_env("button-press-topdown-v3")
    vecs = reference.rand_vecs(ref, 2, seed=0)
    assert parity.reset_obs_error(env, ref, vecs) <= 1e-3
    assert 1000 * parity.hand_tracking_error(env, ref, vecs, steps=50, seed=0) <= 5.0
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert bool(jnp.isfinite(jax.jit(env.step)(state, jnp.ones(4)).obs).all())


def test_train_config_native_threads_reaches_the_env():
    from robocot_jax.training import wiring

    cfg = validate(dataclasses.replace(TrainConfig(), task="button-press-topdown-v3", physics="native", native_threads=3))
    assert wiring.make_env(cfg).config.native_threads == 3


def test_native_backend_keeps_metaworld_box_sizes():
    """The native env's model has no MJX margin shells (C MuJoCo applies the fingers' margin); the jax env's has."""
    from robocot_jax import envs

    native, mjx_env = (envs.make("drawer-close-v3", backend=b) for b in ("native", "jax"))
    grown = mjx_env.mj_model.geom_gap > 0
    assert grown.any() and not (native.mj_model.geom_gap > 0).any()
    np.testing.assert_allclose(mjx_env.mj_model.geom_size[grown], native.mj_model.geom_size[grown] + 0.001)


def test_colliders_option_picks_metaworld_geoms_or_the_primitives_and_refuses_what_cannot_run():
    """button-press-v3's scene lists MetaWorld's own colliders: `native` steps them (meshes, cylinders) by default,
    `colliders="primitives"` gives the scene file's stand-ins (the `jax` model, without margin shells on native)."""
    from robocot_jax import envs

    def kinds(env):
        m = env.mj_model
        return {int(t) for t, c in zip(m.geom_type, m.geom_contype | m.geom_conaffinity) if c}

    own = envs.make("button-press-v3", backend="native")
    stand_ins = envs.make("button-press-v3", backend="native", colliders="primitives")
    assert {mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_CYLINDER} <= kinds(own)
    assert not {mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_CYLINDER} & kinds(stand_ins)
    assert kinds(stand_ins) == kinds(envs.make("button-press-v3", backend="jax"))
    assert not (stand_ins.mj_model.geom_gap > 0).any()
    assert envs.make("button-press-v3", backend="native", colliders="metaworld").mj_model.ngeom == own.mj_model.ngeom
    with pytest.raises(ValueError, match="colliders 'metaworld' needs a backend .*native, warp"):
        envs.make("button-press-v3", backend="jax", colliders="metaworld")
    with pytest.raises(ValueError, match=r"colliders 'mesh' is not supported; choose one of \('auto', 'metaworld'"):
        envs.make("button-press-v3", backend="native", colliders="mesh")


def test_check_and_bench_refuse_colliders_a_backend_cannot_step_in_one_line(capsys):
    from robocot_jax import bench
    from robocot_jax.envs.metaworld import check

    assert check.main(["--tasks", "reach-v3", "--physics", "jax", "--colliders", "metaworld"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: colliders 'metaworld' needs") and "\n" not in err
    assert bench.main(["env", "--tasks", "reach-v3", "--backend", "jax", "--colliders", "metaworld"]) == 2
    err = capsys.readouterr().err.strip()
    assert "colliders 'metaworld' needs" in err and "\n" not in err
