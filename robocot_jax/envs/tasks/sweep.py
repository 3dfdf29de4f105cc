"""push-back-v3, sweep-v3, sweep-into-v3 (MetaWorld's SawyerPushBackEnvV3, SawyerSweepEnvV3,
SawyerSweepIntoGoalEnvV3, reward v2): push a block over the table top to a goal.

The block is a free body (qpos 9:16). All three use the pushing tasks' caging reward
(`reward_utils.push_caging_reward`, per-task margins). MetaWorld quirks kept, since rewards must equal
MetaWorld's:
  * push-back and sweep-into start the block at the height the hand reset left it (sweep-into's table top
    is raised: 7 cm), sweep at the init_config's 2 cm; push-back's goal takes the block's height;
  * sweep's goal is (0.5, block y, 0.01); sweep-into's is fixed at (0, 0.84, 0.02) (its random vector's goal
    part is unused) and its reward measures the goal at the block's current height.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Sim, Task
from robocot_jax.envs.tasks.pick import hand_reset_xpos, redrawn_rand_vec, set_obj_xyz
from robocot_jax.envs.tasks.poses import xyzw_quat

SWEEP_INTO_GOAL = (0.0, 0.84, 0.02)


@dataclasses.dataclass(frozen=True)
class _PushTask(Task):
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    touch_geom: ClassVar[str | None] = "objGeom"
    obj_radius: ClassVar[float]
    grip_margin: ClassVar[float]  # push_caging_reward's per-task constants
    xz_margin: ClassVar[float]
    success_radius: ClassVar[float] = 0.05

    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.body_com("obj"), xyzw_quat(sim.body_quat("obj"))])

    def _caging(self, obj, sim, vectors):
        return ru.push_caging_reward(obj, vectors["obj_init_pos"], vectors["init_tcp"], sim.tcp_center,
                                     sim.body_pos("leftpad"), sim.body_pos("rightpad"), self.obj_radius,
                                     grip_margin=self.grip_margin, xz_margin=self.xz_margin)

    def _info(self, obs, sim, obj_to_target, tcp_to_obj, grasped, in_place, lifted=True):
        """evaluate_state's info; grasp = pads touching + gripper open (+ block lifted, push-back)."""
        grasp = (obs[3] > 0) & lifted
        return {"success": (obj_to_target <= self.success_radius).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.03).astype(jnp.float32),
                "grasp_success": sim.touching(self.touch_geom) * grasp, "grasp_reward": grasped,
                "in_place_reward": in_place, "obj_to_target": obj_to_target}


@dataclasses.dataclass(frozen=True)
class PushBack(_PushTask):
    """Push the block back towards the robot; success within 7 cm of the goal."""

    name: ClassVar[str] = "push-back-v3"
    metaworld_class: ClassVar[str] = "SawyerPushBackEnvV3"
    scene: ClassVar[str] = "push_back"
    obj_radius: ClassVar[float] = 0.007
    grip_margin: ClassVar[float] = 0.003
    xz_margin: ClassVar[float] = 0.01
    success_radius: ClassVar[float] = 0.07
    obj_low: tuple[float, ...] = (-0.1, 0.8, 0.02, -0.1, 0.6, 0.0199)  # block xyz, then goal xyz
    obj_high: tuple[float, ...] = (0.1, 0.85, 0.02, 0.1, 0.7, 0.0201)
    goal_low: tuple[float, ...] | None = (-0.1, 0.6, 0.0199)
    goal_high: tuple[float, ...] | None = (0.1, 0.7, 0.0201)

    def sample_rand_vec(self, key):
        return redrawn_rand_vec(self, key, lambda v: jnp.linalg.norm(v[:2] - v[3:5]) < 0.15)

    def place(self, rand_vec):
        return set_obj_xyz(rand_vec, keep_z=True, site_pos={"goal": self._target(rand_vec, self._obj_init_z)})

    @staticmethod
    def _target(rand_vec, z):
        return jnp.concatenate([rand_vec[3:5], jnp.reshape(z, (1,))])

    @property
    def _obj_init_z(self):
        """The block's height after the hand reset (MetaWorld's `adjust_initObjPos`), a scene constant."""
        return hand_reset_xpos(self.scene, tuple(self.hand_init_pos), "body", "obj")[2]

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": self._target(rand_vec, self._obj_init_z), "obj_init_pos": sim.body_com("obj")}

    def evaluate(self, obs, action, sim, vectors):
        obj, tcp_opened, target = obs[4:7], obs[3], vectors["target_pos"]
        tcp_to_obj, target_to_obj = jnp.linalg.norm(obj - sim.tcp_center), jnp.linalg.norm(obj - target)
        target_to_obj_init = jnp.linalg.norm(vectors["obj_init_pos"] - target)
        in_place = ru.tolerance(target_to_obj, bounds=(0, 0.05), margin=target_to_obj_init, sigmoid="long_tail")
        grasped = self._caging(obj, sim, vectors)
        pushing = ((tcp_to_obj < 0.01) & (0 < tcp_opened) & (tcp_opened < 0.55)
                   & (target_to_obj_init - target_to_obj > 0.01))
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(pushing, 1.0 + 5.0 * in_place, 0.0)
        reward = jnp.where(target_to_obj < 0.05, 10.0, reward)
        lifted = obj[2] - 0.02 > vectors["obj_init_pos"][2]
        return reward, self._info(obs, sim, target_to_obj, tcp_to_obj, grasped, in_place, lifted)


@dataclasses.dataclass(frozen=True)
class Sweep(_PushTask):
    """Sweep the block along x to the table's side edge; success within 5 cm of the goal."""

    name: ClassVar[str] = "sweep-v3"
    metaworld_class: ClassVar[str] = "SawyerSweepEnvV3"
    scene: ClassVar[str] = "sweep"
    obj_radius: ClassVar[float] = 0.02
    grip_margin: ClassVar[float] = 0.01
    xz_margin: ClassVar[float] = 0.005
    obj_low: tuple[float, ...] = (-0.1, 0.6, 0.02)  # block xyz (its height stays the init_config's 0.02)
    obj_high: tuple[float, ...] = (0.1, 0.7, 0.02)
    goal_low: tuple[float, ...] | None = (0.49, 0.6, 0.00)
    goal_high: tuple[float, ...] | None = (0.51, 0.7, 0.02)

    @staticmethod
    def _obj_init(rand_vec):
        return jnp.concatenate([rand_vec[:2], jnp.array([0.02])])

    @staticmethod
    def _target(rand_vec):
        return jnp.array([0.5, 0.0, 0.01]).at[1].set(rand_vec[1])

    def place(self, rand_vec):
        return set_obj_xyz(self._obj_init(rand_vec), site_pos={"goal": self._target(rand_vec)})

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": self._target(rand_vec), "obj_init_pos": self._obj_init(rand_vec)}

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.body_com("obj"), sim.body_quat("obj")])  # raw xquat (w, x, y, z)

    def _reward(self, obs, sim, vectors, target):
        """The sweep tasks' compute_reward: caging, plus caging times being in place; 10 on success."""
        obj = obs[4:7]
        obj_to_target, tcp_to_obj = jnp.linalg.norm(obj - target), jnp.linalg.norm(obj - sim.tcp_center)
        margin = jnp.linalg.norm(vectors["obj_init_pos"] - target)
        in_place = ru.tolerance(obj_to_target, bounds=(0, 0.05), margin=margin, sigmoid="long_tail")
        grasped = self._caging(obj, sim, vectors)
        reward = 2.0 * grasped + 6.0 * ru.hamacher_product(grasped, in_place)
        reward = jnp.where(obj_to_target < 0.05, 10.0, reward)
        return reward, self._info(obs, sim, obj_to_target, tcp_to_obj, grasped, in_place)

    def evaluate(self, obs, action, sim, vectors):
        return self._reward(obs, sim, vectors, vectors["target_pos"])


@dataclasses.dataclass(frozen=True)
class SweepInto(Sweep):
    """Sweep the block into the table's hole; success within 5 cm of the hole (at the block's height)."""

    name: ClassVar[str] = "sweep-into-v3"
    metaworld_class: ClassVar[str] = "SawyerSweepIntoGoalEnvV3"
    scene: ClassVar[str] = "table_with_hole"
    grip_margin: ClassVar[float] = 0.005
    xz_margin: ClassVar[float] = 0.01
    obj_low: tuple[float, ...] = (-0.1, 0.6, 0.02, -0.001, 0.8399, 0.0199)
    obj_high: tuple[float, ...] = (0.1, 0.7, 0.02, 0.001, 0.8401, 0.0201)
    goal_low: tuple[float, ...] | None = (-0.001, 0.8399, 0.0199)
    goal_high: tuple[float, ...] | None = (0.001, 0.8401, 0.0201)

    def sample_rand_vec(self, key):
        goal = jnp.asarray(SWEEP_INTO_GOAL[:2])
        return redrawn_rand_vec(self, key, lambda v: jnp.linalg.norm(v[:2] - goal) < 0.15)

    def place(self, rand_vec):
        return set_obj_xyz(rand_vec, keep_z=True, site_pos={"goal": jnp.asarray(SWEEP_INTO_GOAL)})

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": jnp.asarray(SWEEP_INTO_GOAL), "obj_init_pos": sim.body_com("obj")}

    def object_obs(self, sim: Sim, vectors):
        return _PushTask.object_obs(self, sim, vectors)

    def evaluate(self, obs, action, sim, vectors):
        return self._reward(obs, sim, vectors, vectors["target_pos"].at[2].set(obs[6]))
