"""The one place that creates MJX models/data and steps them, so the physics backend stays swappable.

Backends: `"jax"` is MJX's JAX implementation (CPU and GPU); `"warp"` is MJX-Warp (CUDA GPU, see
`physics_warp.py`); `"native"` steps the same compiled scene in C MuJoCo through a host callback (CPU, see
`physics_native.py`; its mjx.Model/Data are the JAX ones, used for kinematics).
"""

from __future__ import annotations

from typing import Callable

import jax
import mujoco
from mujoco import mjx

BACKENDS = ("jax", "warp", "native")


def check_backend(backend: str) -> str:
    """Return `backend` if supported, else raise naming the allowed values."""
    if backend not in BACKENDS:
        raise ValueError(f"physics backend {backend!r} is not supported; choose one of {BACKENDS}")
    return backend


def resolve_backend(backend: str) -> str:
    """`"auto"` -> `"native"` where JAX's default device is a CPU, else `"jax"`; other names are checked."""
    if backend != "auto":
        return check_backend(backend)
    return "native" if jax.default_backend() == "cpu" else "jax"


def needs_margin_shells(backend: str) -> bool:
    """Whether `backend` needs the scene's `inflate` boxes grown into margin shells (`scene.build_physics_model`).

    MJX's box-box test ignores margins, so `jax` needs them; C MuJoCo (`native`) applies margins itself. `warp`
    keeps them until its contacts are checked without (it has not run on a GPU here yet).
    """
    return check_backend(backend) != "native"


def put_model(mj_model: mujoco.MjModel, backend: str = "jax") -> mjx.Model:
    """Copy a compiled MjModel onto the default device as an mjx.Model."""
    if check_backend(backend) == "warp":
        from robocot_jax.envs import physics_warp

        return physics_warp.put_model(mj_model)
    return mjx.put_model(mj_model, impl="jax")


def make_data(mj_model: mujoco.MjModel, backend: str = "jax") -> mjx.Data:
    """A zero-state mjx.Data for `mj_model` (the env overwrites qpos/qvel/mocap at reset)."""
    if check_backend(backend) == "warp":
        from robocot_jax.envs import physics_warp

        return physics_warp.make_data(mj_model)
    return mjx.make_data(mj_model, impl="jax")


def make_advance(mj_model: mujoco.MjModel, backend: str, body_ids, nsteps: int,
                 threads: int = 0) -> Callable[[mjx.Model, mjx.Data, jax.Array], mjx.Data]:
    """`advance(model, data, body_pos) -> data` after `nsteps` physics steps on `backend` (no kinematics).

    `model` is the per-env mjx.Model (its `body_pos` rows `body_ids` already set to `body_pos`): the JAX
    backends step it; the native one sets `body_pos` on its own MjModel copies. `threads`: native only."""
    if check_backend(backend) == "native":
        from robocot_jax.envs.physics_native import NativeStepper

        stepper = NativeStepper(mj_model, body_ids, nsteps, threads)
        return lambda model, data, body_pos: stepper(data, body_pos)
    return lambda model, data, body_pos: jax.lax.fori_loop(0, nsteps, lambda _, d: step(model, d), data)


def step(model: mjx.Model, data: mjx.Data) -> mjx.Data:
    """One physics step (forward dynamics + integration)."""
    return mjx.step(model, data)


def kinematics(model: mjx.Model, data: mjx.Data) -> mjx.Data:
    """Body/site/geom poses for the current qpos (what MetaWorld's `mj_forward` gives the observation)."""
    return mjx.kinematics(model, data)
