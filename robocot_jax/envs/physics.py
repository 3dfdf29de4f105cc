"""The one place that creates MJX models/data and steps them, so the physics backend stays swappable.

Backends: `"jax"` is MJX's JAX implementation (CPU and GPU); `"warp"` is MJX-Warp (CUDA GPU, see
`physics_warp.py`); `"native"` steps the same compiled scene in C MuJoCo through a host callback (CPU, see
`physics_native.py`; its mjx.Model/Data are the JAX ones, used for kinematics). Scenes whose file asks for it
step MetaWorld's own colliders on `native` and `warp` (`keeps_metaworld_colliders`), the primitives on `jax`
(the env option `colliders` picks either where the backend allows).
"""

from __future__ import annotations

import copy
from typing import Callable

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from robocot_jax.envs import physics_warp
from robocot_jax.envs.physics_native import PAD_GEOMS, NativeStepper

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


COLLIDERS = ("auto", "metaworld", "primitives")


def keeps_metaworld_colliders(backend: str, colliders: str = "auto") -> bool:
    """Whether `backend` steps MetaWorld's own model for scenes that ask for it (`scene.physics_model`).

    C MuJoCo (`native`) and MJX-Warp (`warp`) collide meshes and cylinders; MJX's JAX implementation does not.
    `colliders` overrides the backend's choice: "metaworld" (not on `jax`) or "primitives" (the scene file's
    stand-ins, which every backend can step: e.g. to tell a backend's contacts from MetaWorld's geometry).
    """
    if colliders not in COLLIDERS:
        raise ValueError(f"colliders {colliders!r} is not supported; choose one of {COLLIDERS}")
    if colliders == "metaworld" and check_backend(backend) == "jax":
        raise ValueError("colliders 'metaworld' needs a backend that collides meshes and cylinders (native, warp); "
                         "jax steps the scene's primitives")
    return check_backend(backend) != "jax" if colliders == "auto" else colliders == "metaworld"


def _without_collisions(mj_model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy with no colliding geoms: `native` uses its mjx.Model for kinematics only, and MJX's JAX build
    rejects geom pairs it cannot collide (MetaWorld's cylinders and meshes, see `keeps_metaworld_colliders`)."""
    model = copy.copy(mj_model)
    model.geom_contype[:] = 0
    model.geom_conaffinity[:] = 0
    return model


def put_model(mj_model: mujoco.MjModel, backend: str = "jax") -> mjx.Model:
    """Copy a compiled MjModel onto the default device as an mjx.Model."""
    if check_backend(backend) == "warp":
        return physics_warp.put_model(mj_model)
    return mjx.put_model(_without_collisions(mj_model) if backend == "native" else mj_model, impl="jax")


def make_data(mj_model: mujoco.MjModel, backend: str = "jax") -> mjx.Data:
    """A zero-state mjx.Data for `mj_model` (the env overwrites qpos/qvel/mocap at reset)."""
    if check_backend(backend) == "warp":
        return physics_warp.make_data(mj_model)
    return mjx.make_data(_without_collisions(mj_model) if backend == "native" else mj_model, impl="jax")


def make_advance(mj_model: mujoco.MjModel, backend: str, body_ids, nsteps: int, threads: int = 0,
                 touch_geom: str | None = None) -> Callable[[mjx.Model, mjx.Data, jax.Array], tuple]:
    """`advance(model, data, body_pos) -> (data, pad_force)` after `nsteps` physics steps on `backend` (no kinematics).

    `model` is the per-env mjx.Model (its `body_pos` rows `body_ids` already set to `body_pos`): the JAX
    backends step it; the native one sets `body_pos` on its own MjModel copies. `threads`: native only.
    `pad_force` is None without `touch_geom`; with it, the finger pads' contact normal forces on that geom,
    `[2]` (MetaWorld's `touching_object`, `physics_native.pad_forces`). C MuJoCo reads them after a forward pass
    at the new state, as MetaWorld does; MJX from the last step's own contacts (one physics step earlier: a
    second forward pass would double MJX's compile time and add a step's cost); MJX-Warp's contacts are not
    read back, so `warp` gives NaN."""
    if check_backend(backend) == "native":
        stepper = NativeStepper(mj_model, body_ids, nsteps, threads, touch_geom)
        return lambda model, data, body_pos: stepper(data, body_pos) if touch_geom else (stepper(data, body_pos), None)

    def advance(model, data, body_pos):
        data = jax.lax.fori_loop(0, nsteps, lambda _, d: step(model, d), data)
        if touch_geom is None:
            return data, None
        if backend == "warp":
            return data, jnp.full(2, jnp.nan)
        return data, _mjx_pad_forces(mj_model, data, touch_geom)

    return advance


def _mjx_pad_forces(mj_model: mujoco.MjModel, data: mjx.Data, geom: str) -> jax.Array:
    """`physics_native.pad_forces` on MJX's fixed contact list (inactive candidates carry zero force)."""
    contact, force = data._impl.contact, data._impl.efc_force
    target = mj_model.geom(geom).id
    on_geom = (contact.geom1 == target) | (contact.geom2 == target)
    pads = [mj_model.geom(name).id for name in PAD_GEOMS]
    rows = force[contact.efc_address]
    return jnp.stack([jnp.sum(jnp.where(on_geom & ((contact.geom1 == p) | (contact.geom2 == p)), rows, 0.0))
                      for p in pads])


def step(model: mjx.Model, data: mjx.Data) -> mjx.Data:
    """One physics step (forward dynamics + integration)."""
    return mjx.step(model, data)


def kinematics(model: mjx.Model, data: mjx.Data) -> mjx.Data:
    """Body/site/geom poses for the current qpos (what MetaWorld's `mj_forward` gives the observation)."""
    return mjx.kinematics(model, data)
