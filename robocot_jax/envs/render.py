"""Render bridge: MJX env states -> RGB frames from MetaWorld's cameras with `mujoco.Renderer`.

For each env: copy qpos/qvel/mocap and the reset-time body/site positions into the full visual model
(MetaWorld's own), `mj_forward`, render. Frames come out like MetaWorld's `render()` (upright, uint8).
Batched over envs (any leading axes: [N] or a trajectory [N, T]) with a thread pool, one
(model copy, MjData, Renderer) per thread since body positions differ per env.
"""

from __future__ import annotations

import concurrent.futures
import copy
import functools
import os
import threading
from typing import Any

import numpy as np

from robocot_jax.utils.jax_setup import setup_rendering

SIM_KEYS = ("qpos", "qvel", "mocap_pos", "mocap_quat", "body_pos", "site_pos")


class BatchRenderer:
    """Reusable renderer for one env's visual model at one size/camera."""

    def __init__(self, env: Any, size: tuple[int, int] = (480, 480), camera: str = "corner2",
                 threads: int | None = None):
        setup_rendering()
        import mujoco

        self.model = env.visual_model
        cameras = [self.model.camera(i).name for i in range(self.model.ncam)]
        if camera not in cameras:
            raise ValueError(f"camera {camera!r} not in {env.task.name}'s scene; available: {cameras}")
        height, width = int(size[0]), int(size[1])
        if height < 1 or width < 1:
            raise ValueError(f"size must be positive (H, W), got {size}")
        if width > self.model.vis.global_.offwidth or height > self.model.vis.global_.offheight:
            raise ValueError(f"size {size} exceeds the scene's offscreen buffer "
                             f"({self.model.vis.global_.offheight}, {self.model.vis.global_.offwidth})")
        self.size, self.camera = (height, width), camera
        self._body_ids = np.array([self.model.body(n).id for n in env.task.moved_bodies], dtype=np.int64)
        self._site_ids = np.array([self.model.site(n).id for n in env.task.moved_sites], dtype=np.int64)
        self._mujoco = mujoco
        self._local = threading.local()
        self._all: list[Any] = []
        self._pool = concurrent.futures.ThreadPoolExecutor(threads or min(8, os.cpu_count() or 1))

    def _worker(self):
        if not hasattr(self._local, "ctx"):
            model = copy.copy(self.model)
            data = self._mujoco.MjData(model)
            renderer = self._mujoco.Renderer(model, height=self.size[0], width=self.size[1])
            self._local.ctx = (model, data, renderer)
            self._all.append(renderer)
        return self._local.ctx

    def _render_one(self, sim: dict[str, np.ndarray], out: np.ndarray, index: int) -> None:
        model, data, renderer = self._worker()
        if len(self._body_ids):
            model.body_pos[self._body_ids] = sim["body_pos"][index]
        if len(self._site_ids):
            model.site_pos[self._site_ids] = sim["site_pos"][index]
        data.qpos[:], data.qvel[:] = sim["qpos"][index], sim["qvel"][index]
        data.mocap_pos[:], data.mocap_quat[:] = sim["mocap_pos"][index], sim["mocap_quat"][index]
        self._mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera=self.camera)
        out[index] = renderer.render()

    def render(self, sim_state: dict[str, np.ndarray]) -> np.ndarray:
        """Frames uint8 [*lead, H, W, 3] for `sim_state` arrays with leading axes `lead` (e.g. [N] or [N, T])."""
        missing = [k for k in SIM_KEYS if k not in sim_state]
        if missing:
            raise ValueError(f"sim_state lacks {missing}; pass env.sim_state(state) or a dict with {SIM_KEYS}")
        lead = np.shape(sim_state["qpos"])[:-1]
        count = int(np.prod(lead))  # explicit: a scene with no moved sites has 0-size arrays, where -1 fails
        flat = {k: np.asarray(sim_state[k]).reshape((count,) + np.shape(sim_state[k])[len(lead):]) for k in SIM_KEYS}
        out = np.empty((count, *self.size, 3), dtype=np.uint8)
        list(self._pool.map(lambda i: self._render_one(flat, out, i), range(count)))
        return out.reshape(lead + (*self.size, 3))

    def close(self) -> None:
        self._pool.shutdown(wait=True)
        for renderer in self._all:
            renderer.close()
        self._all.clear()


@functools.lru_cache(maxsize=8)
def _renderer(env: Any, size: tuple[int, int], camera: str) -> BatchRenderer:
    return BatchRenderer(env, size, camera)


FAST_BACKENDS = ("multiprocess", "warp", "raycast")  # robocot_jax.envs.render_backends


@functools.lru_cache(maxsize=8)
def _fast_renderer(env: Any, size: tuple[int, int], camera: str, backend: str, count: int):
    from robocot_jax.envs.render_backends import renderer_for_env

    return renderer_for_env(env, backend, camera, size, capacity=count)


def render(env: Any, states_or_arrays: Any, camera: str = "corner2", size: tuple[int, int] = (480, 480),
           backend: str = "threads") -> np.ndarray:
    """Frames uint8 [*lead, H, W, 3] for env `State`s (batched or stacked over time) or `env.sim_state` dicts.

    backend: "threads" (this module's thread pool) or one of FAST_BACKENDS from `render_backends`.
    """
    sim = states_or_arrays if isinstance(states_or_arrays, dict) else env.sim_state(states_or_arrays)
    size = (int(size[0]), int(size[1]))
    if backend in FAST_BACKENDS:
        count = int(np.prod(np.shape(sim["qpos"])[:-1]))
        return _fast_renderer(env, size, camera, backend, count).render(sim)
    if backend != "threads":
        raise ValueError(f"render backend {backend!r} is not supported; choose 'threads' or one of {FAST_BACKENDS}")
    return _renderer(env, size, camera).render(sim)
