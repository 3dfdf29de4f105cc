"""handle-press(-side)-v3 and handle-pull(-side)-v3 (MetaWorld's SawyerHandlePress*EnvV3 / SawyerHandlePull*EnvV3,
reward v2): push the handle down its slide joint (qpos 9) or lift it up, the housing facing the robot or sideways.

The reset moves the housing (`box`) and sets the handle's joint (-0.001 raised for pressing, -0.1 lowered for
pulling). MetaWorld's hand reset runs with the episode's housing in place and the handle at its qpos0; for some
housings the handle pushes the hand then, so the env reruns it per episode (`Task.settle_steps`). Objects are
observed as a site with a zero quaternion. MetaWorld quirks kept, since rewards must equal
MetaWorld's: handle-pull compares the handle's y (`obj[1]`) with its initial *height* for the lifting bonus, and
its `obj_init_pos` is the random vector itself (the housing's position), handle-pull-side's the handle's centre.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task
from robocot_jax.envs.tasks.carry import grasped_reward

HANDLE_QPOS = 9


@dataclasses.dataclass(frozen=True)
class _HandleTask(Task):
    moved_bodies: ClassVar[tuple[str, ...]] = ("box",)
    settle_steps: ClassVar[int] = 50  # the hand reset runs with the episode's box, whose handle can push the hand
    handle_qpos: ClassVar[float]  # the reset's `_set_obj_xyz`
    handle_site: ClassVar[str]  # the observed point on the handle
    target_site: ClassVar[str]

    hand_init_pos: tuple[float, float, float] = (0.0, 0.6, 0.2)
    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)

    def place(self, rand_vec):
        return Placement(body_pos={"box": rand_vec}, qpos={HANDLE_QPOS: jnp.asarray(self.handle_qpos)},
                         qvel={HANDLE_QPOS: jnp.asarray(0.0)})

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.site_pos(self.handle_site), jnp.zeros(4)])


@dataclasses.dataclass(frozen=True)
class HandlePress(_HandleTask):
    """Press the handle down; success within 2 cm (in z) of the `goalPress` site."""

    name: ClassVar[str] = "handle-press-v3"
    metaworld_class: ClassVar[str] = "SawyerHandlePressEnvV3"
    scene: ClassVar[str] = "handle_press"
    handle_qpos: ClassVar[float] = -0.001
    handle_site: ClassVar[str] = "handleStart"
    target_site: ClassVar[str] = "goalPress"
    target_radius: ClassVar[float] = 0.02
    obj_low: tuple[float, ...] = (-0.1, 0.8, -0.001)
    obj_high: tuple[float, ...] = (0.1, 0.9, 0.001)
    goal_low: tuple[float, ...] | None = (-0.1, 0.55, 0.04)
    goal_high: tuple[float, ...] | None = (0.1, 0.70, 0.08)

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": sim.site_pos(self.target_site), "handle_init_pos": sim.site_pos(self.handle_site)}

    def evaluate(self, obs, action, sim, vectors):
        obj, target, handle_init = obs[4:7], vectors["target_pos"], vectors["handle_init_pos"]
        radius, handle_radius = self.target_radius, 0.02
        target_to_obj = jnp.abs(obj[2] - target[2])
        in_place = ru.tolerance(target_to_obj, bounds=(0, radius),
                                margin=jnp.abs(jnp.abs(handle_init[2] - target[2]) - radius), sigmoid="long_tail")
        tcp_to_obj = jnp.linalg.norm(obj - sim.tcp_center)
        tcp_to_obj_init = jnp.linalg.norm(handle_init - vectors["init_tcp"])
        reach = ru.tolerance(tcp_to_obj, bounds=(0, handle_radius), margin=jnp.abs(tcp_to_obj_init - handle_radius),
                             sigmoid="long_tail")
        reward = 10.0 * jnp.where(target_to_obj <= radius, 1.0, ru.hamacher_product(reach, in_place))
        info = {"success": (target_to_obj <= radius).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.05).astype(jnp.float32), "grasp_success": jnp.float32(1.0),
                "grasp_reward": reach, "in_place_reward": in_place, "obj_to_target": target_to_obj}
        return reward, info


@dataclasses.dataclass(frozen=True)
class HandlePressSide(HandlePress):
    """handle-press with the housing turned sideways, left of the robot."""

    name: ClassVar[str] = "handle-press-side-v3"
    metaworld_class: ClassVar[str] = "SawyerHandlePressSideEnvV3"
    scene: ClassVar[str] = "handle_press_sideways"
    obj_low: tuple[float, ...] = (-0.35, 0.65, -0.001)
    obj_high: tuple[float, ...] = (-0.25, 0.75, 0.001)
    goal_low: tuple[float, ...] | None = None
    goal_high: tuple[float, ...] | None = None


@dataclasses.dataclass(frozen=True)
class _HandlePull(_HandleTask):
    handle_qpos: ClassVar[float] = -0.1
    target_site: ClassVar[str] = "goalPull"
    pad_success_thresh: ClassVar[float]
    obj_radius: ClassVar[float]
    success_dist: ClassVar[float]
    lift_axis: ClassVar[int] = 2  # the lifting bonus compares obj[lift_axis] with the initial height

    def _target_error(self, obj, target):
        """The distance from `obj` to the goal that the in-place reward and success measure."""
        raise NotImplementedError

    def evaluate(self, obs, action, sim, vectors):
        obj, target, obj_init = obs[4:7], vectors["target_pos"], vectors["obj_init_pos"]
        target_to_obj = self._target_error(obj, target)
        in_place = ru.tolerance(target_to_obj, bounds=(0, 0.05), margin=self._target_error(obj_init, target),
                                sigmoid="long_tail")
        grasped = grasped_reward(action, obj, sim, vectors, pad_success_thresh=self.pad_success_thresh,
                                 obj_radius=self.obj_radius, object_reach_radius=0.01, xz_thresh=0.01,
                                 high_density=True)
        tcp_opened, tcp_to_obj = obs[3], jnp.linalg.norm(obj - sim.tcp_center)
        lifting = (tcp_to_obj < 0.035) & (tcp_opened > 0) & (obj[self.lift_axis] - 0.01 > obj_init[2])
        reward = ru.hamacher_product(grasped, in_place) + jnp.where(lifting, 1.0 + 5.0 * in_place, 0.0)
        reward = jnp.where(target_to_obj < 0.05, 10.0, reward)
        info = {"success": (target_to_obj <= self.success_dist).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.05).astype(jnp.float32),
                "grasp_success": ((tcp_opened > 0) & (obj[2] - 0.03 > obj_init[2])).astype(jnp.float32),
                "grasp_reward": grasped, "in_place_reward": in_place, "obj_to_target": target_to_obj}
        return reward, info


@dataclasses.dataclass(frozen=True)
class HandlePull(_HandlePull):
    """Lift the handle up; success within 5 cm (in z) of the `goalPull` site."""

    name: ClassVar[str] = "handle-pull-v3"
    metaworld_class: ClassVar[str] = "SawyerHandlePullEnvV3"
    scene: ClassVar[str] = "handle_press"
    handle_site: ClassVar[str] = "handleRight"
    pad_success_thresh: ClassVar[float] = 0.05
    obj_radius: ClassVar[float] = 0.022
    success_dist: ClassVar[float] = 0.05
    lift_axis: ClassVar[int] = 1  # MetaWorld tests obj[1] (y) against the initial height
    obj_low: tuple[float, ...] = (-0.1, 0.8, -0.001)
    obj_high: tuple[float, ...] = (0.1, 0.9, 0.001)
    goal_low: tuple[float, ...] | None = (-0.1, 0.55, 0.04)
    goal_high: tuple[float, ...] | None = (0.1, 0.70, 0.18)

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": sim.site_pos(self.target_site), "obj_init_pos": rand_vec}

    def _target_error(self, obj, target):
        return jnp.abs(target[2] - obj[2])


@dataclasses.dataclass(frozen=True)
class HandlePullSide(_HandlePull):
    """Lift the sideways handle up; success within 8 cm of the `goalPull` site."""

    name: ClassVar[str] = "handle-pull-side-v3"
    metaworld_class: ClassVar[str] = "SawyerHandlePullSideEnvV3"
    scene: ClassVar[str] = "handle_press_sideways"
    handle_site: ClassVar[str] = "handleCenter"
    pad_success_thresh: ClassVar[float] = 0.06
    obj_radius: ClassVar[float] = 0.032
    success_dist: ClassVar[float] = 0.08
    obj_low: tuple[float, ...] = (-0.35, 0.65, 0.0)
    obj_high: tuple[float, ...] = (-0.25, 0.75, 0.0)

    def init_vectors(self, rand_vec, sim):
        return {"target_pos": sim.site_pos(self.target_site), "obj_init_pos": sim.site_pos(self.handle_site)}

    def _target_error(self, obj, target):
        return jnp.linalg.norm(obj - target)
