"""button-press-topdown-v3 (MetaWorld's SawyerButtonPressTopdownEnvV3, reward v2)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from robocot_jax.envs import reward_utils as ru
from robocot_jax.envs.tasks.base import Placement, Sim, Task


@dataclasses.dataclass(frozen=True)
class ButtonPressTopdown(Task):
    """Press the button down from above; success when its top is within 2.4 cm of the `hole` site height."""

    name: ClassVar[str] = "button-press-topdown-v3"
    metaworld_class: ClassVar[str] = "SawyerButtonPressTopdownEnvV3"
    scene: ClassVar[str] = "button_press_topdown"
    moved_bodies: ClassVar[tuple[str, ...]] = ("box",)

    hand_init_pos: tuple[float, float, float] = (0.0, 0.4, 0.2)
    hand_low: tuple[float, float, float] = (-0.5, 0.40, 0.05)
    hand_high: tuple[float, float, float] = (0.5, 1.0, 0.5)
    obj_low: tuple[float, ...] = (-0.1, 0.8, 0.115)
    obj_high: tuple[float, ...] = (0.1, 0.9, 0.115)

    def place(self, rand_vec):
        return Placement(body_pos={"box": rand_vec})

    def init_vectors(self, rand_vec, sim: Sim):
        target = sim.site_pos("hole")
        return {"target_pos": target, "obj_init_pos": rand_vec,
                "obj_to_target_init": jnp.abs(target[2] - sim.site_pos("buttonStart")[2])}

    def object_obs(self, sim, vectors):
        return jnp.concatenate([sim.body_com("button") + jnp.array([0.0, 0.0, 0.193]), sim.body_quat("button")])

    def evaluate(self, obs, action, sim, vectors):
        obj, tcp = obs[4:7], sim.tcp_center
        tcp_to_obj = jnp.linalg.norm(obj - tcp)
        tcp_to_obj_init = jnp.linalg.norm(obj - vectors["init_tcp"])
        obj_to_target = jnp.abs(vectors["target_pos"][2] - obj[2])
        tcp_closed = 1.0 - obs[3]
        near_button = ru.tolerance(tcp_to_obj, bounds=(0, 0.01), margin=tcp_to_obj_init, sigmoid="long_tail")
        pressed = ru.tolerance(obj_to_target, bounds=(0, 0.005), margin=vectors["obj_to_target_init"],
                               sigmoid="long_tail")
        reward = 5.0 * ru.hamacher_product(tcp_closed, near_button) + jnp.where(tcp_to_obj <= 0.03, 5.0 * pressed, 0.0)
        info = {"success": (obj_to_target <= 0.024).astype(jnp.float32),
                "near_object": (tcp_to_obj <= 0.05).astype(jnp.float32),
                "grasp_success": (obs[3] > 0).astype(jnp.float32),
                "grasp_reward": near_button, "in_place_reward": pressed, "obj_to_target": obj_to_target}
        return reward, info
