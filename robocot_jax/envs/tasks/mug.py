"""coffee-pull-v3 and coffee-push-v3 (MetaWorld's SawyerCoffeePullEnvV3 / SawyerCoffeePushEnvV3, reward v2):
slide the mug from under the coffee machine's spout to a goal in front of it, or from the front to under it.

In this scene the mug's free joint comes first (qpos 0:7, qvel 0:6; the arm follows). MetaWorld quirks kept,
since resets and rewards must equal MetaWorld's:
  * the coffee scenes' `_set_obj_xyz` writes the mug's position (qpos 0:3) but zeroes qvel 9:15, which here are
    four arm joints and the two fingers (the mug keeps the velocity the hand reset left it);
  * `touching_main_object` asks about the `mug` geom, a visual mesh that never collides, so `grasp_success` is
    always 0.0;
  * the observed quaternion is the `mug` mesh's (scipy's x, y, z, w), which sits unrotated in the mug's body.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task
from robocot_jax.envs.tasks.carry import grasped_reward
from robocot_jax.envs.tasks.pick import redrawn_rand_vec
from robocot_jax.envs.tasks.poses import xyzw_quat

MACHINE_OFFSET = np.array([0.0, 0.22, 0.0])  # the coffee machine's origin behind the mug under its spout


@dataclasses.dataclass(frozen=True)
class _MugTask(Task):
    scene: ClassVar[str] = "coffee_mug"
    moved_bodies: ClassVar[tuple[str, ...]] = ("coffee_machine",)
    moved_sites: ClassVar[tuple[str, ...]] = ("mug_goal",)
    machine_at_goal: ClassVar[bool]  # push: the machine stands behind the goal; pull: behind the mug's start
    hand_init_pos: tuple[float, float, float] = (0.0, 0.4, 0.2)
    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)

    def sample_rand_vec(self, key):
        return redrawn_rand_vec(self, key, lambda v: jnp.linalg.norm(v[:2] - v[3:5]) < 0.15)

    def place(self, rand_vec):
        mug, goal = rand_vec[:3], rand_vec[3:]
        machine = (goal if self.machine_at_goal else mug) + MACHINE_OFFSET
        return Placement(body_pos={"coffee_machine": machine}, site_pos={"mug_goal": goal},
                         qpos={i: mug[i] for i in range(3)}, qvel={i: jnp.asarray(0.0) for i in range(9, 15)})

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": rand_vec[3:], "obj_init_pos": rand_vec[:3]}

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.body_com("obj"), xyzw_quat(sim.body_quat("obj"))])

    def evaluate(self, obs, action, sim, vectors):
        obj, target, obj_init = obs[4:7], vectors["target_pos"], vectors["obj_init_pos"]
        scale = jnp.array([2.0, 2.0, 1.0])  # x and y errors count double
        target_to_obj = jnp.linalg.norm((obj - target) * scale)
        in_place = ru.tolerance(target_to_obj, bounds=(0, 0.05), margin=jnp.linalg.norm((obj_init - target) * scale),
                                sigmoid="long_tail")
        tcp_opened, tcp_to_obj = obs[3], jnp.linalg.norm(obj - sim.tcp_center)
        grasped = grasped_reward(action, obj, sim, vectors, obj_radius=0.02, pad_success_thresh=0.05,
                                 object_reach_radius=0.04, xz_thresh=0.05, desired_gripper_effort=0.7,
                                 medium_density=True)
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(
            (tcp_to_obj < 0.04) & (tcp_opened > 0), 1.0 + 5.0 * in_place, 0.0)
        reward = jnp.where(target_to_obj < 0.05, 10.0, reward)
        obj_to_target = jnp.linalg.norm(obj - target)
        info = {"success": (obj_to_target <= 0.07).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.03).astype(jnp.float32), "grasp_success": jnp.float32(0.0),
                "grasp_reward": grasped, "in_place_reward": in_place, "obj_to_target": obj_to_target}
        return reward, info


@dataclasses.dataclass(frozen=True)
class CoffeePull(_MugTask):
    """Pull the mug out from under the spout to the goal in front; success within 7 cm."""

    name: ClassVar[str] = "coffee-pull-v3"
    metaworld_class: ClassVar[str] = "SawyerCoffeePullEnvV3"
    machine_at_goal: ClassVar[bool] = False
    obj_low: tuple[float, ...] = (-0.05, 0.7, -0.001, -0.1, 0.55, -0.001)  # mug xyz, then goal xyz
    obj_high: tuple[float, ...] = (0.05, 0.75, 0.001, 0.1, 0.65, 0.001)
    goal_low: tuple[float, ...] | None = (-0.1, 0.55, -0.001)
    goal_high: tuple[float, ...] | None = (0.1, 0.65, 0.001)


@dataclasses.dataclass(frozen=True)
class CoffeePush(_MugTask):
    """Push the mug from the front to under the spout; success within 7 cm."""

    name: ClassVar[str] = "coffee-push-v3"
    metaworld_class: ClassVar[str] = "SawyerCoffeePushEnvV3"
    machine_at_goal: ClassVar[bool] = True
    obj_low: tuple[float, ...] = (-0.1, 0.55, -0.001, -0.05, 0.7, -0.001)
    obj_high: tuple[float, ...] = (0.1, 0.65, 0.001, 0.05, 0.75, 0.001)
    goal_low: tuple[float, ...] | None = (-0.05, 0.7, -0.001)
    goal_high: tuple[float, ...] | None = (0.05, 0.75, 0.001)
