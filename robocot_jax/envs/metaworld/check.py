"""Parity check CLI: our MJX env vs MetaWorld, per task.

    python -m robocot_jax.envs.metaworld.check --tasks paper10 --episodes 20 --json
    python -m robocot_jax.envs.metaworld.check --tasks drawer-open-v3,button-press-topdown-v3 --episodes 5 --render
    python -m robocot_jax.envs.metaworld.check --tasks paper10 --physics native   # the same scenes stepped by C MuJoCo
    python -m robocot_jax.envs.metaworld.check --tasks mt10 --physics native     # a MetaWorld set: mt10, mt50, paper10
    python -m robocot_jax.envs.metaworld.check --tasks button-press-v3 --physics warp --colliders primitives

Per task: MetaWorld's scripted expert success in our env and in MetaWorld's (same random vectors,
`--steps` limit), max reset-observation error, max hand distance under 50 shared random actions, and
(with --render) the mean pixel difference of a reset frame. Tasks not registered yet, or not run by the chosen
physics backend (`tasks.UNSUPPORTED_BACKENDS`), are reported as such; a task whose check raises gets a row with the error
and the others still run. Exit code 1 if a checked task misses a threshold or errs (expert >= 0.9, or >= MetaWorld's own expert - 0.05 where that is lower; obs <= 1e-3; hand <= 5 mm;
pixels < 2); 2 for a name that is no MetaWorld v3 task or set, or a backend or `--colliders` value not allowed.
`--colliders primitives` steps the scene file's primitive stand-ins on any backend (the `jax` models), e.g. to
tell a backend's contact handling from MetaWorld's geometry; `auto` is what the env uses by default.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from robocot_jax import envs
from robocot_jax.envs import tasks
from robocot_jax.envs.metaworld import parity, reference
from robocot_jax.envs.physics import keeps_metaworld_colliders
from robocot_jax.utils.errors import first_line
from robocot_jax.utils.jax_setup import enable_compilation_cache, setup_rendering

THRESHOLDS = {"expert": 0.9, "expert_below_metaworld": 0.05, "reset_obs": 1e-3, "hand_mm": 5.0, "pixels": 2.0}


def expert_passes(ours: float, metaworld: float) -> bool:
    """Our expert success is >= 0.9, or within 0.05 of MetaWorld's own where that is below 0.95 (dial-turn: 0)."""
    return ours >= min(THRESHOLDS["expert"], metaworld - THRESHOLDS["expert_below_metaworld"])


def check_task(name: str, episodes: int, steps: int, seed: int, render: bool, physics: str = "jax",
               colliders: str = "auto") -> dict:
    """All parity numbers for one registered task (see the module docstring)."""
    started = time.time()
    env = envs.make(name, backend=physics, colliders=colliders)
    ref = reference.reference_env(name)
    vecs = reference.rand_vecs(ref, episodes, seed)
    row = {"task": name, "physics": physics, "colliders": colliders, "episodes": episodes}
    row["reset_obs_error"] = parity.reset_obs_error(env, ref, vecs)
    row.update({f"expert_{k}": v for k, v in parity.expert_success(env, ref, vecs, steps).items()})
    row["hand_error_mm"] = 1000 * parity.hand_tracking_error(env, ref, vecs, steps=50, seed=seed)
    if render:
        row["render_mean_abs_diff"] = parity.render_error(env, vecs[0])["mean_abs_diff"]
    row["passed"] = bool(expert_passes(row["expert_ours"], row["expert_metaworld"])
                         and row["reset_obs_error"] <= THRESHOLDS["reset_obs"]
                         and row["hand_error_mm"] <= THRESHOLDS["hand_mm"]
                         and row.get("render_mean_abs_diff", 0.0) < THRESHOLDS["pixels"])
    row["seconds"] = round(time.time() - started, 1)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m robocot_jax.envs.metaworld.check", description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", default="paper10",
                        help="a set (mt10, mt50, paper10), all (registered), or comma-separated MetaWorld names")
    parser.add_argument("--episodes", type=int, default=20,
                        help="expert episodes per task, each on its own reset vector shared by both envs")
    parser.add_argument("--steps", type=int, default=500, help="expert step limit (MetaWorld's max_path_length)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the reset vectors and of the 50 shared random actions")
    parser.add_argument("--render", action="store_true", help="also compare a rendered reset frame")
    parser.add_argument("--json", action="store_true", help="print one JSON object per task and a summary")
    parser.add_argument("--physics", default="jax", help="env physics backend: jax, native, warp (envs.physics)")
    parser.add_argument("--colliders", default="auto",
                        help="auto: the backend's own (MetaWorld's geoms on native and warp where the scene lists them, "
                             "primitives on jax); metaworld; primitives (the scene file's stand-ins)")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.steps < 1:
        parser.error(f"--episodes and --steps must be >= 1, got {args.episodes}, {args.steps}")

    try:
        keeps_metaworld_colliders(args.physics, args.colliders)  # checks both
        names = tasks.resolve_tasks(args.tasks)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    setup_rendering()
    enable_compilation_cache()
    rows = []
    for name in names:
        if name not in tasks.TASKS:
            row = {"task": name, "status": "not registered", "passed": None,
                   "note": f"not in robocot_jax.envs.tasks.TASKS (registered: {sorted(tasks.TASKS)})"}
        elif args.physics not in tasks.backends(name):
            row = {"task": name, "status": f"not run on {args.physics}", "passed": None,
                   "note": tasks.UNSUPPORTED_BACKENDS[name][args.physics]}
        else:
            try:
                row = check_task(name, args.episodes, args.steps, args.seed, args.render, args.physics,
                                 args.colliders)
            except Exception as err:  # one task's fault (a backend's compile, a scene) must not end the sweep
                row = {"task": name, "physics": args.physics, "status": "error", "passed": False,
                       "error": first_line(err, limit=500)}
        rows.append(row)
        if args.json:
            print(json.dumps(row), flush=True)
        elif "status" in row:
            print(f"{name:26s} {row['status']}" + (f": {row['error']}" if "error" in row else ""), flush=True)
        else:
            print(f"{name:26s} expert ours {row['expert_ours']:.2f}  metaworld {row['expert_metaworld']:.2f}  "
                  f"reset obs err {row['reset_obs_error']:.1e}  hand err {row['hand_error_mm']:.2f} mm  "
                  + (f"pixels {row['render_mean_abs_diff']:.2f}  " if "render_mean_abs_diff" in row else "")
                  + f"{'PASS' if row['passed'] else 'FAIL'} ({row['seconds']} s)", flush=True)
    checked = [r for r in rows if r["passed"] is not None]
    summary = {"summary": True, "checked": len(checked), "passed": sum(r["passed"] for r in checked),
               "not_registered": [r["task"] for r in rows if r.get("status") == "not registered"],
               "errors": [r["task"] for r in rows if r.get("status") == "error"],
               "not_run": [r["task"] for r in rows if r["passed"] is None and r.get("status") != "not registered"]}
    print(json.dumps(summary) if args.json else f"passed {summary['passed']}/{summary['checked']} checked tasks; "
          f"not registered: {summary['not_registered']}; not run on {args.physics}: {summary['not_run']}")
    return 0 if all(r["passed"] for r in checked) else 1


if __name__ == "__main__":
    sys.exit(main())
