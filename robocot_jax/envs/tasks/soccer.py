"""soccer-v3 (MetaWorld's SawyerSoccerEnvV3, reward v2): push the ball into the goal net.

The ball is a free body (qpos 9:16); the reset moves the goal (`goal_whole`) and places the ball at least
15 cm (in xy) from it. MetaWorld quirks kept on purpose, since the reward must equal MetaWorld's:
  * `init_left_pad`/`init_right_pad` are live views of the pads' current positions (gymnasium's
    `get_body_com` returns `data.xpos` without copying), so the caging margins use the current pads;
  * the in-place margin is measured from the ball's *current* position to its initial one;
  * success uses the unscaled ball-goal distance (<= 7 cm), the reward override the x-scaled one.
`grasp_success` is MetaWorld's: both pads touching the ball (`touch_geom`, the physics backend's pad forces; NaN
on `warp`), the gripper open and the ball lifted 2 cm.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task
from robocot_jax.envs.tasks.poses import xyzw_quat

BALL_QPOS = 9  # free joint: qpos 9:12 position, 12:16 quaternion; qvel 9:15
BALL_Z = 0.03  # init_config obj_init_pos[2]
MIN_BALL_GOAL_DIST = 0.15
X_SCALING = np.array([3.0, 1.0, 1.0])


@dataclasses.dataclass(frozen=True)
class Soccer(Task):
    """Push the soccer ball into the net; success when the ball is within 7 cm of the goal position."""

    name: ClassVar[str] = "soccer-v3"
    metaworld_class: ClassVar[str] = "SawyerSoccerEnvV3"
    scene: ClassVar[str] = "soccer"
    moved_bodies: ClassVar[tuple[str, ...]] = ("goal_whole",)
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    touch_geom: ClassVar[str | None] = "objGeom"  # SawyerXYZEnv._get_id_main_object

    hand_init_pos: tuple[float, float, float] = (0.0, 0.6, 0.2)
    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    obj_low: tuple[float, ...] = (-0.1, 0.6, 0.03, -0.1, 0.8, 0.0)  # ball xyz, then goal xyz
    obj_high: tuple[float, ...] = (0.1, 0.7, 0.03, 0.1, 0.9, 0.0)
    goal_low: tuple[float, ...] | None = (-0.1, 0.8, 0.0)
    goal_high: tuple[float, ...] | None = (0.1, 0.9, 0.0)
    obj_radius: float = 0.013  # OBJ_RADIUS
    target_radius: float = 0.07  # TARGET_RADIUS

    def sample_rand_vec(self, key):
        """MetaWorld's reset redraws until the ball is >= 15 cm (xy) from the goal; same rejection loop."""

        def draw(carry):
            key, _ = carry
            key, sub = jax.random.split(key)
            return key, Task.sample_rand_vec(self, sub)

        def too_close(carry):
            vec = carry[1]
            return jnp.linalg.norm(vec[:2] - vec[3:5]) < MIN_BALL_GOAL_DIST

        return jax.lax.while_loop(too_close, draw, draw((key, jnp.zeros(len(self.obj_low)))))[1]

    @staticmethod
    def _ball_init(rand_vec):
        return jnp.concatenate([rand_vec[:2], jnp.array([BALL_Z])])

    def place(self, rand_vec):
        ball = self._ball_init(rand_vec)
        qpos = {BALL_QPOS + i: ball[i] for i in range(3)}
        qvel = {BALL_QPOS + i: jnp.asarray(0.0) for i in range(6)}
        return Placement(body_pos={"goal_whole": rand_vec[3:]}, site_pos={"goal": rand_vec[3:]}, qpos=qpos, qvel=qvel)

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": rand_vec[3:], "obj_init_pos": self._ball_init(rand_vec)}

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.body_pos("soccer_ball"), xyzw_quat(sim.body_quat("soccer_ball"))])

    def evaluate(self, obs, action, sim, vectors):
        obj, tcp_opened, tcp = obs[4:7], obs[3], sim.tcp_center
        target, obj_init = vectors["target_pos"], vectors["obj_init_pos"]
        tcp_to_obj = jnp.linalg.norm(obj - tcp)
        target_to_obj = jnp.linalg.norm((obj - target) * X_SCALING)
        target_to_obj_init = jnp.linalg.norm((obj - obj_init) * X_SCALING)
        in_place = ru.tolerance(target_to_obj, bounds=(0, self.target_radius), margin=target_to_obj_init,
                                sigmoid="long_tail")
        goal_line = target[1] - 0.1
        off_target = (obj[1] > goal_line) & (jnp.abs(obj[0] - target[0]) > 0.10)
        in_place = jnp.where(off_target,
                             jnp.clip(in_place - 2 * ((obj[1] - goal_line) / (1 - goal_line)), 0.0, 1.0), in_place)
        grasped = ru.push_caging_reward(obj, obj_init, vectors["init_tcp"], tcp, sim.body_pos("leftpad"),
                                        sim.body_pos("rightpad"), self.obj_radius, grip_margin=0.01, xz_margin=0.005)
        reward = jnp.where(target_to_obj < self.target_radius, 10.0, 3.0 * grasped + 6.5 * in_place)
        obj_to_target = jnp.linalg.norm(obj - target)
        lifted_open = (tcp_opened > 0) & (obj[2] - 0.02 > obj_init[2])
        info = {"success": (obj_to_target <= 0.07).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.03).astype(jnp.float32),
                "grasp_success": sim.touching(self.touch_geom) * lifted_open, "grasp_reward": grasped,
                "in_place_reward": in_place, "obj_to_target": obj_to_target}
        return reward, info
