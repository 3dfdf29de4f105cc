"""The Sawyer MetaWorld env in MJX, following MetaWorld v3's `SawyerXYZEnv` step by step.

step: action clipped to [-1, 1]; mocap += xyz * action_scale, clipped to mocap bounds; mocap_quat fixed;
ctrl = [a, -a] to the finger actuators; `frame_skip` physics steps; kinematics (MetaWorld's `mj_forward`);
obs = [hand 3, gripper 1, objects 14 | previous frame's 18 | goal 3], clipped to MetaWorld's obs space;
dense reward v2 + success from the task. MetaWorld never terminates: `done` = `truncation` at the
episode length (default `max_path_length` = 500).
reset: MetaWorld's hand-reset state (`scene.hand_reset_state`), task placement from a random vector,
kinematics, task vectors; both obs halves are the current frame, as in `SawyerXYZEnv.reset`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx

from robocot_jax.envs import physics, scene
from robocot_jax.envs.scene import HAND_RESET_STEPS
from robocot_jax.envs.tasks.base import Sim, Task
from robocot_jax.render import RenderOptions, renderer_for_env

HAND_SPACE_LOW = np.array([-0.525, 0.348, -0.0525])  # SawyerXYZEnv._HAND_SPACE
HAND_SPACE_HIGH = np.array([0.525, 1.025, 0.7])
OBS_OBJ_LEN = 14
MOCAP_QUAT = np.array([1.0, 0.0, 1.0, 0.0])


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Env options; defaults are MetaWorld's (MT1 observability: the goal is in the observation)."""

    episode_length: int = 500  # <= the task's max_path_length
    frame_skip: int = 5
    action_scale: float = 1.0 / 100
    partially_observable: bool = False  # True zeroes the goal as MetaWorld's ML benchmarks do
    backend: str = "jax"  # physics: jax (MJX), warp (MJX-Warp, CUDA), native (C MuJoCo, CPU); envs.physics
    native_threads: int = 0  # native backend's worker threads (0: one per core)
    colliders: str = "auto"  # auto (the backend's), metaworld (native, warp) or primitives; physics.COLLIDERS

    def __post_init__(self):
        if self.native_threads < 0:
            raise ValueError(f"native_threads must be >= 0 (0: one per core); got {self.native_threads}")
        if self.episode_length < 1 or self.frame_skip < 1:
            raise ValueError(f"episode_length and frame_skip must be >= 1, got {self.episode_length}, "
                             f"{self.frame_skip}")
        physics.keeps_metaworld_colliders(self.backend, self.colliders)  # checks both


@struct.dataclass
class State:
    """One env's state (a pytree; batch it with vmap)."""

    data: mjx.Data
    obs: jax.Array  # [39]
    reward: jax.Array  # MetaWorld dense reward (v2)
    done: jax.Array  # float 0/1; = truncation (MetaWorld never terminates)
    truncation: jax.Array
    success: jax.Array  # float 0/1, MetaWorld's info["success"]
    metrics: dict[str, jax.Array]
    info: dict[str, Any]  # step, prev_obs [18], rand_vec, body_pos, site_pos, task vectors, rng (wrapper)


class MetaWorldEnv:
    """`reset(key) -> State`, `step(state, action) -> State` for one MetaWorld task."""

    def __init__(self, task: Task, config: EnvConfig = EnvConfig()):
        if config.episode_length > task.max_path_length:
            raise ValueError(f"episode_length {config.episode_length} exceeds {task.name}'s max_path_length "
                             f"{task.max_path_length}")
        self.task, self.config = task, config
        own_colliders = physics.keeps_metaworld_colliders(config.backend, config.colliders)
        self.mj_model = scene.physics_model(task.scene, margin_shells=physics.needs_margin_shells(config.backend),
                                            metaworld_colliders=own_colliders)
        self.visual_model = scene.visual_model(task.scene)
        self.mjx_model = physics.put_model(self.mj_model, config.backend)
        self._data0 = physics.make_data(self.mj_model, config.backend)
        hand = scene.hand_reset_state(task.scene, tuple(task.hand_init_pos), config.frame_skip)
        self._hand_state = {k: jnp.asarray(v) for k, v in hand.items()}
        self._body_ids = np.array([self.mj_model.body(n).id for n in task.moved_bodies], dtype=np.int32)
        self._site_ids = np.array([self.mj_model.site(n).id for n in task.moved_sites], dtype=np.int32)
        self._advance = physics.make_advance(self.mj_model, config.backend, self._body_ids, config.frame_skip,
                                             config.native_threads, task.touch_geom)
        if 0 < task.settle_steps < HAND_RESET_STEPS:
            raise ValueError(f"{task.name}: settle_steps {task.settle_steps} must be 0 or >= the hand reset's "
                             f"{HAND_RESET_STEPS} env steps")
        # the hand reset's steps, then what reset_model adds after it: `init_tcp` is read between the two
        self._settle = [physics.make_advance(self.mj_model, config.backend, self._body_ids, config.frame_skip * n,
                                             config.native_threads)
                        for n in (HAND_RESET_STEPS, task.settle_steps - HAND_RESET_STEPS) if task.settle_steps and n]
        self._mocap_low = np.asarray(task.mocap_low if task.mocap_low is not None else task.hand_low)
        self._mocap_high = np.asarray(task.mocap_high if task.mocap_high is not None else task.hand_high)
        goal_low = task.goal_low if task.goal_low is not None else task.hand_low
        goal_high = task.goal_high if task.goal_high is not None else task.hand_high
        zeros = np.zeros(3)
        self._obs_low = np.concatenate([HAND_SPACE_LOW, [-1.0], np.full(OBS_OBJ_LEN, -np.inf)] * 2
                                       + [zeros if config.partially_observable else np.asarray(goal_low)])
        self._obs_high = np.concatenate([HAND_SPACE_HIGH, [1.0], np.full(OBS_OBJ_LEN, np.inf)] * 2
                                        + [zeros if config.partially_observable else np.asarray(goal_high)])

    # -- sizes --------------------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return 39

    @property
    def action_size(self) -> int:
        return 4

    @property
    def max_episode_steps(self) -> int:
        return self.config.episode_length

    # -- helpers ------------------------------------------------------------------------------------
    def model_for(self, info: dict[str, Any]) -> mjx.Model:
        """The mjx.Model with this env's reset-time body/site positions (per env under vmap)."""
        model = self.mjx_model
        if len(self._body_ids):
            model = model.replace(body_pos=model.body_pos.at[self._body_ids].set(info["body_pos"]))
        if len(self._site_ids):
            model = model.replace(site_pos=model.site_pos.at[self._site_ids].set(info["site_pos"]))
        return model

    def _pad_forces(self, force) -> dict[str, jax.Array] | None:
        """`Sim`'s pad contact forces on the task's `touch_geom` (MetaWorld's `touching_main_object`)."""
        return None if self.task.touch_geom is None else {self.task.touch_geom: force}

    def _frame_obs(self, sim: Sim, vectors) -> jax.Array:
        """`_get_curr_obs_combined_no_goal`: hand pos, gripper opening, objects padded to 14."""
        objects = self.task.object_obs(sim, vectors)
        padded = jnp.zeros(OBS_OBJ_LEN).at[: objects.shape[0]].set(objects)
        return jnp.concatenate([sim.hand_pos, sim.gripper_distance[None], padded])

    def _full_obs(self, frame, prev, vectors) -> jax.Array:
        goal = self.task.goal_obs(vectors)
        goal = jnp.zeros(3) if self.config.partially_observable else goal
        return jnp.clip(jnp.concatenate([frame, prev, goal]), self._obs_low, self._obs_high)

    # -- API ----------------------------------------------------------------------------------------
    def sample_rand_vec(self, key: jax.Array) -> jax.Array:
        """A random vector of MetaWorld's reset space (what `reset_to` places the task by)."""
        return self.task.sample_rand_vec(key)

    def reset(self, key: jax.Array) -> State:
        """A fresh episode with MetaWorld's randomisation drawn from `key`."""
        return self.reset_to(self.sample_rand_vec(key))

    def reset_to(self, rand_vec: jax.Array) -> State:
        """An episode from a given random vector (MetaWorld's `_last_rand_vec`), for parity checks."""
        placement = self.task.place(jnp.asarray(rand_vec, dtype=jnp.float32))
        info = {
            "body_pos": jnp.stack([jnp.asarray(placement.body_pos[n], jnp.float32) for n in self.task.moved_bodies])
            if self.task.moved_bodies else jnp.zeros((0, 3)),
            "site_pos": jnp.stack([jnp.asarray(placement.site_pos[n], jnp.float32) for n in self.task.moved_sites])
            if self.task.moved_sites else jnp.zeros((0, 3)),
        }
        model = self.model_for(info)
        hs = self._settled_hand_state(model, info["body_pos"]) if self._settle else self._hand_state
        qpos, qvel = hs["qpos"], hs["qvel"]
        for i, v in placement.qpos.items():
            qpos = qpos.at[i].set(v)
        for i, v in placement.qvel.items():
            qvel = qvel.at[i].set(v)
        data = self._data0.replace(qpos=qpos, qvel=qvel, mocap_pos=hs["mocap_pos"], mocap_quat=hs["mocap_quat"],
                                   ctrl=hs["ctrl"], qacc_warmstart=hs["qacc_warmstart"])
        hand_data = physics.kinematics(model, self._data0.replace(qpos=hs.get("hand_qpos", hs["qpos"])))
        init_tcp = Sim(self.mj_model, hand_data).tcp_center
        data = physics.kinematics(model, data)
        sim = Sim(self.mj_model, data, self._pad_forces(jnp.zeros(2)))  # reset's evaluate only names the metrics
        vectors = {"init_tcp": init_tcp, **self.task.init_vectors(rand_vec, sim)}
        frame = self._frame_obs(sim, vectors)
        obs = self._full_obs(frame, frame, vectors)
        reward, task_info = self.task.evaluate(obs, jnp.zeros(4), sim, vectors)
        zero = jnp.zeros(())
        info.update(step=jnp.zeros((), jnp.int32), prev_obs=frame, rand_vec=jnp.asarray(rand_vec, jnp.float32),
                    task=vectors)
        metrics = {k: jnp.zeros(()) for k in task_info if k != "success"}
        return State(data=data, obs=obs, reward=zero, done=zero, truncation=zero, success=zero,
                     metrics=metrics, info=info)

    def _settled_hand_state(self, model: mjx.Model, body_pos: jax.Array) -> dict[str, jax.Array]:
        """`scene.hand_reset_state` rerun from `mj_resetData` on this backend's physics with the episode's moved
        bodies (`Task.settle_steps`): where the bodies touch objects or the hand during MetaWorld's hand reset, the
        poses after it depend on the episode. `hand_qpos` is the state at the hand reset's end, where MetaWorld
        reads `init_tcp`; `qpos` is the state after the steps reset_model adds."""
        hs = self._hand_state
        data = self._data0.replace(qpos=jnp.asarray(self.mj_model.qpos0, jnp.float32), mocap_pos=hs["mocap_pos"],
                                   mocap_quat=hs["mocap_quat"], ctrl=hs["ctrl"])
        data, _ = self._settle[0](model, data, body_pos)
        hand_qpos = data.qpos
        for advance in self._settle[1:]:
            data, _ = advance(model, data, body_pos)
        return {**hs, "qpos": data.qpos, "qvel": data.qvel, "qacc_warmstart": data.qacc_warmstart,
                "hand_qpos": hand_qpos}

    def step(self, state: State, action: jax.Array) -> State:
        """One env step (= `frame_skip` physics steps) under `action` [4] in [-1, 1]."""
        if action.shape != (self.action_size,):
            raise ValueError(f"{self.task.name}: action must have shape ({self.action_size},), got {action.shape}; "
                             "batch with jax.vmap or envs.wrappers.BatchedEnv")
        a = jnp.clip(action, -1.0, 1.0)
        data = state.data
        mocap = jnp.clip(data.mocap_pos[0] + a[:3] * self.config.action_scale, self._mocap_low, self._mocap_high)
        data = data.replace(mocap_pos=data.mocap_pos.at[0].set(mocap),
                            mocap_quat=jnp.broadcast_to(MOCAP_QUAT, data.mocap_quat.shape),
                            ctrl=jnp.stack([action[3], -action[3]]))
        model = self.model_for(state.info)
        data, pad_force = self._advance(model, data, state.info["body_pos"])
        data = physics.kinematics(model, data)
        sim = Sim(self.mj_model, data, self._pad_forces(pad_force))
        vectors = state.info["task"]
        frame = self._frame_obs(sim, vectors)
        obs = self._full_obs(frame, state.info["prev_obs"], vectors)
        reward, task_info = self.task.evaluate(obs, action, sim, vectors)
        step = state.info["step"] + 1
        truncation = (step >= self.config.episode_length).astype(jnp.float32)
        info = {**state.info, "step": step, "prev_obs": frame}
        metrics = {k: jnp.asarray(v, jnp.float32) for k, v in task_info.items() if k != "success"}
        return state.replace(data=data, obs=obs, reward=jnp.asarray(reward, jnp.float32), done=truncation,
                             truncation=truncation, success=task_info["success"], metrics=metrics, info=info)

    def sim_state(self, state: State) -> dict[str, jax.Array]:
        """What the visual model needs to draw `state` (jit-safe; leading batch/time axes kept):
        qpos, qvel, mocap_pos, mocap_quat and the reset-time body/site positions. See `robocot_jax.render`."""
        return {"qpos": state.data.qpos, "qvel": state.data.qvel, "mocap_pos": state.data.mocap_pos,
                "mocap_quat": state.data.mocap_quat, "body_pos": state.info["body_pos"],
                "site_pos": state.info["site_pos"]}

    def renderer(self, backend: str = "renderer", camera: str = "corner2", size: tuple[int, int] = (84, 84),
                 options: RenderOptions = RenderOptions(), **kwargs):
        """A `robocot_jax.render` backend drawing this env's `sim_state`s from MetaWorld's visual scene."""
        return renderer_for_env(self, backend, camera, size, options, **kwargs)
