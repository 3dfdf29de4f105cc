"""basketball-v3, bin-picking-v3, hand-insert-v3, pick-place-wall-v3 (MetaWorld's SawyerBasketballEnvV3,
SawyerBinPickingEnvV3, SawyerHandInsertEnvV3, SawyerPickPlaceWallEnvV3, reward v2): grasp the object and carry
it to the goal (through the hoop, into the other bin, down the hole in the table, over the wall).

The object is a free body (qpos 9:16): the reset sets its position and zeroes qvel 9:15 (`pick.set_obj_xyz`).
MetaWorld quirks kept, since rewards must equal MetaWorld's:
  * basketball's goal is the hoop site's world position at reset (the hoop's origin 8.3 cm in front of the
    basket, 25 cm up), then MetaWorld writes that world position into the site's *local* position;
  * bin-picking measures the in-place margin from the first step's object (`_target_to_obj_init` is set on the
    first `compute_reward`); the object sits still there, so we take it at reset (the first step moves it by
    ~1e-7 m);
  * pick-place-wall's grasp reward is the plain (low-density) caging reward.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Sim, Task
from robocot_jax.envs.tasks.pick import redrawn_rand_vec, set_obj_xyz
from robocot_jax.envs.tasks.poses import xyzw_quat

HOOP_OFFSET = np.array([0.0, -0.083, 0.25])  # basket_goal origin -> hooplink (the goal site's body)
BASKETBALL_Z = 0.03  # init_config obj_init_pos[2] (float32 in MetaWorld)


def grasped_reward(action, obj, sim: Sim, vectors, **kwargs):
    """`SawyerXYZEnv._gripper_caging_reward(action, obj, **kwargs)` with this step's pads and tcp."""
    return ru.gripper_caging_reward(action, obj, vectors["obj_init_pos"], vectors["init_tcp"], sim.tcp_center,
                                    sim.body_pos("leftpad"), sim.body_pos("rightpad"), **kwargs)


@dataclasses.dataclass(frozen=True)
class _CarryTask(Task):
    obj_body: ClassVar[str] = "obj"  # the free body carried
    min_goal_dist: ClassVar[float] = 0.15  # reset redraws while the object is this close (xy) to the goal
    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)

    def sample_rand_vec(self, key):
        if not self.min_goal_dist:
            return Task.sample_rand_vec(self, key)
        return redrawn_rand_vec(self, key, lambda v: jnp.linalg.norm(v[:2] - v[3:5]) < self.min_goal_dist)

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.body_com(self.obj_body), sim.body_quat(self.obj_body)])


@dataclasses.dataclass(frozen=True)
class Basketball(_CarryTask):
    """Pick the ball up and drop it through the hoop; success within 8 cm (z counted twice) above the hoop."""

    name: ClassVar[str] = "basketball-v3"
    metaworld_class: ClassVar[str] = "SawyerBasketballEnvV3"
    scene: ClassVar[str] = "basketball"
    moved_bodies: ClassVar[tuple[str, ...]] = ("basket_goal",)
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    obj_body: ClassVar[str] = "bsktball"
    obj_low: tuple[float, ...] = (-0.1, 0.6, 0.0299, -0.1, 0.85, 0.0)  # ball xyz, then basket xyz
    obj_high: tuple[float, ...] = (0.1, 0.7, 0.0301, 0.1, 0.9 + 1e-7, 0.0)
    goal_low: tuple[float, ...] | None = (-0.1, 0.85 - 0.083, 0.2499)
    goal_high: tuple[float, ...] | None = (0.1, 0.9 + 1e-7 - 0.083, 0.2501)
    target_radius: float = 0.08

    @staticmethod
    def _ball(rand_vec):
        return jnp.concatenate([rand_vec[:2], jnp.array([BASKETBALL_Z], jnp.float32)])

    def place(self, rand_vec):
        goal = rand_vec[3:] + HOOP_OFFSET
        return set_obj_xyz(self._ball(rand_vec), body_pos={"basket_goal": rand_vec[3:]}, site_pos={"goal": goal})

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": rand_vec[3:] + HOOP_OFFSET, "obj_init_pos": self._ball(rand_vec)}

    def evaluate(self, obs, action, sim, vectors):
        obj, obj_init = obs[4:7], vectors["obj_init_pos"]
        target = vectors["target_pos"].at[2].set(0.3)  # just above the hoop
        scale = jnp.array([1.0, 1.0, 2.0])
        target_to_obj = jnp.linalg.norm((obj - target) * scale)
        in_place = ru.tolerance(target_to_obj, bounds=(0, self.target_radius),
                                margin=jnp.linalg.norm((obj_init - target) * scale), sigmoid="long_tail")
        tcp_opened, tcp_to_obj = obs[3], jnp.linalg.norm(obj - sim.tcp_center)
        grasped = grasped_reward(action, obj, sim, vectors, obj_radius=0.025, pad_success_thresh=0.06,
                                 object_reach_radius=0.01, xz_thresh=0.005, high_density=True)
        holding = (tcp_to_obj < 0.035) & (tcp_opened > 0) & (obj[2] - 0.01 > obj_init[2])
        grasped = jnp.where(holding, 1.0, grasped)
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(holding, 1.0 + 5.0 * in_place, 0.0)
        reward = jnp.where(target_to_obj < self.target_radius, 10.0, reward)
        info = {"success": (target_to_obj <= self.target_radius).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.05).astype(jnp.float32),
                "grasp_success": ((tcp_opened > 0) & (obj[2] - 0.03 > obj_init[2])).astype(jnp.float32),
                "grasp_reward": grasped, "in_place_reward": in_place, "obj_to_target": target_to_obj}
        return reward, info


@dataclasses.dataclass(frozen=True)
class BinPicking(_CarryTask):
    """Move the cube from the left bin into the right one; success within 5 cm of the right bin's centre."""

    name: ClassVar[str] = "bin-picking-v3"
    metaworld_class: ClassVar[str] = "SawyerBinPickingEnvV3"
    scene: ClassVar[str] = "bin_picking"
    min_goal_dist: ClassVar[float] = 0.0
    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.07)
    obj_low: tuple[float, ...] = (-0.21, 0.65, 0.02, 0.1199, 0.699, -0.001)  # cube xyz (z unused), then goal
    obj_high: tuple[float, ...] = (-0.03, 0.75, 0.02, 0.1201, 0.701, 0.001)
    goal_low: tuple[float, ...] | None = (0.1199, 0.699, -0.001)
    goal_high: tuple[float, ...] | None = (0.1201, 0.701, 0.001)
    target_radius: float = 0.05  # SawyerXYZEnv.TARGET_RADIUS

    def place(self, rand_vec):
        return set_obj_xyz(rand_vec[:2], keep_z=True)  # at the height the hand reset left the cube

    def init_vectors(self, rand_vec, sim):
        obj, target = sim.body_com("obj"), sim.body_com("bin_goal")
        return {"target_pos": target, "obj_init_pos": obj, "target_to_obj_init": jnp.linalg.norm(obj - target)}

    def evaluate(self, obs, action, sim, vectors):
        hand, obj, target, obj_init = obs[:3], obs[4:7], vectors["target_pos"], vectors["obj_init_pos"]
        target_to_obj = jnp.linalg.norm(obj - target)
        in_place = ru.tolerance(target_to_obj, bounds=(0, self.target_radius), margin=vectors["target_to_obj_init"],
                                sigmoid="long_tail")
        # the floor is a pair of funnels around the start and goal (keeps the hand off the bins' walls)
        radii = jnp.stack([jnp.linalg.norm(hand[:2] - obj_init[:2]), jnp.linalg.norm(hand[:2] - target[:2])])
        floor = jnp.min(jnp.where(radii > 0.03, 0.02 * jnp.log(jnp.maximum(radii - 0.03, 1e-12)) + 0.2, 0.0))
        above_floor = jnp.where(hand[2] >= floor, 1.0, ru.tolerance(jnp.maximum(floor - hand[2], 0.0),
                                                                    bounds=(0.0, 0.01), margin=0.05,
                                                                    sigmoid="long_tail"))
        grasped = grasped_reward(action, obj, sim, vectors, obj_radius=0.015, pad_success_thresh=0.05,
                                 object_reach_radius=0.01, xz_thresh=0.01, desired_gripper_effort=0.7,
                                 high_density=True)
        near_object = jnp.linalg.norm(obj - hand) < 0.04
        grasp = near_object & (obj[2] - 0.02 > obj_init[2]) & ~(obs[3] < 0.43)
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(
            grasp, 1.0 + 5.0 * ru.hamacher_product(above_floor, in_place), 0.0)
        reward = jnp.where(target_to_obj < self.target_radius, 10.0, reward)
        info = {"success": (target_to_obj <= 0.05).astype(jnp.float32), "near_object": near_object.astype(jnp.float32),
                "grasp_success": grasp.astype(jnp.float32), "grasp_reward": grasped, "in_place_reward": in_place,
                "obj_to_target": target_to_obj}
        return reward, info


@dataclasses.dataclass(frozen=True)
class HandInsert(_CarryTask):
    """Carry the cube to the hole in the table and down through it; success within 5 cm of the goal below."""

    name: ClassVar[str] = "hand-insert-v3"
    metaworld_class: ClassVar[str] = "SawyerHandInsertEnvV3"
    scene: ClassVar[str] = "hand_insert"
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    touch_geom: ClassVar[str | None] = "objGeom"
    hand_low: tuple[float, float, float] = (-0.5, 0.40, -0.15)
    obj_low: tuple[float, ...] = (-0.1, 0.6, 0.05, -0.04, 0.8, -0.0201)  # cube xyz (z unused), then goal xyz
    obj_high: tuple[float, ...] = (0.1, 0.7, 0.05, 0.04, 0.88, -0.0199)
    goal_low: tuple[float, ...] | None = (-0.04, 0.8, -0.0201)
    goal_high: tuple[float, ...] | None = (0.04, 0.88, -0.0199)
    target_radius: float = 0.05

    @staticmethod
    def _obj(rand_vec):
        return jnp.concatenate([rand_vec[:2], jnp.array([0.05])])  # init_config obj_init_pos[2]

    def place(self, rand_vec):
        return set_obj_xyz(self._obj(rand_vec), site_pos={"goal": rand_vec[3:]})

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": rand_vec[3:], "obj_init_pos": self._obj(rand_vec)}

    def evaluate(self, obs, action, sim, vectors):
        obj, target, obj_init = obs[4:7], vectors["target_pos"], vectors["obj_init_pos"]
        target_to_obj = jnp.linalg.norm(obj - target)
        in_place = ru.tolerance(target_to_obj, bounds=(0, self.target_radius),
                                margin=jnp.linalg.norm(obj_init - target), sigmoid="long_tail")
        grasped = grasped_reward(action, obj, sim, vectors, obj_radius=0.015, pad_success_thresh=0.05,
                                 object_reach_radius=0.01, xz_thresh=0.005, high_density=True)
        tcp_opened, tcp_to_obj = obs[3], jnp.linalg.norm(obj - sim.tcp_center)
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(
            (tcp_to_obj < 0.02) & (tcp_opened > 0), 1.0 + 7.0 * in_place, 0.0)
        reward = jnp.where(target_to_obj < self.target_radius, 10.0, reward)
        lifted = (tcp_opened > 0) & (obj[2] - 0.02 > obj_init[2])
        info = {"success": (target_to_obj <= 0.05).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.03).astype(jnp.float32),
                "grasp_success": sim.touching(self.touch_geom) * lifted, "grasp_reward": grasped,
                "in_place_reward": in_place, "obj_to_target": target_to_obj}
        return reward, info


@dataclasses.dataclass(frozen=True)
class PickPlaceWall(_CarryTask):
    """Lift the puck over the wall to the goal in the air behind it; success within 7 cm."""

    name: ClassVar[str] = "pick-place-wall-v3"
    metaworld_class: ClassVar[str] = "SawyerPickPlaceWallEnvV3"
    scene: ClassVar[str] = "pick_place_wall"
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    touch_geom: ClassVar[str | None] = "objGeom"
    obj_low: tuple[float, ...] = (-0.05, 0.6, 0.015, -0.05, 0.85, 0.05)  # puck xyz, then goal xyz
    obj_high: tuple[float, ...] = (0.05, 0.65, 0.015, 0.05, 0.9, 0.3)
    goal_low: tuple[float, ...] | None = (-0.05, 0.85, 0.05)
    goal_high: tuple[float, ...] | None = (0.05, 0.9, 0.3)
    target_radius: float = 0.05  # compute_reward's _TARGET_RADIUS (success uses 0.07)

    def place(self, rand_vec):
        return set_obj_xyz(rand_vec[:3], site_pos={"goal": rand_vec[3:]})

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": rand_vec[3:], "obj_init_pos": rand_vec[:3]}

    def object_obs(self, sim, vectors):
        # objGeom's pose (scipy's x, y, z, w quaternion); the geom sits unrotated at the body's origin
        return jnp.concatenate([sim.body_com("obj"), xyzw_quat(sim.body_quat("obj"))])

    def evaluate(self, obs, action, sim, vectors):
        obj, target, obj_init, tcp_opened = obs[4:7], vectors["target_pos"], vectors["obj_init_pos"], obs[3]
        midpoint = jnp.array([target[0], 0.77, 0.25])  # above the wall
        scale = jnp.array([1.0, 1.0, 3.0])
        tcp_to_obj, obj_to_target = jnp.linalg.norm(obj - sim.tcp_center), jnp.linalg.norm(obj - target)
        in_place_mid = ru.tolerance(jnp.linalg.norm((obj - midpoint) * scale), bounds=(0, self.target_radius),
                                    margin=jnp.linalg.norm((obj_init - midpoint) * scale), sigmoid="long_tail")
        in_place = ru.tolerance(obj_to_target, bounds=(0, self.target_radius),
                                margin=jnp.linalg.norm(obj_init - target), sigmoid="long_tail")
        grasped = grasped_reward(action, obj, sim, vectors, obj_radius=0.015, pad_success_thresh=0.05,
                                 object_reach_radius=0.01, xz_thresh=0.005)
        both = ru.hamacher_product(grasped, in_place_mid)
        lifted = (tcp_to_obj < 0.02) & (tcp_opened > 0) & (obj[2] - 0.015 > obj_init[2])
        carried = jnp.where(obj[1] > 0.75, both + 5.0 + 3.0 * in_place, both + 1.0 + 4.0 * in_place_mid)  # past wall?
        reward = jnp.where(lifted, carried, both)
        reward = jnp.where(obj_to_target < self.target_radius, 10.0, reward)
        grasp = sim.touching(self.touch_geom) * ((tcp_opened > 0) & (obj[2] - 0.02 > obj_init[2]))
        info = {"success": (obj_to_target <= 0.07).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.03).astype(jnp.float32), "grasp_success": grasp,
                "grasp_reward": grasped, "in_place_reward": in_place, "obj_to_target": obj_to_target}
        return reward, info
