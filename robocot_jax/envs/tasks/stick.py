"""stick-push-v3 and stick-pull-v3 (MetaWorld's SawyerStickPushEnvV3 / SawyerStickPullEnvV3, reward v2):
grasp a stick and use it to push the thermos, or to hook its handle and pull it, to a goal.

The stick is a free body (qpos 9:16), the thermos slides on two joints (qpos 16:18, reset to (0, 0) for push
and (0, 0.09) for pull). Objects in the observation: the stick (pose) and the thermos's `insertion` site
(push: 9 cm further in y), zero quaternion. MetaWorld quirks kept, since rewards must equal MetaWorld's:
  * `obj_init_pos` is the fixed parent body `object`, not the thermos: it sets pull's caging margins and
    pull's lift test (the stick 2 cm above that body's height 0);
  * push's success needs the pads on the stick (`touching_main_object`), pull's needs the stick's end in
    the handle.
The thermos is pushed by MetaWorld's hand mesh: on C MuJoCo and Warp this scene steps MetaWorld's own
colliders (`metaworld_colliders` in `assets/scenes/stick.json`).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task
from robocot_jax.envs.tasks.pick import redrawn_rand_vec
from robocot_jax.envs.tasks.poses import xyzw_quat

STICK_QPOS, THERMOS_QPOS = 9, 16
STICK_Z = 0.02  # init_config stick_init_pos[2]


@dataclasses.dataclass(frozen=True)
class _StickTask(Task):
    scene: ClassVar[str] = "stick"
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    touch_geom: ClassVar[str | None] = "objGeom"
    thermos_qpos: ClassVar[tuple[float, float]]
    insertion_offset: ClassVar[tuple[float, float, float]]  # obs: thermos insertion site + this

    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)

    def sample_rand_vec(self, key):
        return redrawn_rand_vec(self, key, lambda v: jnp.linalg.norm(v[:2] - v[3:5]) < 0.1)

    @staticmethod
    def _stick_init(rand_vec):
        return jnp.concatenate([rand_vec[:2], jnp.array([STICK_Z])])

    def _target(self, rand_vec):
        raise NotImplementedError

    def place(self, rand_vec):
        stick = self._stick_init(rand_vec)
        qpos = {STICK_QPOS + i: stick[i] for i in range(3)}
        qpos |= {THERMOS_QPOS + i: jnp.asarray(self.thermos_qpos[i]) for i in range(2)}
        qvel = {STICK_QPOS + i: jnp.asarray(0.0) for i in range(6)} | {THERMOS_QPOS + i: jnp.asarray(0.0)
                                                                       for i in range(2)}
        return Placement(site_pos={"goal": self._target(rand_vec)}, qpos=qpos, qvel=qvel)

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": self._target(rand_vec), "stick_init_pos": self._stick_init(rand_vec),
                "obj_init_pos": sim.body_com("object")}

    def object_obs(self, sim: Sim, vectors):
        insertion = sim.site_pos("insertion") + jnp.asarray(self.insertion_offset)
        return jnp.concatenate([sim.body_com("stick"), xyzw_quat(sim.body_quat("stick")), insertion, jnp.zeros(4)])

    @staticmethod
    def _info(tcp_to_stick, success, grasp, grasp_reward, in_place, obj_to_target):
        return {"success": success, "near_object": (tcp_to_stick <= 0.03).astype(jnp.float32), "grasp_success": grasp,
                "grasp_reward": grasp_reward, "in_place_reward": in_place, "obj_to_target": obj_to_target}


@dataclasses.dataclass(frozen=True)
class StickPush(_StickTask):
    """Push the thermos with the grasped stick; success when the grasp holds and the thermos is within 12 cm."""

    name: ClassVar[str] = "stick-push-v3"
    metaworld_class: ClassVar[str] = "SawyerStickPushEnvV3"
    thermos_qpos: ClassVar[tuple[float, float]] = (0.0, 0.0)
    insertion_offset: ClassVar[tuple[float, float, float]] = (0.0, 0.09, 0.0)
    obj_low: tuple[float, ...] = (-0.08, 0.58, 0.000, 0.399, 0.55, 0.1319)  # stick xyz, then goal xyz
    obj_high: tuple[float, ...] = (-0.03, 0.62, 0.001, 0.401, 0.6, 0.1321)
    goal_low: tuple[float, ...] | None = (0.399, 0.55, 0.1319)
    goal_high: tuple[float, ...] | None = (0.401, 0.6, 0.1321)
    insertion_z: ClassVar[float] = 0.132  # the insertion site's height (the thermos only slides in x, y)

    def _target(self, rand_vec):
        return jnp.concatenate([rand_vec[3:5], jnp.array([self.insertion_z])])

    def evaluate(self, obs, action, sim, vectors):
        stick, container, target = obs[4:7] + jnp.array([0.015, 0.0, 0.0]), obs[11:14], vectors["target_pos"]
        stick_init, radius = vectors["stick_init_pos"], 0.12
        tcp_to_stick, stick_to_target = jnp.linalg.norm(stick - sim.tcp_center), jnp.linalg.norm(stick - target)
        stick_in_place = ru.tolerance(stick_to_target, bounds=(0, radius), sigmoid="long_tail",
                                      margin=jnp.linalg.norm(stick_init - target) - radius)
        container_to_target = jnp.linalg.norm(container - target)
        container_in_place = ru.tolerance(container_to_target, bounds=(0, radius), sigmoid="long_tail",
                                          margin=jnp.linalg.norm(vectors["obj_init_pos"] - target) - radius)
        grasped = ru.gripper_caging_reward(action, stick, stick_init, vectors["init_tcp"], sim.tcp_center,
                                           sim.body_pos("leftpad"), sim.body_pos("rightpad"), obj_radius=0.04,
                                           pad_success_thresh=0.05, object_reach_radius=0.01, xz_thresh=0.01,
                                           high_density=True)
        lifted = (tcp_to_stick < 0.02) & (obs[3] > 0) & (stick[2] - 0.01 > stick_init[2])
        reward = jnp.where(lifted, jnp.where(container_to_target <= radius, 10.0,
                                             2.0 + 5.0 * stick_in_place + 3.0 * container_in_place), grasped)
        grasped = jnp.where(lifted, 1.0, grasped)
        grasp = sim.touching(self.touch_geom) * ((obs[3] > 0) & (obs[6] - 0.01 > stick_init[2]))
        success = grasp * (jnp.linalg.norm(container - target) <= 0.12)
        return reward, self._info(tcp_to_stick, success, grasp, grasped, stick_in_place, container_to_target)


@dataclasses.dataclass(frozen=True)
class StickPull(_StickTask):
    """Hook the thermos's handle with the stick and pull it; success when inserted and within 12 cm."""

    name: ClassVar[str] = "stick-pull-v3"
    metaworld_class: ClassVar[str] = "SawyerStickPullEnvV3"
    thermos_qpos: ClassVar[tuple[float, float]] = (0.0, 0.09)
    insertion_offset: ClassVar[tuple[float, float, float]] = (0.0, 0.0, 0.0)
    hand_low: tuple[float, float, float] = (-0.5, 0.35, 0.05)
    obj_low: tuple[float, ...] = (-0.1, 0.55, 0.000, 0.35, 0.45, 0.0199)
    obj_high: tuple[float, ...] = (0.0, 0.65, 0.001, 0.45, 0.55, 0.0201)
    goal_low: tuple[float, ...] | None = (0.35, 0.45, 0.0199)
    goal_high: tuple[float, ...] | None = (0.45, 0.55, 0.0201)

    def _target(self, rand_vec):
        return jnp.concatenate([rand_vec[3:5], jnp.array([STICK_Z])])

    @staticmethod
    def _inserted(handle, end):
        return (end[0] >= handle[0]) & (jnp.abs(end[1] - handle[1]) <= 0.040) & (jnp.abs(end[2] - handle[2]) <= 0.060)

    def evaluate(self, obs, action, sim, vectors):
        stick, handle, target, radius = obs[4:7], obs[11:14], vectors["target_pos"], 0.05
        stick_init, obj_init, end = vectors["stick_init_pos"], vectors["obj_init_pos"], sim.site_pos("stick_end")
        offset, yz_scaling = jnp.array([0.05, 0.0, 0.0]), jnp.array([1.0, 1.0, 2.0])
        container = handle + offset
        tcp_to_stick, handle_to_target = jnp.linalg.norm(stick - sim.tcp_center), jnp.linalg.norm(handle - target)

        def tol(distance, margin):
            return ru.tolerance(distance, bounds=(0, radius), margin=margin, sigmoid="long_tail")

        stick_in_place = tol(jnp.linalg.norm((stick - container) * yz_scaling),
                             jnp.linalg.norm((stick_init - (obj_init + offset)) * yz_scaling))
        stick_in_place_2 = tol(jnp.linalg.norm(stick - target), jnp.linalg.norm(stick_init - target))
        container_in_place = tol(jnp.linalg.norm(container - target), jnp.linalg.norm(obj_init - target))
        grasped = ru.gripper_caging_reward(action, stick, obj_init, vectors["init_tcp"], sim.tcp_center,
                                           sim.body_pos("leftpad"), sim.body_pos("rightpad"), obj_radius=0.014,
                                           pad_success_thresh=0.05, object_reach_radius=0.01, xz_thresh=0.01,
                                           high_density=True)
        lifted = (tcp_to_stick < 0.02) & (obs[3] > 0) & (stick[2] - 0.01 > stick_init[2])
        grasped = jnp.where(lifted, 1.0, grasped)
        both = ru.hamacher_product(grasped, stick_in_place)
        inserted = self._inserted(handle, end)
        hooked = jnp.where(handle_to_target <= 0.12, 10.0,
                           1.0 + both + 5.0 + 2.0 * stick_in_place_2 + container_in_place)
        reward = jnp.where(lifted, jnp.where(inserted, hooked, 1.0 + both + 5.0 * stick_in_place), both)
        grasp = sim.touching(self.touch_geom) * ((obs[3] > 0) & (stick[2] - 0.02 > obj_init[2]))
        success = ((handle_to_target <= 0.12) & inserted).astype(jnp.float32)
        return reward, self._info(tcp_to_stick, success, grasp, grasped, stick_in_place, handle_to_target)
