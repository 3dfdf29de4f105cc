"""The one place that creates MJX models/data and steps them, so the physics backend stays swappable.

`backend="jax"` is MJX's JAX implementation (CPU and GPU). An MJX-Warp backend (`"warp"`, GPU only) is a
later issue; it will plug in here without touching the env code.
"""

from __future__ import annotations

import mujoco
from mujoco import mjx

BACKENDS = ("jax", "warp")  # warp: MJX-Warp on a CUDA GPU, see physics_warp.py


def check_backend(backend: str) -> str:
    """Return `backend` if supported, else raise naming the allowed values."""
    if backend not in BACKENDS:
        raise ValueError(f"physics backend {backend!r} is not supported; choose one of {BACKENDS}")
    return backend


def put_model(mj_model: mujoco.MjModel, backend: str = "jax") -> mjx.Model:
    """Copy a compiled MjModel onto the default device as an mjx.Model."""
    if check_backend(backend) == "warp":
        from robocot_jax.envs import physics_warp

        return physics_warp.put_model(mj_model)
    return mjx.put_model(mj_model, impl=backend)


def make_data(mj_model: mujoco.MjModel, backend: str = "jax") -> mjx.Data:
    """A zero-state mjx.Data for `mj_model` (the env overwrites qpos/qvel/mocap at reset)."""
    if check_backend(backend) == "warp":
        from robocot_jax.envs import physics_warp

        return physics_warp.make_data(mj_model)
    return mjx.make_data(mj_model, impl=backend)


def step(model: mjx.Model, data: mjx.Data) -> mjx.Data:
    """One physics step (forward dynamics + integration)."""
    return mjx.step(model, data)


def kinematics(model: mjx.Model, data: mjx.Data) -> mjx.Data:
    """Body/site/geom poses for the current qpos (what MetaWorld's `mj_forward` gives the observation)."""
    return mjx.kinematics(model, data)
