"""door-open-v3 and door-close-v3 (MetaWorld's SawyerDoorEnvV3 / SawyerDoorCloseEnvV3, reward v2).

The safe's door swings on `doorjoint` (qpos 9, range [-2, 0]; 0 is shut, -pi/2 wide open). The object
observation is the pose of the handle mesh geom, which the physics model drops (meshes are visual-only):
we rebuild it from the door body's pose and the geom's fixed offset in the visual model (`poses.geom_pose`).
Its quaternion is scipy's `Rotation.as_quat()` convention (x, y, z, w), as MetaWorld uses (`poses.xyzw_quat`).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task
from robocot_jax.envs.tasks.poses import geom_pose, xyzw_quat

DOOR_QPOS = 9  # doorjoint (qpos and qvel index)


def handle_pose(sim: Sim) -> tuple[jnp.ndarray, jnp.ndarray]:
    """MetaWorld's `_get_pos_objects` (handle geom xpos) and `_get_quat_objects` (x, y, z, w)."""
    pos, quat = geom_pose(sim, "door", "handle")
    return pos, xyzw_quat(quat)


@dataclasses.dataclass(frozen=True)
class _DoorTask(Task):
    scene: ClassVar[str] = "door"
    moved_bodies: ClassVar[tuple[str, ...]] = ("door",)
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    door_angle: ClassVar[float]  # the reset's `_set_obj_xyz`
    target_offset: ClassVar[tuple[float, float, float]]

    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    obj_low: tuple[float, ...] = (0.0, 0.85, 0.15)
    obj_high: tuple[float, ...] = (0.1, 0.95, 0.15)

    def _target(self, rand_vec):
        return rand_vec + jnp.asarray(self.target_offset)

    def place(self, rand_vec):
        return Placement(body_pos={"door": rand_vec}, site_pos={"goal": self._target(rand_vec)},
                         qpos={DOOR_QPOS: jnp.asarray(self.door_angle)}, qvel={DOOR_QPOS: jnp.asarray(0.0)})

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": self._target(rand_vec), "obj_init_pos": rand_vec}

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate(handle_pose(sim))


@dataclasses.dataclass(frozen=True)
class DoorOpen(_DoorTask):
    """Pull the door open by its handle; success when the handle is within 8 cm (in x) of the goal."""

    name: ClassVar[str] = "door-open-v3"
    metaworld_class: ClassVar[str] = "SawyerDoorEnvV3"
    door_angle: ClassVar[float] = 0.0
    target_offset: ClassVar[tuple[float, float, float]] = (-0.3, -0.45, 0.0)
    hand_init_pos: tuple[float, float, float] = (0.0, 0.6, 0.2)
    goal_low: tuple[float, ...] | None = (-0.3, 0.4, 0.1499)
    goal_high: tuple[float, ...] | None = (-0.2, 0.5, 0.1501)

    @staticmethod
    def _reward_pos(obs, theta):
        """`SawyerDoorEnvV3._reward_pos`: (ready_to_open, opened)."""
        hand, door = obs[:3], obs[4:7] + jnp.array([-0.05, 0.0, 0.0])
        threshold = 0.12
        radius = jnp.linalg.norm(hand[:2] - door[:2])
        floor = jnp.where(radius <= threshold, 0.0, 0.04 * jnp.log(jnp.maximum(radius - threshold, 1e-12)) + 0.4)
        below = ru.tolerance(floor - hand[2], bounds=(0.0, 0.01), margin=floor / 2.0, sigmoid="long_tail")
        above_floor = jnp.where(hand[2] >= floor, 1.0, below)
        in_place = ru.tolerance(jnp.linalg.norm(hand - door - jnp.array([0.05, 0.03, -0.01])),
                                bounds=(0, threshold / 2.0), margin=0.5, sigmoid="long_tail")
        ready_to_open = ru.hamacher_product(above_floor, in_place)
        opened = 0.2 * (theta < -jnp.pi / 90.0) + 0.8 * ru.tolerance(
            jnp.pi / 2.0 + jnp.pi / 6 + theta, bounds=(0, 0.5), margin=jnp.pi / 3.0, sigmoid="long_tail")
        return ready_to_open, opened

    def evaluate(self, obs, action, sim, vectors):
        theta = sim.qpos(DOOR_QPOS)
        grab = (jnp.clip(action[3], -1, 1) + 1.0) / 2.0
        ready, opened = self._reward_pos(obs, theta)
        success = jnp.abs(obs[4] - vectors["target_pos"][0]) <= 0.08
        reward = jnp.where(success, 10.0, 2.0 * ru.hamacher_product(ready, grab) + 8.0 * opened)
        info = {"success": success.astype(jnp.float32), "near_object": ready,
                "grasp_success": (grab >= 0.5).astype(jnp.float32), "grasp_reward": grab,
                "in_place_reward": opened, "obj_to_target": jnp.float32(0.0)}
        return reward, info


@dataclasses.dataclass(frozen=True)
class DoorClose(_DoorTask):
    """Push the (open) door shut; success when the handle is within 8 cm of the goal."""

    name: ClassVar[str] = "door-close-v3"
    metaworld_class: ClassVar[str] = "SawyerDoorCloseEnvV3"
    door_angle: ClassVar[float] = -1.5708
    target_offset: ClassVar[tuple[float, float, float]] = (0.2, -0.2, 0.0)
    hand_init_pos: tuple[float, float, float] = (-0.5, 0.6, 0.2)
    goal_low: tuple[float, ...] | None = (0.2, 0.65, 0.1499)
    goal_high: tuple[float, ...] | None = (0.3, 0.75, 0.1501)
    target_radius: float = 0.05  # compute_reward's _TARGET_RADIUS (success uses 0.08)

    def evaluate(self, obs, action, sim, vectors):
        tcp, obj, target = sim.tcp_center, obs[4:7], vectors["target_pos"]
        tcp_to_target = jnp.linalg.norm(tcp - target)
        obj_to_target = jnp.linalg.norm(obj - target)
        in_place = ru.tolerance(obj_to_target, bounds=(0, self.target_radius),
                                margin=jnp.linalg.norm(vectors["obj_init_pos"] - target), sigmoid="gaussian")
        hand_margin = jnp.linalg.norm(jnp.asarray(self.hand_init_pos) - obj) + 0.1
        hand_in_place = ru.tolerance(tcp_to_target, bounds=(0, 0.25 * self.target_radius), margin=hand_margin,
                                     sigmoid="gaussian")
        reward = jnp.where(obj_to_target < self.target_radius, 10.0, 3.0 * hand_in_place + 6.0 * in_place)
        # evaluate_state labels compute_reward's third value (hand_in_place) "in_place_reward"
        info = {"success": (obj_to_target <= 0.08).astype(jnp.float32), "near_object": jnp.float32(0.0),
                "grasp_success": jnp.float32(1.0), "grasp_reward": jnp.float32(1.0),
                "in_place_reward": hand_in_place, "obj_to_target": obj_to_target}
        return reward, info
