"""Scene compiler: a MetaWorld XML (from the installed package) -> MJX-friendly physics MjModel + visual MjModel.

MJX cannot collide MetaWorld's meshes (6,693-vertex gripper, cylinder-box pairs, mesh margins) and is slow
with 50 solver iterations and 100-200 candidate contact pairs. So, with `mujoco.MjSpec`, the physics model:
  1. copies every body's compiled mass/inertia/ipos/iquat into the spec (`inertiafromgeom` off), so dropping
     geoms cannot change the dynamics;
  2. deletes every geom that does not collide in the scene's data file (all meshes become visual-only and
     then disappear from the physics model altogether), keeping only the chosen primitive colliders;
  3. assigns collision bits by role (gripper / object / obstacle / support) so MJX builds few pairs;
  4. converts chosen cylinders to boxes or capsules and cuts solver iterations;
  5. grows chosen boxes by `inflate` with an equal gap: MJX's box-box test reports only penetration
     (it ignores margins), so a box the 1 mm-margin fingers rest on gets the margin as a shell instead
     (`margin_shells=False` skips this for C MuJoCo, the `native` backend, which honours margins itself).
The per-scene choices are data in `assets/scenes/<scene>.json`; the gripper's colliders, shared by every
scene, are in `assets/scenes/sawyer_gripper.json`. The visual model is MetaWorld's own, untouched.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from robocot_jax.utils.atomic import atomic_path
from robocot_jax.utils.jax_setup import cache_dir

SCENES_DIR = Path(__file__).resolve().parents[2] / "assets" / "scenes"
GRIPPER_FILE = "sawyer_gripper.json"
COMPILER_VERSION = 2  # bump when the compile steps change, to invalidate disk caches
HAND_RESET_STEPS = 50  # SawyerXYZEnv._reset_hand's env steps of the mocap to hand_init_pos

# Collision bits by role: geoms a, b collide iff (a.contype & b.conaffinity) or (b.contype & a.conaffinity).
ROLE_BITS = {
    "gripper": (1, 0),  # hits objects and obstacles, never itself
    "object": (2, 1),  # moves; hit by the gripper, rests on supports
    "obstacle": (0, 3),  # static; blocks gripper and objects (table top, walls the hand can reach)
    "support": (0, 2),  # static; blocks objects only
    "barrier": (0, 1),  # static; blocks the gripper only (e.g. a drawer's case, whose drawer its joint range stops)
    # Finger pads carry one more bit (4) so a box can collide with the pads only: MJX's box-box pairs are its
    # costliest, and a pad-only box saves the claw pairs (drawer parity unchanged: results/env_parity_cpu_2026-12).
    "gripper_pad": (5, 0),  # a finger pad: hits all the gripper hits, and the *_pads geoms
    "object_pads": (2, 4),  # an object part only the pads touch; rests on supports
    "barrier_pads": (0, 4),  # a static part that blocks the pads only
}
CYLINDER_AS = ("box", "capsule")
_GEOM_TYPES = {
    "plane": mujoco.mjtGeom.mjGEOM_PLANE,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


@dataclasses.dataclass(frozen=True)
class SceneConfig:
    """One scene's collision/solver choices, loaded from `assets/scenes/<name>.json`."""

    name: str
    xml: str  # path inside metaworld's assets, e.g. "sawyer_xyz/sawyer_drawer.xml"
    colliders: dict[str, tuple[dict[str, Any], ...]]  # role -> geom selectors
    iterations: int = 4
    ls_iterations: int = 8
    source_text: str = ""  # raw JSON (gripper + scene) for cache keys
    metaworld_colliders: bool = False  # C MuJoCo backends step MetaWorld's own model (`physics_model`)

    @classmethod
    def load(cls, name: str) -> "SceneConfig":
        path = SCENES_DIR / f"{name}.json"
        if not path.exists():
            known = sorted(p.stem for p in SCENES_DIR.glob("*.json") if p.name != GRIPPER_FILE)
            raise ValueError(f"unknown scene {name!r}; scene files in {SCENES_DIR}: {known}")
        text = path.read_text()
        raw = json.loads(text)
        gripper_text = (SCENES_DIR / GRIPPER_FILE).read_text()
        gripper = {role: sels for role, sels in json.loads(gripper_text).items() if role != "comment"}
        colliders: dict[str, tuple] = {}
        for source, roles in ((GRIPPER_FILE, gripper), (f"{name}.json", raw.get("colliders", {}))):
            for role, selectors in roles.items():
                if role not in ROLE_BITS:
                    raise ValueError(f"scene {name!r} ({source}): collider role {role!r} unknown; "
                                     f"allowed {sorted(ROLE_BITS)}")
                colliders[role] = colliders.get(role, ()) + tuple(selectors)
        solver = raw.get("solver", {})
        if set(solver) - {"iterations", "ls_iterations"}:
            raise ValueError(f"scene {name!r}: unknown solver keys {sorted(solver)}; allowed iterations, ls_iterations")
        unknown = set(raw) - {"xml", "colliders", "solver", "comment", "metaworld_colliders"}
        if unknown:
            raise ValueError(f"scene {name!r}: unknown keys {sorted(unknown)}; allowed xml, colliders, solver, "
                             "comment, metaworld_colliders")
        if not isinstance(raw.get("metaworld_colliders", False), bool):
            raise ValueError(f"scene {name!r}: metaworld_colliders must be true or false, got "
                             f"{raw['metaworld_colliders']!r}")
        return cls(name=name, xml=raw["xml"], colliders=colliders,
                   iterations=int(solver.get("iterations", 4)), ls_iterations=int(solver.get("ls_iterations", 8)),
                   source_text=gripper_text + text, metaworld_colliders=raw.get("metaworld_colliders", False))


def metaworld_xml_path(xml: str) -> str:
    """Absolute path of a scene XML inside the installed metaworld package."""
    from metaworld.asset_path_utils import full_V3_path_for

    path = full_V3_path_for(xml)
    if not Path(path).exists():
        raise ValueError(f"metaworld has no scene {xml!r} (looked at {path})")
    return path


def fix_mocap_weld(model: mujoco.MjModel) -> None:
    """MetaWorld's `reset_mocap_welds`: weld anchor/relpose zeroed, quat (-1,0,0,0), torquescale 5."""
    for i in range(model.neq):
        if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
            model.eq_data[i] = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 5.0])


def _matches(selector: dict[str, Any], gid: int, name: str, body: str, gtype: int) -> bool:
    if "index" in selector and selector["index"] != gid:
        return False
    if "name" in selector and selector["name"] != name:
        return False
    if "body" in selector and selector["body"] != body:
        return False
    if "type" in selector and _GEOM_TYPES[selector["type"]] != gtype:
        return False
    return True


def _check_selector(scene: str, sel: dict[str, Any]) -> None:
    allowed = {"name", "body", "index", "type", "as", "inflate"}
    if not sel or set(sel) - allowed or not ({"name", "body", "index"} & set(sel)):
        raise ValueError(f"scene {scene!r}: bad collider selector {sel}; use keys from {sorted(allowed)} "
                         "with at least 'name', 'body' or 'index'")
    if sel.get("type", "box") not in _GEOM_TYPES or sel.get("as", "box") not in CYLINDER_AS:
        raise ValueError(f"scene {scene!r}: selector {sel}: type must be one of {sorted(_GEOM_TYPES)}, "
                         f"'as' one of {CYLINDER_AS}")
    if not 0 <= sel.get("inflate", 0) <= 0.01:
        raise ValueError(f"scene {scene!r}: selector {sel}: inflate must be in [0, 0.01] m")


def build_physics_model(config: SceneConfig, drop_visual: bool = True, margin_shells: bool = True) -> mujoco.MjModel:
    """Compile the stripped MJX physics model for `config` (see the module docstring).

    `margin_shells=False` leaves `inflate` boxes at MetaWorld's size: for C MuJoCo (the `native` backend),
    which applies the fingers' margin itself, so the square shell would only move contacts off the box edges.

    `drop_visual=False` keeps the unselected geoms (and meshes) with collisions off instead of deleting
    them: the same contacts, but MetaWorld's geom names still resolve, so MetaWorld's own env can run
    natively on this model (a fast check of collider choices without an MJX compile).
    """
    xml_path = metaworld_xml_path(config.xml)
    original = mujoco.MjModel.from_xml_path(xml_path)
    spec = mujoco.MjSpec.from_file(xml_path)
    if len(spec.bodies) != original.nbody or len(spec.geoms) != original.ngeom:
        raise RuntimeError(f"{xml_path}: spec and compiled model disagree on body/geom counts")
    for i, body in enumerate(spec.bodies):
        if i == 0:
            continue
        body.explicitinertial = True
        body.mass = float(original.body_mass[i])
        body.ipos = original.body_ipos[i].copy()
        body.iquat = original.body_iquat[i].copy()
        body.inertia = original.body_inertia[i].copy()
        body.fullinertia = np.full(6, np.nan)
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE

    selectors = [(role, sel) for role, sels in config.colliders.items() for sel in sels]
    for _, sel in selectors:
        _check_selector(config.name, sel)
    used = [False] * len(selectors)
    doomed = []
    for gid, geom in enumerate(spec.geoms):
        body = original.body(original.geom_bodyid[gid]).name
        gtype = int(original.geom_type[gid])
        collides = bool(original.geom_contype[gid] or original.geom_conaffinity[gid])
        hit = next((k for k, (_, sel) in enumerate(selectors)  # a name or index may pick a visual-only geom
                    if (collides or {"name", "index"} & set(sel)) and _matches(sel, gid, geom.name, body, gtype)),
                   None)
        mesh_as_box = hit is not None and gtype == mujoco.mjtGeom.mjGEOM_MESH and selectors[hit][1].get("as") == "box"
        if hit is None or (gtype == mujoco.mjtGeom.mjGEOM_MESH and not mesh_as_box):
            doomed.append(geom)
            continue
        used[hit] = True
        role, sel = selectors[hit]
        geom.contype, geom.conaffinity = ROLE_BITS[role]
        if mesh_as_box:  # a mesh selected with "as": "box" becomes its bounding box (in the mesh's frame)
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, original.geom_quat[gid])
            geom.type, geom.meshname, geom.size = mujoco.mjtGeom.mjGEOM_BOX, "", original.geom_aabb[gid][3:].copy()
            geom.pos = original.geom_pos[gid] + rot.reshape(3, 3) @ original.geom_aabb[gid][:3]
            geom.quat = original.geom_quat[gid].copy()
        if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
            radius, half = original.geom_size[gid][:2]
            if sel.get("as", "box") == "box":
                geom.type, geom.size = mujoco.mjtGeom.mjGEOM_BOX, np.array([radius, radius, half])
            else:  # a capsule keeps the axis length: shorten its cylinder part by the radius
                geom.type, geom.size = mujoco.mjtGeom.mjGEOM_CAPSULE, np.array([radius, max(half - radius, 1e-4), 0])
        if sel.get("inflate"):  # MJX's box_box ignores margins: the fingers' margin as a shell (not for C MuJoCo)
            if geom.type != mujoco.mjtGeom.mjGEOM_BOX:
                raise ValueError(f"scene {config.name!r}: selector {sel}: inflate applies to boxes only")
            if margin_shells:
                geom.size = np.asarray(geom.size) + sel["inflate"]
                geom.gap = geom.gap + sel["inflate"]
    unused = [sel for (_, sel), u in zip(selectors, used) if not u]
    if unused:
        raise ValueError(f"scene {config.name!r}: selectors matched no colliding geom: {unused}")
    for geom in doomed:
        if drop_visual:
            spec.delete(geom)
        else:
            geom.contype = geom.conaffinity = 0
    for mesh in list(spec.meshes) if drop_visual else []:
        spec.delete(mesh)
    spec.option.iterations = config.iterations
    spec.option.ls_iterations = config.ls_iterations
    model = spec.compile()
    for field in ("body_mass", "body_inertia", "body_ipos"):
        if not np.allclose(getattr(model, field), getattr(original, field), atol=1e-9):
            raise RuntimeError(f"scene {config.name!r}: {field} changed while stripping geoms")
    fix_mocap_weld(model)
    return model


def _cache_key(config: SceneConfig) -> str:
    import metaworld

    blob = "|".join([config.source_text, config.xml, mujoco.__version__,
                     getattr(metaworld, "__version__", "?"), str(COMPILER_VERSION)])
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=None)
def physics_model(scene: str, use_disk_cache: bool = True, margin_shells: bool = True,
                  metaworld_colliders: bool = False) -> mujoco.MjModel:
    """The physics MjModel for `scene`, cached in memory and (as .mjb) under `cache_dir()/scenes`.

    `metaworld_colliders=True` (backends that collide anything: C MuJoCo, MJX-Warp) returns MetaWorld's own model
    (its collision geoms, meshes as convex hulls, and its solver) for scenes whose file sets `"metaworld_colliders":
    true`: where no primitive stand-in reproduces MetaWorld's contacts (e.g. the hand mesh pushing the thermos).
    """
    config = SceneConfig.load(scene)
    if metaworld_colliders and config.metaworld_colliders:
        model = mujoco.MjModel.from_xml_path(metaworld_xml_path(config.xml))
        fix_mocap_weld(model)
        return model
    shells = "" if margin_shells else "-noshells"
    path = cache_dir() / "scenes" / f"{scene}-{_cache_key(config)}{shells}.mjb"
    if use_disk_cache and path.exists():
        return mujoco.MjModel.from_binary_path(str(path))
    model = build_physics_model(config, margin_shells=margin_shells)
    if use_disk_cache:
        with atomic_path(path) as tmp:
            mujoco.mj_saveModel(model, str(tmp), None)
    return model


@functools.lru_cache(maxsize=None)
def visual_model(scene: str) -> mujoco.MjModel:
    """MetaWorld's full model for `scene` (meshes, textures, cameras) with its mocap weld fix applied."""
    model = mujoco.MjModel.from_xml_path(metaworld_xml_path(SceneConfig.load(scene).xml))
    fix_mocap_weld(model)
    return model


@functools.lru_cache(maxsize=None)
def hand_reset_state(scene: str, hand_init_pos: tuple[float, float, float], frame_skip: int = 5,
                     steps: int = HAND_RESET_STEPS) -> dict[str, np.ndarray]:
    """The state MetaWorld's `reset()` leaves: `mj_resetData` then `_reset_hand` (50 mocap steps, fingers open).

    Run once with native MuJoCo on MetaWorld's own model, so our reset starts from MetaWorld's exact hand
    state. Valid while the episode's moved bodies touch neither the hand nor an object during those steps; tasks
    whose bodies do rerun them per episode (`Task.settle_steps`, e.g. door-unlock's lever and handle-pull's
    handle, which push the hand for some reset vectors).
    """
    model = visual_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    target = np.asarray(hand_init_pos, dtype=np.float32)  # MetaWorld's init_config stores it as float32
    for _ in range(steps):
        data.mocap_pos[0] = target
        data.mocap_quat[0] = (1.0, 0.0, 1.0, 0.0)
        data.ctrl[:] = (-1.0, 1.0)
        mujoco.mj_step(model, data, nstep=frame_skip)
    return {k: getattr(data, k).copy() for k in ("qpos", "qvel", "mocap_pos", "mocap_quat", "ctrl",
                                                  "qacc_warmstart")}
