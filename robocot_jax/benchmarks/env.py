"""Env throughput: our MJX env (jit + vmap + scan) vs MetaWorld's gym env on one thread, same run.

    python -m robocot_jax.bench env --tasks drawer-open-v3 --batch 1 64 --steps 100 --json
    python -m robocot_jax.bench env --backend jax warp --batch 4096 --json     (warp: CUDA GPU + warp-lang)
    python -m robocot_jax.bench env --backend native warp --colliders primitives   (the scene files' stand-ins)

Env steps are agent steps (each = frame_skip physics steps). Ours: `--steps` steps of `vmap(env.step)`
under uniform random actions inside one `lax.scan`, timed after compilation (compile time reported
separately), best of `--repeats`. MetaWorld: `--metaworld-steps` random-action steps of its gym env.
A (task, backend, batch) whose run raises gets a row with the error, the others still run, and the exit code is 1.
"""

from __future__ import annotations

import json
import sys
import time

import jax
import numpy as np

from robocot_jax import envs
from robocot_jax.envs import physics, tasks
from robocot_jax.envs.metaworld import reference
from robocot_jax.utils.errors import first_line
from robocot_jax.utils.jax_setup import enable_compilation_cache

HEADER = (f"{'task':26s} {'backend':7s} {'batch':>6s} {'ours env steps/s':>17s} {'metaworld steps/s':>17s} "
          f"{'ratio':>8s} {'compile s':>9s}")


def add_args(parser) -> None:
    parser.add_argument("--tasks", default="drawer-open-v3",
                        help="comma-separated MetaWorld names, a set (mt10, mt50, paper10), or all (registered)")
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 64])
    parser.add_argument("--steps", type=int, default=100, help="env steps per env inside the timed scan")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--metaworld-steps", type=int, default=1000)
    parser.add_argument("--backend", nargs="+", default=["jax"], help="physics backends to time: jax, native, warp")
    parser.add_argument("--colliders", default="auto",
                        help="auto: each backend's own (MetaWorld's geoms on native and warp where the scene lists "
                             "them, primitives on jax); metaworld; primitives (the scene file's stand-ins)")
    parser.add_argument("--json", action="store_true")


def metaworld_steps_per_second(name: str, steps: int, seed: int = 0) -> float:
    """MetaWorld's own env, one thread, random actions, resets excluded from the timing."""
    env = reference.reference_env(name)
    vec = reference.rand_vecs(env, 1, seed)[0]
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps, 4)).astype(np.float32)
    reference.reset_reference(env, vec)
    elapsed, t = 0.0, 0
    while t < steps:
        chunk = min(steps - t, env.max_path_length - 1)
        start = time.perf_counter()
        for i in range(chunk):
            env.step(actions[t + i])
        elapsed += time.perf_counter() - start
        t += chunk
        reference.reset_reference(env, vec)
    return steps / elapsed


def ours_steps_per_second(name: str, batch: int, steps: int, repeats: int, backend: str = "jax",
                          colliders: str = "auto") -> dict:
    """(env steps/s, compile seconds) for `batch` envs of our MJX env on physics `backend`."""
    env = envs.make(name, backend=backend, colliders=colliders)
    step = jax.vmap(env.step)

    def rollout(state, key):
        def body(carry, k):
            actions = jax.random.uniform(k, (batch, env.action_size), minval=-1.0, maxval=1.0)
            return step(carry, actions), ()

        state, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
        return state

    print(f"bench env: compiling {name} on {backend} physics, {batch} env(s) x {steps} steps...", file=sys.stderr,
          flush=True)
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), batch))
    start = time.perf_counter()
    compiled = jax.jit(rollout).lower(state, jax.random.PRNGKey(1)).compile()
    compile_s = time.perf_counter() - start
    best = float("inf")
    for r in range(repeats):
        start = time.perf_counter()
        out = compiled(state, jax.random.PRNGKey(2 + r))
        jax.block_until_ready(out.obs)
        best = min(best, time.perf_counter() - start)
    return {"steps_per_s": batch * steps / best, "compile_s": compile_s}


def run(args) -> int:
    enable_compilation_cache()
    if min(args.batch) < 1 or args.steps < 1 or args.repeats < 1 or args.metaworld_steps < 1:
        raise ValueError(f"--batch, --steps, --repeats, --metaworld-steps must be >= 1; got {args.batch}, "
                         f"{args.steps}, {args.repeats}, {args.metaworld_steps}")
    for backend in args.backend:
        physics.keeps_metaworld_colliders(backend, args.colliders)  # checks both
    names = tasks.resolve_tasks(args.tasks)  # a name that is no MetaWorld task: one line, exit 2 (bench.main)
    device = f"{jax.devices()[0].platform}:{jax.devices()[0].device_kind}"
    rows, errors = [], []
    if not args.json:
        print(HEADER, flush=True)
    for name in names:
        if name not in tasks.TASKS:
            print(json.dumps({"task": name, "status": "not registered"}) if args.json else f"{name}: not registered")
            continue
        print(f"bench env: timing MetaWorld's own {name} env ({args.metaworld_steps} steps)...", file=sys.stderr,
              flush=True)
        mw = metaworld_steps_per_second(name, args.metaworld_steps)
        for backend, batch in [(b, n) for b in args.backend for n in args.batch]:
            if backend not in tasks.backends(name):
                why = tasks.UNSUPPORTED_BACKENDS[name][backend]
                print(json.dumps({"task": name, "backend": backend, "status": "not supported", "note": why})
                      if args.json else f"{name}: not run on {backend}: {why}")
                continue
            try:
                ours = ours_steps_per_second(name, batch, args.steps, args.repeats, backend, args.colliders)
            except Exception as err:  # one task's fault (a backend's compile, memory) must not end the sweep
                failed = first_line(err, limit=500)
                errors.append(name)
                print(json.dumps({"task": name, "backend": backend, "batch": batch, "status": "error",
                                  "error": failed}) if args.json else f"{name}: error on {backend}: {failed}",
                      flush=True)
                continue
            row = {"task": name, "backend": backend, "colliders": args.colliders, "batch": batch, "steps": args.steps,
                   "ours_steps_per_s": round(ours["steps_per_s"], 1),
                   "compile_s": round(ours["compile_s"], 1), "metaworld_steps_per_s": round(mw, 1),
                   "ratio": round(ours["steps_per_s"] / mw, 3), "device": device, "jax": jax.__version__}
            rows.append(row)
            if args.json:
                print(json.dumps(row), flush=True)
            else:
                print(f"{name:26s} {backend:7s} {batch:6d} {row['ours_steps_per_s']:17.1f} {mw:17.1f} "
                      f"{row['ratio']:8.3f} {row['compile_s']:9.1f}", flush=True)
    if not args.json:
        print(f"({device}, jax {jax.__version__}; env steps = agent steps of frame_skip physics steps each; "
              f"best of {args.repeats} repeats)")
    return 1 if errors else 0
