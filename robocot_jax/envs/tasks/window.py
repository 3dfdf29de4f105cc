"""window-open-v3 and window-close-v3 (MetaWorld's SawyerWindowOpenEnvV3 / SawyerWindowCloseEnvV3, reward v2).

The sash (`windowb_a`) slides along x on `window_slide` (qpos 9, range [0, 0.2]). Open pushes its handle
from slide 0 to +0.2 m, close from 0.2 back to 0. The object observation is a handle site; its quaternion
slot is zeros, as in MetaWorld.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task

SLIDE_QPOS = 9  # window_slide
SLIDE_TRAVEL = 0.2  # the joint range, and the target offset of window-open
HANDLE_RADIUS = 0.02


@dataclasses.dataclass(frozen=True)
class _WindowTask(Task):
    scene: ClassVar[str] = "window"
    moved_bodies: ClassVar[tuple[str, ...]] = ("window",)
    moved_sites: ClassVar[tuple[str, ...]] = ("goal",)
    handle_site: ClassVar[str]
    reach_sigmoid: ClassVar[str]  # open: long_tail, close: gaussian (MetaWorld's choice)

    hand_init_pos: tuple[float, float, float] = (0.0, 0.4, 0.2)
    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    target_radius: float = 0.05  # TARGET_RADIUS

    def object_obs(self, sim: Sim, vectors):
        return jnp.concatenate([sim.site_pos(self.handle_site), jnp.zeros(4)])

    def evaluate(self, obs, action, sim, vectors):
        handle, tcp, target = sim.site_pos(self.handle_site), sim.tcp_center, vectors["target_pos"]
        target_to_obj = jnp.abs(handle[0] - target[0])
        target_to_obj_init = jnp.abs(vectors["in_place_start_x"] - target[0])
        in_place = ru.tolerance(target_to_obj, bounds=(0, self.target_radius),
                                margin=jnp.abs(target_to_obj_init - self.target_radius), sigmoid="long_tail")
        tcp_to_obj = jnp.linalg.norm(handle - tcp)
        tcp_to_obj_init = jnp.linalg.norm(vectors["handle_pos_init"] - vectors["init_tcp"])
        reach = ru.tolerance(tcp_to_obj, bounds=(0, HANDLE_RADIUS), margin=jnp.abs(tcp_to_obj_init - HANDLE_RADIUS),
                             sigmoid=self.reach_sigmoid)
        reward = 10.0 * ru.hamacher_product(reach, in_place)
        info = {"success": (target_to_obj <= self.target_radius).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.05).astype(jnp.float32),
                "grasp_success": jnp.float32(1.0), "grasp_reward": reach, "in_place_reward": in_place,
                "obj_to_target": target_to_obj}
        return reward, info


@dataclasses.dataclass(frozen=True)
class WindowOpen(_WindowTask):
    """Slide the window open by pushing its handle 0.2 m along +x; success within 5 cm (in x) of the target."""

    name: ClassVar[str] = "window-open-v3"
    metaworld_class: ClassVar[str] = "SawyerWindowOpenEnvV3"
    handle_site: ClassVar[str] = "handleOpenStart"
    reach_sigmoid: ClassVar[str] = "long_tail"
    obj_low: tuple[float, ...] = (-0.1, 0.7, 0.16)
    obj_high: tuple[float, ...] = (0.1, 0.9, 0.16)

    def _target(self, rand_vec):
        return rand_vec + jnp.array([SLIDE_TRAVEL, 0.0, 0.0])

    def place(self, rand_vec):
        return Placement(body_pos={"window": rand_vec}, site_pos={"goal": self._target(rand_vec)},
                         qpos={SLIDE_QPOS: jnp.asarray(0.0)})

    def init_vectors(self, rand_vec, sim):
        # in_place's margin starts from the window body's x (`obj_init_pos[0]`), not the handle's
        return {"target_pos": self._target(rand_vec), "in_place_start_x": rand_vec[0],
                "handle_pos_init": sim.site_pos(self.handle_site)}


@dataclasses.dataclass(frozen=True)
class WindowClose(_WindowTask):
    """Slide the (open) window shut by pushing its handle 0.2 m along -x; success within 5 cm of the target."""

    name: ClassVar[str] = "window-close-v3"
    metaworld_class: ClassVar[str] = "SawyerWindowCloseEnvV3"
    handle_site: ClassVar[str] = "handleCloseStart"
    reach_sigmoid: ClassVar[str] = "gaussian"
    obj_low: tuple[float, ...] = (0.0, 0.75, 0.2)
    obj_high: tuple[float, ...] = (0.0, 0.9, 0.2)

    def place(self, rand_vec):
        return Placement(body_pos={"window": rand_vec}, site_pos={"goal": rand_vec},
                         qpos={SLIDE_QPOS: jnp.asarray(SLIDE_TRAVEL)})

    def init_vectors(self, rand_vec, sim):
        handle = sim.site_pos(self.handle_site)  # already at slide 0.2 (MetaWorld: slide-0 site + 0.2 in x)
        return {"target_pos": rand_vec, "in_place_start_x": handle[0], "handle_pos_init": handle}

    def object_obs(self, sim: Sim, vectors):
        """MetaWorld's reset observation reads the handle before any forward pass after `qpos = 0.2`, so its
        first frame shows the handle at slide 0; we reproduce that on the reset frame (sim time 0)."""
        handle = sim.site_pos(self.handle_site)
        stale = jnp.where(sim.data.time == 0, SLIDE_TRAVEL, 0.0)
        return jnp.concatenate([handle - jnp.array([1.0, 0.0, 0.0]) * stale, jnp.zeros(4)])
