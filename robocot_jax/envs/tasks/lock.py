"""door-lock-v3 and door-unlock-v3 (MetaWorld's SawyerDoorLockEnvV3 / SawyerDoorUnlockEnvV3, reward v2): turn the
safe door's lock lever (`lock_link`, hinge qpos 9) down to lock it, or push it sideways to unlock it.

MetaWorld quirks kept, since resets and rewards must equal MetaWorld's:
  * door-lock's reset steps the physics one env step (`frame_skip` mj_steps) after moving the door, then reads
    the lock's position for the goal (`settle_steps`); in both, the hand reset runs with the episode's door in
    place (MetaWorld's reset calls reset_model twice, the second time after `mj_resetData`), and for some doors
    the lever pushes the hand during it;
  * `init_left_pad` (door-lock) and `obj_init_pos` (door-unlock, the lock body's `xpos`) are live views of the
    current state, so door-lock's reach margin is the current pad-lock distance and door-unlock's ready-to-push
    margin uses the lock's current position;
  * the observed quaternion is the door body's MuJoCo (w, x, y, z) `xquat`.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task

LOCK_QPOS = 9
LOCK_LENGTH = 0.1  # `_lock_length`, the in-place margin
SCALE = np.array([0.25, 1.0, 0.5])  # x errors count a quarter, z half


@dataclasses.dataclass(frozen=True)
class _LockTask(Task):
    scene: ClassVar[str] = "door_lock"
    moved_bodies: ClassVar[tuple[str, ...]] = ("door",)
    lock_site: ClassVar[str]  # the observed point on the lever
    target_offset: ClassVar[tuple[float, float, float]]  # goal - the lock body's position after the reset

    hand_init_pos: tuple[float, float, float] = (0.0, 0.6, 0.2)
    hand_low: tuple[float, float, float] = (-0.5, 0.40, -0.15)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    obj_low: tuple[float, ...] = (-0.1, 0.8, 0.15)
    obj_high: tuple[float, ...] = (0.1, 0.85, 0.15)

    def init_vectors(self, rand_vec, sim: Sim):
        return {"target_pos": sim.body_pos("lock_link") + jnp.asarray(self.target_offset)}

    def object_obs(self, sim, vectors):
        return jnp.concatenate([sim.site_pos(self.lock_site), sim.body_quat("door_link")])

    @staticmethod
    def _info(obs, reach_dist, obj_to_target, near, in_place):
        return {"success": (obj_to_target <= 0.02).astype(jnp.float32),
                "near_object": (reach_dist <= 0.05).astype(jnp.float32),
                "grasp_success": (obs[3] > 0).astype(jnp.float32), "grasp_reward": near,
                "in_place_reward": in_place, "obj_to_target": obj_to_target}


@dataclasses.dataclass(frozen=True)
class DoorLock(_LockTask):
    """Turn the lock lever down; success when the lever's tip is within 2 cm (in z) of the goal."""

    name: ClassVar[str] = "door-lock-v3"
    metaworld_class: ClassVar[str] = "SawyerDoorLockEnvV3"
    settle_steps: ClassVar[int] = 51  # the hand reset's 50 env steps, then the reset's own frame_skip mj_steps
    lock_site: ClassVar[str] = "lockStartLock"
    target_offset: ClassVar[tuple[float, float, float]] = (0.0, -0.04, -0.1)

    def place(self, rand_vec):
        return Placement(body_pos={"door": rand_vec})

    def evaluate(self, obs, action, sim, vectors):
        obj, pad = obs[4:7], sim.body_com("leftpad")
        tcp_to_obj = jnp.linalg.norm((obj - pad) * SCALE)  # margin: the same, from the live `init_left_pad`
        obj_to_target = jnp.abs(vectors["target_pos"][2] - obj[2])
        near = ru.tolerance(tcp_to_obj, bounds=(0, 0.01), margin=tcp_to_obj, sigmoid="long_tail")
        pressed = ru.tolerance(obj_to_target, bounds=(0, 0.005), margin=LOCK_LENGTH, sigmoid="long_tail")
        reward = 2.0 * ru.hamacher_product(jnp.maximum(obs[3], 0.0), near) + 8.0 * pressed
        return reward, self._info(obs, tcp_to_obj, obj_to_target, near, pressed)


@dataclasses.dataclass(frozen=True)
class DoorUnlock(_LockTask):
    """Push the (locked) lever sideways; success when its tip is within 2 cm (in x) of the goal."""

    name: ClassVar[str] = "door-unlock-v3"
    metaworld_class: ClassVar[str] = "SawyerDoorUnlockEnvV3"
    settle_steps: ClassVar[int] = 50  # the hand reset runs with the episode's door, whose lever can push the hand
    lock_site: ClassVar[str] = "lockStartUnlock"
    target_offset: ClassVar[tuple[float, float, float]] = (0.1, -0.04, 0.0)
    goal_low: tuple[float, ...] | None = (0.0, 0.64, 0.21)
    goal_high: tuple[float, ...] | None = (0.2, 0.7, 0.2111)

    def place(self, rand_vec):
        return Placement(body_pos={"door": rand_vec}, qpos={LOCK_QPOS: jnp.asarray(1.5708)},
                         qvel={LOCK_QPOS: jnp.asarray(0.0)})

    def evaluate(self, obs, action, sim, vectors):
        gripper, lock = obs[:3], obs[4:7]
        shoulder = jnp.array([0.0, 0.055, 0.07])  # the gripper's shoulder rather than its fingers
        shoulder_to_lock = jnp.linalg.norm((gripper + shoulder - lock) * SCALE)
        margin = jnp.linalg.norm((vectors["init_tcp"] + shoulder - sim.body_pos("lock_link")) * SCALE)
        ready = ru.tolerance(shoulder_to_lock, bounds=(0, 0.02), margin=margin, sigmoid="long_tail")
        obj_to_target = jnp.abs(vectors["target_pos"][0] - lock[0])
        pushed = ru.tolerance(obj_to_target, bounds=(0, 0.005), margin=LOCK_LENGTH, sigmoid="long_tail")
        return 2.0 * ready + 8.0 * pushed, self._info(obs, shoulder_to_lock, obj_to_target, ready, pushed)
