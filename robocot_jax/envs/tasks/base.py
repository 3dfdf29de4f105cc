"""The Task protocol: what one MetaWorld task adds on top of the shared Sawyer env (`envs/env.py`).

A task is a small frozen dataclass mirroring one `metaworld.envs.sawyer_*_v3` class:
  * static data: its scene file, MetaWorld class name, hand/mocap bounds, hand_init_pos, the
    `_random_reset_space` (obj_low/high) and `goal_space` (goal_low/high);
  * `place(rand_vec)`: what `reset_model` writes before its `mj_forward` (model body/site positions and
    qpos entries), as pure JAX;
  * `init_vectors(rand_vec, sim)`: what `reset_model` stores after it (target_pos, obj_init_pos, ...);
  * `object_obs(sim, vectors)`: `_get_pos_objects` + `_get_quat_objects` as (pos, quat), flat;
  * `evaluate(obs, action, sim, vectors)`: `compute_reward` + `evaluate_state`'s info, with "success".
`Sim` gives name-based access to MJX kinematics (xpos = MetaWorld's `get_body_com`, site positions,
the tcp centre). See `envs/ADDING_A_TASK.md`.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from robocot_jax.envs.physics_native import pad_forces

Array = jax.Array


class Sim:
    """Name-based read access to an mjx.Data after kinematics; names resolve on the host MjModel.

    `pad_forces` maps a geom name to the finger pads' contact normal forces on it, `[left, right]`, as the
    physics backend read them after the step (`physics.make_advance`); `touching` needs them, except on a
    native `mujoco.MjData` (MetaWorld's own env in the parity tests), where it sums the contacts itself.
    """

    def __init__(self, model: mujoco.MjModel, data: mjx.Data, pad_forces: dict[str, Array] | None = None):
        self.model, self.data, self.pad_forces = model, data, pad_forces or {}

    def body_id(self, name: str) -> int:
        return self.model.body(name).id

    def body_com(self, name: str) -> Array:
        """MetaWorld's `get_body_com(name)`: gymnasium returns the body frame origin (data.xpos), not xipos."""
        return self.data.xpos[self.body_id(name)]

    def body_pos(self, name: str) -> Array:
        return self.data.xpos[self.body_id(name)]

    def body_quat(self, name: str) -> Array:
        return self.data.xquat[self.body_id(name)]

    def site_pos(self, name: str) -> Array:
        return self.data.site_xpos[self.model.site(name).id]

    def qpos(self, index: int) -> Array:
        return self.data.qpos[index]

    @property
    def hand_pos(self) -> Array:
        """MetaWorld's `get_endeff_pos()`: the `hand` body position."""
        return self.body_pos("hand")

    @property
    def tcp_center(self) -> Array:
        """MetaWorld's `tcp_center`: midpoint of the two finger end-effector sites."""
        return (self.site_pos("rightEndEffector") + self.site_pos("leftEndEffector")) / 2.0

    def touching(self, geom: str) -> Array:
        """MetaWorld's `touching_object`: 1.0 when both finger pads push on `geom` (force > 0), else 0.0;
        NaN where the backend does not read contact forces back (`warp`)."""
        if geom in self.pad_forces:
            force = jnp.asarray(self.pad_forces[geom])
        elif isinstance(self.data, mujoco.MjData):
            force = jnp.asarray(pad_forces(self.model, self.data, self.model.geom(geom).id))
        else:
            raise ValueError(f"no pad contact forces for geom {geom!r}: set it as the task's touch_geom "
                             f"(forces read: {sorted(self.pad_forces)})")
        return jnp.where(jnp.isnan(force).any(), jnp.nan, jnp.all(force > 0).astype(jnp.float32))

    @property
    def gripper_distance(self) -> Array:
        """Normalised finger opening, as in `_get_curr_obs_combined_no_goal`."""
        gap = jnp.linalg.norm(self.body_pos("rightclaw") - self.body_pos("leftclaw"))
        return jnp.clip(gap / 0.1, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class Placement:
    """What a task's reset writes into the model/state before the forward pass."""

    body_pos: dict[str, Array] = dataclasses.field(default_factory=dict)  # model.body(name).pos
    site_pos: dict[str, Array] = dataclasses.field(default_factory=dict)  # model.site(name).pos
    qpos: dict[int, Array] = dataclasses.field(default_factory=dict)  # qpos index -> value
    qvel: dict[int, Array] = dataclasses.field(default_factory=dict)  # qvel index -> value


@dataclasses.dataclass(frozen=True)
class Task:
    """Base class; subclasses set the fields below and override the four methods."""

    name: ClassVar[str]  # MetaWorld name, e.g. "drawer-open-v3"
    metaworld_class: ClassVar[str]  # e.g. "SawyerDrawerOpenEnvV3" (the parity reference)
    scene: ClassVar[str]  # assets/scenes/<scene>.json
    moved_bodies: ClassVar[tuple[str, ...]] = ()  # bodies whose model pos the reset sets
    moved_sites: ClassVar[tuple[str, ...]] = ()  # sites whose model pos the reset sets (goal markers)
    touch_geom: ClassVar[str | None] = None  # `_get_id_main_object`'s geom, where info reads `touching_main_object`
    # > 0: MetaWorld's hand reset (its 50 env steps, with any extra steps its reset_model adds) runs with the
    # episode's moved bodies, which push the objects or the hand during it; the env reruns it per episode
    # (`env.reset_to`), and reads `init_tcp` at the hand reset's end
    settle_steps: ClassVar[int] = 0

    hand_init_pos: tuple[float, float, float] = (0.0, 0.6, 0.2)
    hand_low: tuple[float, float, float] = (-0.2, 0.55, 0.05)
    hand_high: tuple[float, float, float] = (0.2, 0.75, 0.3)
    mocap_low: tuple[float, float, float] | None = None  # None: hand_low, as in SawyerXYZEnv
    mocap_high: tuple[float, float, float] | None = None
    obj_low: tuple[float, ...] = ()  # _random_reset_space
    obj_high: tuple[float, ...] = ()
    goal_low: tuple[float, ...] | None = None  # goal_space (None: hand bounds); clips the goal obs
    goal_high: tuple[float, ...] | None = None
    max_path_length: int = 500

    def sample_rand_vec(self, key: Array) -> Array:
        """`_get_state_rand_vec`: uniform over the task's random reset space."""
        low, high = jnp.asarray(self.obj_low), jnp.asarray(self.obj_high)
        return jax.random.uniform(key, low.shape, minval=low, maxval=high)

    def place(self, rand_vec: Array) -> Placement:
        raise NotImplementedError

    def init_vectors(self, rand_vec: Array, sim: Sim) -> dict[str, Array]:
        """Task vectors kept for the episode; must include `target_pos` (the goal observation)."""
        raise NotImplementedError

    def object_obs(self, sim: Sim, vectors: dict[str, Array]) -> Array:
        """Flat (pos, quat) of up to two objects, unpadded (7 or 14 values)."""
        raise NotImplementedError

    def evaluate(self, obs: Array, action: Array, sim: Sim, vectors: dict[str, Array]) -> tuple[Array, dict]:
        """(reward, info) like `evaluate_state`; info must hold float "success"."""
        raise NotImplementedError

    def goal_obs(self, vectors: dict[str, Array]) -> Array:
        """`_get_pos_goal` (override where MetaWorld does)."""
        return vectors["target_pos"]
