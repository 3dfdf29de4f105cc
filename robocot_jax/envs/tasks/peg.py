"""peg-insert-side-v3 and peg-unplug-side-v3 (MetaWorld's SawyerPegInsertionSideEnvV3 /
SawyerPegUnplugSideEnvV3, reward v2): grasp a peg and push it sideways into a hole, or pull a plug out.

Both objects are free bodies (qpos 9:16). MetaWorld quirks kept, since rewards must equal MetaWorld's:
  * peg-insert's in-place margin starts from the peg head where the *hand reset* left it (MetaWorld reads
    the site before moving the peg): a constant of the scene, read here from `scene.hand_reset_state`;
  * peg-unplug's `_set_obj_xyz` resets the plug's orientation but zeroes only its linear velocity (qvel
    9:12): the spin the hand reset left stays. MetaWorld's hand reset runs with the episode's socket in
    place, which the plug falls against, so the env reruns it per episode (`settle_steps`; with the cached
    default-socket hand reset, random actions left the hand 0.43 mm off MetaWorld's).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task
from robocot_jax.envs.tasks.pick import hand_reset_xpos, redrawn_rand_vec, set_obj_xyz
from robocot_jax.envs.tasks.poses import xyzw_quat

PLUG_QPOS = 9
COLLISION_BOXES = (("top_left_corner_collision_box_1", "bottom_right_corner_collision_box_1"),
                   ("top_left_corner_collision_box_2", "bottom_right_corner_collision_box_2"))


@dataclasses.dataclass(frozen=True)
class PegInsertSide(Task):
    """Insert the peg's head sideways into the block's hole; success when the head is within 7 cm (scaled)."""

    name: ClassVar[str] = "peg-insert-side-v3"
    metaworld_class: ClassVar[str] = "SawyerPegInsertionSideEnvV3"
    scene: ClassVar[str] = "peg_insertion_side"
    moved_bodies: ClassVar[tuple[str, ...]] = ("box",)
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)

    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    obj_low: tuple[float, ...] = (0.0, 0.5, 0.02, -0.35, 0.4, -0.001)  # peg xyz, then box xyz
    obj_high: tuple[float, ...] = (0.2, 0.7, 0.02, -0.25, 0.7, 0.001)
    goal_low: tuple[float, ...] | None = (-0.32, 0.4, 0.129)  # the box range + (0.03, 0, 0.13)
    goal_high: tuple[float, ...] | None = (-0.22, 0.7, 0.131)
    target_radius: float = 0.07  # the class's TARGET_RADIUS (SawyerXYZEnv's is 0.05)

    def sample_rand_vec(self, key):
        return redrawn_rand_vec(self, key, lambda v: jnp.linalg.norm(v[:2] - v[3:5]) < 0.1)

    @staticmethod
    def _target(rand_vec):
        return rand_vec[3:] + jnp.array([0.03, 0.0, 0.13])

    def place(self, rand_vec):
        return set_obj_xyz(rand_vec[:3], body_pos={"box": rand_vec[3:]}, site_pos={"goal": self._target(rand_vec)})

    def init_vectors(self, rand_vec, sim):
        head = hand_reset_xpos(self.scene, tuple(self.hand_init_pos), "site", "pegHead")
        return {"target_pos": self._target(rand_vec), "obj_init_pos": rand_vec[:3], "peg_head_init": jnp.asarray(head)}

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.site_pos("pegGrasp"), xyzw_quat(sim.body_quat("peg"))])  # the site's frame

    def evaluate(self, obs, action, sim, vectors):
        obj, tcp, target, obj_init = obs[4:7], sim.tcp_center, vectors["target_pos"], vectors["obj_init_pos"]
        head, scale = sim.site_pos("pegHead"), jnp.array([1.0, 2.0, 2.0])
        tcp_to_obj = jnp.linalg.norm(obj - tcp)
        obj_to_target = jnp.linalg.norm((head - target) * scale)
        in_place = ru.tolerance(obj_to_target, bounds=(0, self.target_radius), sigmoid="long_tail",
                                margin=jnp.linalg.norm((vectors["peg_head_init"] - target) * scale))
        boxes = [ru.rect_prism_tolerance(head, zero=sim.site_pos(zero), one=sim.site_pos(one))
                 for one, zero in COLLISION_BOXES]
        in_place = ru.hamacher_product(in_place, ru.hamacher_product(boxes[1], boxes[0]))
        grasped = ru.gripper_caging_reward(action, obj, obj_init, vectors["init_tcp"], tcp, sim.body_pos("leftpad"),
                                           sim.body_pos("rightpad"), obj_radius=0.0075, pad_success_thresh=0.03,
                                           object_reach_radius=0.01, xz_thresh=0.005, high_density=True)
        lifted = (tcp_to_obj < 0.08) & (obs[3] > 0) & (obj[2] - 0.01 > obj_init[2])
        grasped = jnp.where(lifted, 1.0, grasped)
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(lifted, 1.0 + 5.0 * in_place, 0.0)
        reward = jnp.where(obj_to_target <= 0.07, 10.0, reward)
        grasp = (tcp_to_obj < 0.02) & (obs[3] > 0) & (obj[2] - 0.01 > obj_init[2])
        info = {"success": (obj_to_target <= 0.07).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.03).astype(jnp.float32), "grasp_success": grasp.astype(jnp.float32),
                "grasp_reward": grasped, "in_place_reward": in_place, "obj_to_target": obj_to_target}
        return reward, info


@dataclasses.dataclass(frozen=True)
class PegUnplugSide(Task):
    """Pull the plug sideways out of the wall socket; success when its end is within 7 cm of the goal."""

    name: ClassVar[str] = "peg-unplug-side-v3"
    metaworld_class: ClassVar[str] = "SawyerPegUnplugSideEnvV3"
    scene: ClassVar[str] = "peg_unplug_side"
    settle_steps: ClassVar[int] = 50  # the hand reset's 50 env steps, with the episode's socket
    moved_bodies: ClassVar[tuple[str, ...]] = ("box",)
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)

    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    obj_low: tuple[float, ...] = (-0.25, 0.6, -0.001)  # the socket (body "box")
    obj_high: tuple[float, ...] = (-0.15, 0.8, 0.001)
    goal_low: tuple[float, ...] | None = (-0.056, 0.6, 0.13)  # obj range + (0.194, 0, 0.131)
    goal_high: tuple[float, ...] | None = (0.044, 0.8, 0.132)

    @staticmethod
    def _plug(rand_vec):
        return rand_vec + jnp.array([0.044, 0.0, 0.131])

    def place(self, rand_vec):
        plug = self._plug(rand_vec)
        qpos = {PLUG_QPOS + i: plug[i] for i in range(3)} | {PLUG_QPOS + 3 + i: jnp.asarray(float(i == 0))
                                                            for i in range(4)}
        return Placement(body_pos={"box": rand_vec}, site_pos={"goal": plug + jnp.array([0.15, 0.0, 0.0])},
                         qpos=qpos, qvel={PLUG_QPOS + i: jnp.asarray(0.0) for i in range(3)})

    def init_vectors(self, rand_vec, sim):
        target = self._plug(rand_vec) + jnp.array([0.15, 0.0, 0.0])
        return {"target_pos": target, "obj_init_pos": sim.site_pos("pegEnd")}

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.site_pos("pegEnd"), sim.body_quat("plug1")])  # raw xquat (w, x, y, z)

    def evaluate(self, obs, action, sim, vectors):
        obj, tcp, target, obj_init = obs[4:7], sim.tcp_center, vectors["target_pos"], vectors["obj_init_pos"]
        tcp_to_obj, obj_to_target = jnp.linalg.norm(obj - tcp), jnp.linalg.norm(obj - target)
        grasped = ru.gripper_caging_reward(action, obj, obj_init, vectors["init_tcp"], tcp, sim.body_pos("leftpad"),
                                           sim.body_pos("rightpad"), obj_radius=0.025, pad_success_thresh=0.05,
                                           object_reach_radius=0.01, xz_thresh=0.005, desired_gripper_effort=0.8,
                                           high_density=True)
        in_place = ru.tolerance(obj_to_target, bounds=(0, 0.05), margin=jnp.linalg.norm(obj_init - target),
                                sigmoid="long_tail")
        grasp = (obs[3] > 0.5) & (obj[0] - obj_init[0] > 0.015)
        reward = jnp.where(grasp & (tcp_to_obj < 0.035), 1.0 + 2.0 * grasped + 5.0 * in_place, 2.0 * grasped)
        reward = jnp.where(obj_to_target <= 0.05, 10.0, reward)
        info = {"success": (obj_to_target <= 0.07).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.03).astype(jnp.float32), "grasp_success": grasp.astype(jnp.float32),
                "grasp_reward": grasped, "in_place_reward": in_place, "obj_to_target": obj_to_target}
        return reward, info
