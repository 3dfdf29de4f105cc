"""What every render backend takes and checks: batched simulator states, render options, camera/size checks.

A backend renders the *visual* MjModel (MetaWorld's full scene) from the four arrays that fix what is seen:
`qpos`, `qvel`, `mocap_pos`, `mocap_quat` (the physics model may be a stripped copy with the same joints).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import mujoco
import numpy as np


class SimStates(NamedTuple):
    """A batch of simulator states, leading axis N (numpy or jax arrays; a NamedTuple is a jax pytree)."""

    qpos: Any  # [N, nq]
    qvel: Any  # [N, nv]
    mocap_pos: Any  # [N, nmocap, 3]
    mocap_quat: Any  # [N, nmocap, 4]

    @classmethod
    def from_data(cls, data: Any) -> "SimStates":
        """Take the four fields from a batched mjx.Data (or anything with those attributes)."""
        return cls(data.qpos, data.qvel, data.mocap_pos, data.mocap_quat)

    @property
    def batch(self) -> int:
        return int(self.qpos.shape[0])


@dataclasses.dataclass(frozen=True)
class RenderOptions:
    """Fidelity/speed knobs shared by the backends.

    shadows/reflections: MuJoCo's MjvScene flags (MetaWorld renders with both on; turning them off made
    `mujoco.Renderer` ~4x faster on the H200). The warp backend honours `shadows` and has no reflections.
    workers: processes of the multiprocess backend (0: one per CPU core, capped by the batch).
    textures: warp backend only (needs warp-lang >= 1.12; 1.11 renders untextured).
    """

    shadows: bool = True
    reflections: bool = True
    workers: int = 0
    textures: bool = True

    def __post_init__(self):
        if not isinstance(self.workers, int) or self.workers < 0:
            raise ValueError(f"RenderOptions.workers must be an int >= 0 (0 = one per core); got {self.workers!r}")


def camera_id(model: mujoco.MjModel, camera: str) -> int:
    """The id of the named camera, or a ValueError listing the model's cameras."""
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) if isinstance(camera, str) else -1
    if cam < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        raise ValueError(f"camera {camera!r} is not in the model; choose one of {names}")
    return cam


def check_size(model: mujoco.MjModel, size: tuple[int, int]) -> tuple[int, int]:
    """(height, width) as ints, within MuJoCo's offscreen buffer, else a ValueError naming the limit."""
    if len(size) != 2 or not all(isinstance(s, (int, np.integer)) and s > 0 for s in size):
        raise ValueError(f"size must be (height, width) with positive ints; got {size!r}")
    height, width = int(size[0]), int(size[1])
    max_h, max_w = model.vis.global_.offheight, model.vis.global_.offwidth
    if height > max_h or width > max_w:
        raise ValueError(f"size {(height, width)} exceeds the model's offscreen buffer (height<={max_h}, width<={max_w})")
    return height, width


def check_states(model: mujoco.MjModel, states: SimStates) -> SimStates:
    """Raise a ValueError naming the field whose shape does not match `model`; returns `states`."""
    n = states.qpos.shape[0] if getattr(states.qpos, "ndim", 0) == 2 else None
    expected = {
        "qpos": (n, model.nq),
        "qvel": (n, model.nv),
        "mocap_pos": (n, model.nmocap, 3),
        "mocap_quat": (n, model.nmocap, 4),
    }
    for name, shape in expected.items():
        got = tuple(getattr(states, name).shape)
        if n is None or got != shape:
            raise ValueError(f"SimStates.{name} must have shape [N, ...] = {('N',) + shape[1:]} for this model; got {got}")
    return states


def set_state(model: mujoco.MjModel, data: mujoco.MjData, states: SimStates, i: int) -> None:
    """Write state `i` into `data` and compute what rendering reads (poses, cameras, lights)."""
    data.qpos[:] = states.qpos[i]
    data.qvel[:] = states.qvel[i]
    data.mocap_pos[:] = states.mocap_pos[i]
    data.mocap_quat[:] = states.mocap_quat[i]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_camlight(model, data)
