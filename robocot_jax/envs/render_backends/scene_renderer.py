"""The reference backend ("renderer"): one `mujoco.Renderer` in this process, one frame after another.

Its frames equal MetaWorld's own `env.render()` for the same state and camera (checked in the tests), so
every faster backend is measured against it. The multiprocess backend runs this same class in each worker.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robocot_jax.envs.render_backends.base import (
    RenderOptions,
    SimStates,
    camera_id,
    check_size,
    check_states,
    set_state,
)


class SceneRenderer:
    """Renders batches of states of a visual MjModel from one named camera with `mujoco.Renderer`."""

    def __init__(self, model: mujoco.MjModel, camera: str = "corner2", size: tuple[int, int] = (84, 84),
                 options: RenderOptions = RenderOptions()):
        self.model = model
        self.camera = camera
        self.height, self.width = check_size(model, size)
        self._camera_id = camera_id(model, camera)
        self.options = options
        self._data = mujoco.MjData(model)
        self._renderer = mujoco.Renderer(model, self.height, self.width)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(options.shadows)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(options.reflections)

    def render_one(self, states: SimStates, i: int, out: np.ndarray | None = None) -> np.ndarray:
        """Frame of state `i` as uint8 [H, W, 3] (written into `out` when given)."""
        set_state(self.model, self._data, states, i)
        self._renderer.update_scene(self._data, self._camera_id)
        frame = self._renderer.render(out=out)
        return frame

    def render(self, states: SimStates) -> np.ndarray:
        """Frames of all states as uint8 [N, H, W, 3]."""
        states = check_states(self.model, SimStates(*(np.asarray(x) for x in states)))
        frames = np.empty((states.batch, self.height, self.width, 3), np.uint8)
        for i in range(states.batch):
            self.render_one(states, i, out=frames[i])
        return frames

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
