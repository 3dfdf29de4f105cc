"""pick-place-v3, pick-out-of-hole-v3, shelf-place-v3 (MetaWorld's SawyerPickPlaceEnvV3,
SawyerPickOutOfHoleEnvV3, SawyerShelfPlaceEnvV3, reward v2): grasp a puck or block and carry it to a goal.

The object is a free body (qpos 9:16; the reset sets its position, qvel 9:15 = 0, and keeps the quaternion
the hand reset left). MetaWorld quirks kept, since rewards must equal MetaWorld's:
  * pick-place's own caging reward measures its pad margins from the *current* pads (`init_*_pad` are live
    views of them);
  * pick-out-of-hole's success override uses SawyerXYZEnv.TARGET_RADIUS (0.05), not its own 0.02;
  * shelf-place's object starts at the height the hand reset left it (not the random vector's), and
    its reward is computed before the shelf-boundary penalty changes `in_place`.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import ClassVar

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs import scene
from robocot_jax.envs.tasks.base import Placement, Sim, Task
from robocot_jax.envs.tasks.poses import xyzw_quat

OBJ_QPOS = 9


def redrawn_rand_vec(task: Task, key, too_close):
    """`_get_state_rand_vec` redrawn while `too_close(vec)`, as MetaWorld's reset loops (soccer's pattern)."""

    def draw(carry):
        key, _ = carry
        key, sub = jax.random.split(key)
        return key, Task.sample_rand_vec(task, sub)

    return jax.lax.while_loop(lambda c: too_close(c[1]), draw, draw((key, jnp.zeros(len(task.obj_low)))))[1]


@functools.lru_cache(maxsize=None)
def hand_reset_xpos(scene_name: str, hand_init_pos: tuple[float, float, float], kind: str, name: str) -> np.ndarray:
    """Where site or body `name` (`kind` "site"/"body") is in the state MetaWorld's hand reset leaves
    (`scene.hand_reset_state`): for values MetaWorld's reset reads before it places the objects."""
    model = scene.visual_model(scene_name)
    data = mujoco.MjData(model)
    data.qpos[:] = scene.hand_reset_state(scene_name, hand_init_pos)["qpos"]
    mujoco.mj_kinematics(model, data)
    return getattr(data, kind)(name).xpos.astype(np.float32)


def set_obj_xyz(pos, keep_z: bool = False, **placement) -> Placement:
    """`_set_obj_xyz(pos)`: the free body's position (x, y only with `keep_z`: the height the hand reset left)
    and zero velocity (qvel 9:15), plus the task's other `Placement` fields."""
    qpos = {OBJ_QPOS + i: pos[i] for i in range(2 if keep_z else 3)}
    return Placement(qpos=qpos, qvel={OBJ_QPOS + i: jnp.asarray(0.0) for i in range(6)}, **placement)


@dataclasses.dataclass(frozen=True)
class _PickTask(Task):
    touch_geom: ClassVar[str | None] = "objGeom"
    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    min_goal_dist: ClassVar[float] = 0.15  # reset redraws while the object is this close (xy) to the goal

    def sample_rand_vec(self, key):
        return redrawn_rand_vec(self, key, lambda v: jnp.linalg.norm(v[:2] - v[3:5]) < self.min_goal_dist)

    def place(self, rand_vec):
        """The random vector is (object xyz, goal xyz); the goal site marks the goal."""
        return set_obj_xyz(rand_vec[:3], site_pos={"goal": rand_vec[3:]})

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": rand_vec[3:], "obj_init_pos": rand_vec[:3]}

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.body_com("obj"), xyzw_quat(sim.body_quat("obj"))])

    def _info(self, obs, sim, vectors, reward_terms, lift=0.02):
        """evaluate_state's info: success within 7 cm, grasp = touching + open + lifted by `lift`."""
        obj_to_target, tcp_to_obj, grasp_reward, in_place = reward_terms
        lifted = obs[6] - lift > vectors["obj_init_pos"][2]
        grasp = sim.touching(self.touch_geom) * ((obs[3] > 0) & lifted)
        return {"success": (obj_to_target <= 0.07).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.03).astype(jnp.float32), "grasp_success": grasp,
                "grasp_reward": grasp_reward, "in_place_reward": in_place, "obj_to_target": obj_to_target}


@dataclasses.dataclass(frozen=True)
class PickPlace(_PickTask):
    """Pick the puck up and hold it at the goal in the air; success within 7 cm."""

    name: ClassVar[str] = "pick-place-v3"
    metaworld_class: ClassVar[str] = "SawyerPickPlaceEnvV3"
    scene: ClassVar[str] = "pick_place"
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    obj_low: tuple[float, ...] = (-0.1, 0.6, 0.02, -0.1, 0.8, 0.05)  # puck xyz, then goal xyz
    obj_high: tuple[float, ...] = (0.1, 0.7, 0.02, 0.1, 0.9, 0.3)
    goal_low: tuple[float, ...] | None = (-0.1, 0.8, 0.05)
    goal_high: tuple[float, ...] | None = (0.1, 0.9, 0.3)

    @staticmethod
    def _caging(action, obj, sim: Sim, vectors):
        """SawyerPickPlaceEnvV3._gripper_caging_reward (its own variant, high density)."""
        pad_margin, xz_margin, radius = 0.05, 0.005, 0.015
        left, right = sim.body_pos("leftpad"), sim.body_pos("rightpad")

        def tol(delta, pad):
            margin = jnp.abs(jnp.abs(obj[1] - pad[1]) - pad_margin)
            return ru.tolerance(delta, bounds=(radius, pad_margin), margin=margin, sigmoid="long_tail")

        y_caging = ru.hamacher_product(tol(left[1] - obj[1], left), tol(obj[1] - right[1], right))
        xz = jnp.array([0, 2])
        margin = jnp.linalg.norm(vectors["obj_init_pos"][xz] - vectors["init_tcp"][xz]) - xz_margin
        xz_caging = ru.tolerance(jnp.linalg.norm(sim.tcp_center[xz] - obj[xz]), bounds=(0, xz_margin), margin=margin,
                                 sigmoid="long_tail")
        caging = ru.hamacher_product(y_caging, xz_caging)
        gripping = jnp.where(caging > 0.97, jnp.clip(action[-1], 0.0, 1.0), 0.0)
        return (ru.hamacher_product(caging, gripping) + caging) / 2

    def evaluate(self, obs, action, sim, vectors):
        obj, tcp, target, obj_init = obs[4:7], sim.tcp_center, vectors["target_pos"], vectors["obj_init_pos"]
        obj_to_target, tcp_to_obj = jnp.linalg.norm(obj - target), jnp.linalg.norm(obj - tcp)
        in_place = ru.tolerance(obj_to_target, bounds=(0, 0.05), margin=jnp.linalg.norm(obj_init - target),
                                sigmoid="long_tail")
        grasped = self._caging(action, obj, sim, vectors)
        lifted = (tcp_to_obj < 0.02) & (obs[3] > 0) & (obj[2] - 0.01 > obj_init[2])
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(lifted, 1.0 + 5.0 * in_place, 0.0)
        reward = jnp.where(obj_to_target < 0.05, 10.0, reward)
        return reward, self._info(obs, sim, vectors, (obj_to_target, tcp_to_obj, grasped, in_place))


@dataclasses.dataclass(frozen=True)
class PickOutOfHole(_PickTask):
    """Lift the puck out of the hole in the board to a goal above the table; success within 7 cm."""

    name: ClassVar[str] = "pick-out-of-hole-v3"
    metaworld_class: ClassVar[str] = "SawyerPickOutOfHoleEnvV3"
    scene: ClassVar[str] = "pick_out_of_hole"
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    hand_low: tuple[float, float, float] = (-0.5, 0.40, -0.05)
    obj_low: tuple[float, ...] = (0.0, 0.75, 0.02, -0.1, 0.5, 0.15)
    obj_high: tuple[float, ...] = (0.0, 0.75, 0.02, 0.1, 0.6, 0.3)
    goal_low: tuple[float, ...] | None = (-0.1, 0.5, 0.15)
    goal_high: tuple[float, ...] | None = (0.1, 0.6, 0.3)

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.body_com("obj"), sim.body_quat("obj")])  # raw xquat (w, x, y, z)

    def evaluate(self, obs, action, sim, vectors):
        obj, tcp, target, obj_init = obs[4:7], sim.tcp_center, vectors["target_pos"], vectors["obj_init_pos"]
        obj_to_target, tcp_to_obj = jnp.linalg.norm(obj - target), jnp.linalg.norm(obj - tcp)
        radius = jnp.linalg.norm(tcp[:2] - obj_init[:2])  # the floor is a funnel around the hole
        floor = jnp.where(radius <= 0.03, 0.0, 0.015 * jnp.log(jnp.maximum(radius - 0.03, 1e-12)) + 0.15)
        above_floor = jnp.where(tcp[2] >= floor, 1.0, ru.tolerance(jnp.maximum(floor - tcp[2], 0.0), bounds=(0.0, 0.01),
                                                                   margin=0.02, sigmoid="long_tail"))
        grasped = ru.gripper_caging_reward(action, obj, obj_init, vectors["init_tcp"], tcp, sim.body_pos("leftpad"),
                                           sim.body_pos("rightpad"), obj_radius=0.015, pad_success_thresh=0.02,
                                           object_reach_radius=0.01, xz_thresh=0.03, desired_gripper_effort=0.1,
                                           high_density=True)
        in_place = ru.tolerance(obj_to_target, bounds=(0, 0.02), margin=jnp.linalg.norm(obj_init - target),
                                sigmoid="long_tail")
        grasp = (tcp_to_obj < 0.04) & (obj[2] - 0.02 > obj_init[2]) & ~(obs[3] < 0.33)
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(
            grasp, 1.0 + 5.0 * ru.hamacher_product(in_place, above_floor), 0.0)
        reward = jnp.where(obj_to_target < 0.05, 10.0, reward)
        info = self._info(obs, sim, vectors, (obj_to_target, tcp_to_obj, grasped, in_place))
        return reward, info | {"grasp_success": grasp.astype(jnp.float32)}


@dataclasses.dataclass(frozen=True)
class ShelfPlace(_PickTask):
    """Put the block on the shelf's middle board; success within 7 cm of the goal there."""

    name: ClassVar[str] = "shelf-place-v3"
    metaworld_class: ClassVar[str] = "SawyerShelfPlaceEnvV3"
    scene: ClassVar[str] = "shelf_placing"
    moved_bodies: ClassVar[tuple[str, ...]] = ("shelf",)
    min_goal_dist: ClassVar[float] = 0.1
    obj_low: tuple[float, ...] = (-0.1, 0.5, 0.019, -0.1, 0.8, 0.299)  # block xyz, then goal xyz
    obj_high: tuple[float, ...] = (0.1, 0.6, 0.021, 0.1, 0.9, 0.301)
    goal_low: tuple[float, ...] | None = (-0.1, 0.8, 0.299)
    goal_high: tuple[float, ...] | None = (0.1, 0.9, 0.301)

    def place(self, rand_vec):
        return set_obj_xyz(rand_vec, keep_z=True, body_pos={"shelf": rand_vec[3:] - jnp.array([0.0, 0.0, 0.3])})

    def init_vectors(self, rand_vec, sim):
        # the goal site sits 0.3 above the shelf's origin: `model.site("goal").pos + model.body("shelf").pos`
        target = jnp.array([0.0, 0.0, 0.3]) + (rand_vec[3:] - jnp.array([0.0, 0.0, 0.3]))
        return {"target_pos": target, "obj_init_pos": sim.body_com("obj")}

    def evaluate(self, obs, action, sim, vectors):
        obj, tcp, target, obj_init = obs[4:7], sim.tcp_center, vectors["target_pos"], vectors["obj_init_pos"]
        obj_to_target, tcp_to_obj = jnp.linalg.norm(obj - target), jnp.linalg.norm(obj - tcp)
        in_place = ru.tolerance(obj_to_target, bounds=(0, 0.05), margin=jnp.linalg.norm(obj_init - target),
                                sigmoid="long_tail")
        grasped = ru.gripper_caging_reward(action, obj, obj_init, vectors["init_tcp"], tcp, sim.body_pos("leftpad"),
                                           sim.body_pos("rightpad"), obj_radius=0.02, pad_success_thresh=0.05,
                                           object_reach_radius=0.01, xz_thresh=0.01)
        reward = ru.hamacher_product(grasped, in_place)
        low, in_x = (0.0 < obj[2]) & (obj[2] < 0.24), (target[0] - 0.15 < obj[0]) & (obj[0] < target[0] + 0.15)
        front = target[1] - 3 * 0.05
        bound_loss = ru.hamacher_product((obj[1] - front) / (3 * 0.05), (0.24 - obj[2]) / 0.24)
        in_place = jnp.where(low & in_x & (front < obj[1]) & (obj[1] < target[1]),
                             jnp.clip(in_place - bound_loss, 0.0, 1.0), in_place)
        in_place = jnp.where(low & in_x & (obj[1] > target[1]), 0.0, in_place)
        lifted = (tcp_to_obj < 0.025) & (obs[3] > 0) & (obj[2] - 0.01 > obj_init[2])
        reward = jnp.where(lifted, reward + 1.0 + 5.0 * in_place, reward)
        reward = jnp.where(obj_to_target < 0.05, 10.0, reward)
        return reward, self._info(obs, sim, vectors, (obj_to_target, tcp_to_obj, grasped, in_place))
