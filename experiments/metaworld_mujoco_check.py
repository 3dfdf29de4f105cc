"""Does MetaWorld (as installed) work under the installed mujoco?  For every v3 task, through MetaWorld's own API
only (`metaworld.MT1`, its scripted expert, its renderer; nothing of robocot_jax, so no mujoco-mjx is needed):
build the env, set its first training task, roll out the expert for `--steps` env steps, render the last frame.

    python experiments/metaworld_mujoco_check.py [--tasks a,b] [--steps 500] [--size 64] [--out FILE]

Prints one JSON object: the mujoco version, per task {built, success, first_success_step, frame_mean, error}.
`experiments/metaworld_mujoco_versions.sh` runs it under several mujoco releases.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback

import numpy as np


def check_task(name: str, steps: int, size: int, camera: str) -> dict:
    """One task's row; an exception anywhere is recorded with the stage it happened in."""
    import metaworld
    from metaworld.policies import ENV_POLICY_MAP

    row = {"built": False, "success": False, "first_success_step": None, "frame_mean": None, "error": None}
    stage = "build"
    try:
        benchmark = metaworld.MT1(name, seed=0)
        env = benchmark.train_classes[name](render_mode="rgb_array", camera_name=camera, width=size, height=size)
        env.set_task(benchmark.train_tasks[0])
        row["built"] = True
        stage = "reset"
        obs, _ = env.reset(seed=0)
        policy = ENV_POLICY_MAP[name]()
        stage = "step"
        for t in range(steps):
            obs, _, terminated, truncated, info = env.step(np.clip(policy.get_action(obs), -1.0, 1.0))
            if info["success"] > 0 and row["first_success_step"] is None:
                row["success"], row["first_success_step"] = True, t + 1
            if terminated or truncated:
                break
        stage = "render"
        row["frame_mean"] = round(float(np.asarray(env.render()).mean()), 2)
        env.close()
    except Exception as err:  # noqa: BLE001 - the point is to record what breaks, task by task
        row["error"] = f"{stage}: {type(err).__name__}: {err}"
        traceback.print_exc(file=sys.stderr)
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", default="", help="comma list of v3 task names (default: all of metaworld's)")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--camera", default="corner2")
    p.add_argument("--out", default="")
    args = p.parse_args(argv)
    import metaworld
    import mujoco

    known = sorted(metaworld.ALL_V3_ENVIRONMENTS)
    tasks = [t for t in args.tasks.split(",") if t] or known
    unknown = sorted(set(tasks) - set(known))
    if unknown:
        p.error(f"unknown tasks {unknown}; known: {', '.join(known)}")
    rows = {task: check_task(task, args.steps, args.size, args.camera) for task in tasks}
    report = {"mujoco": mujoco.__version__, "metaworld": getattr(metaworld, "__version__", "?"),
              "steps": args.steps, "built": sum(r["built"] for r in rows.values()),
              "success": sum(r["success"] for r in rows.values()), "tasks": rows}
    text = json.dumps(report, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    print(json.dumps({k: report[k] for k in ("mujoco", "built", "success")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
