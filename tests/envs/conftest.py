"""Session-scoped envs so each task's jitted reset/step compiles once per test session, and the drawer scene's
states and reference frames shared by the render-backend tests."""

import functools

import pytest

from robocot_jax import envs
from robocot_jax.envs import parity, reference
from robocot_jax.envs.render_backends import make_renderer

from drawer_scene import MOVED, SIZE, drawer_states  # tests/envs/drawer_scene.py

BATCH = parity.CHUNK  # one compiled batch size per task serves every test and envs.check


@functools.lru_cache(maxsize=None)
def _pair(name: str):
    env = envs.make(name)
    ref = reference.reference_env(name)
    return env, ref, reference.rand_vecs(ref, BATCH, seed=0)


@pytest.fixture(scope="session")
def task_pair():
    """`task_pair(name) -> (our env, MetaWorld env, rand_vecs [BATCH, d])`, cached for the session."""
    return _pair


@pytest.fixture(scope="session")
def drawer():
    """(MetaWorld drawer visual model, 4 distinct SimStates): `drawer_scene.drawer_states`."""
    return drawer_states()


@pytest.fixture(scope="session")
def reference_frames(drawer):
    """`mujoco.Renderer` frames (corner2, SIZE, MetaWorld's options) of the `drawer` states."""
    model, states = drawer
    with make_renderer("renderer", model, "corner2", SIZE, **MOVED) as renderer:
        return renderer.render(states)
