"""`python -m robocot_jax.bench train`: frames/s of the whole training iteration and of its parts.

For each seed count (vmapped in one program): one episode per env per seed is collected with the policy
(rollout scan), rendered + rewarded + judged on the host (non-oracle methods), stored, and followed by
its `envs x T / update_every` fused updates, exactly as `robocot_jax.train` does (it reuses
`collect_episode` and the same jitted programs).  Frames = env steps (agent steps x action repeat),
summed over seeds.  Compile time is excluded (one warm-up iteration); memory is the device's peak (GPU)
or the process's max RSS (CPU).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import time

import jax
import numpy as np

from robocot_jax.config import TrainConfig, parse_seeds, validate


def add_run_args(parser: argparse.ArgumentParser, iters: int) -> None:
    """The options `bench train` and `bench sweep` share (each adds its own --seeds)."""
    parser.add_argument("--task", default="drawer-open-v3", help="MetaWorld task or fake-reach")
    parser.add_argument("--method", default="oracle", help="reward method (oracle: no render, no encoder)")
    parser.add_argument("--obs", default="state", choices=("state", "pixels"))
    parser.add_argument("--episode-frames", type=int, default=0, help="0: the env's default (500)")
    parser.add_argument("--physics", default="auto", help="env physics: auto (native on CPU, jax elsewhere), jax, "
                        "native, warp")
    parser.add_argument("--render-backend", default="renderer",
                        help="frames for reward windows and pixel obs: renderer, multiprocess or warp")
    parser.add_argument("--capacity", type=int, default=0,
                        help="replay transitions per seed (0: 150000 for state, 20000 for pixels)")
    parser.add_argument("--iters", type=int, default=iters, help="timed iterations after one warm-up")
    parser.add_argument("--hidden-dim", type=int, default=1024)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--json", action="store_true", help="print one JSON object per seed count")


def bench_config(args: argparse.Namespace, num_seeds: int, envs_per_seed: int = 1) -> TrainConfig:
    """The paper-default TrainConfig with the bench options applied, for `num_seeds` seeds 0..N-1."""
    if num_seeds < 1:
        raise ValueError(f"--seeds must be >= 1; got {num_seeds}")
    base = TrainConfig()
    capacity = args.capacity or (150_000 if args.obs == "state" else 20_000)
    return validate(dataclasses.replace(
        base, task=args.task, method=args.method, obs=args.obs, seeds=tuple(range(num_seeds)), physics=args.physics,
        render_backend=args.render_backend, envs_per_seed=envs_per_seed, episode_frames=args.episode_frames, video=False,
        agent=dataclasses.replace(base.agent, hidden_dim=args.hidden_dim, batch_size=args.batch_size,
                                  bc_batch_size=args.batch_size),
        replay=dataclasses.replace(base.replay, capacity=capacity, success_capacity=min(capacity, 50_000))))


def add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default="1,8,32", help="seed counts to measure, e.g. 1,8,32")
    parser.add_argument("--envs-per-seed", type=int, default=1)
    add_run_args(parser, iters=3)


def _memory_bytes() -> tuple[int, str]:
    stats = jax.devices()[0].memory_stats() if hasattr(jax.devices()[0], "memory_stats") else None
    if stats and "peak_bytes_in_use" in stats:
        return int(stats["peak_bytes_in_use"]), "device peak"
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, "host max RSS"


def measure(cfg: TrainConfig, iters: int, seed_mesh=None) -> dict:
    """`seed_mesh` (robocot_jax.parallel.SeedMesh): the devices the seeds are sharded over (default: all)."""
    from robocot_jax.agents import adapters
    from robocot_jax.agents.loop import build_programs, collect_episode
    from robocot_jax.envs.physics import resolve_backend

    programs = build_programs(cfg, seed_mesh=seed_mesh)
    ts = jax.jit(programs.over_seeds(programs.init_seed))(programs.seed_mesh.put(np.array(cfg.seeds)))
    rewarder, reward_encoder, _ = adapters.make_rewarder(cfg, programs.env)
    judge = adapters.make_success_judge(cfg, reward_encoder)
    renderer = adapters.host_renderer(programs.env, cfg) if adapters.needs_frames(cfg) else None
    timings: dict = {}
    for i in range(iters + 1):  # the first iteration compiles and is not counted
        if i == 1:
            timings.clear()
        ts, traj, rewards, judged = collect_episode(programs, ts, False, rewarder, judge, renderer, timings)
        start = time.perf_counter()
        ts = jax.block_until_ready(programs.store(ts, traj, rewards, judged))
        timings["store"] = timings.get("store", 0.0) + time.perf_counter() - start
        start = time.perf_counter()
        ts, metrics = jax.block_until_ready(programs.train(ts))
        timings["update"] = timings.get("update", 0.0) + time.perf_counter() - start
    frames = iters * len(cfg.seeds) * cfg.envs_per_seed * programs.episode_len * cfg.action_repeat
    total = sum(timings.values())
    memory, memory_kind = _memory_bytes()
    return {
        "task": cfg.task, "method": cfg.method, "obs": cfg.obs, "seeds": len(cfg.seeds),
        "envs_per_seed": cfg.envs_per_seed, "episode_agent_steps": programs.episode_len,
        "updates_per_iteration_per_seed": programs.updates_per_iteration,
        "replay_capacity": cfg.replay.capacity, "device": jax.devices()[0].device_kind,
        "physics": "fake" if adapters.is_fake(cfg.task) else resolve_backend(cfg.physics),
        "render_backend": cfg.render_backend if renderer or cfg.obs == "pixels" else None,
        "frames_per_s": frames / total,
        "update_frames_per_s": frames / timings["update"],
        "updates_per_s": iters * len(cfg.seeds) * programs.updates_per_iteration / timings["update"],
        "seconds": {k: v / iters for k, v in timings.items()},
        "memory_gib": memory / 2**30, "memory_kind": memory_kind,
        "critic_loss": float(np.asarray(metrics["critic_loss"]).mean()),
    }


def run(args: argparse.Namespace) -> int:
    from robocot_jax.utils.jax_setup import enable_compilation_cache, setup_rendering

    setup_rendering()
    enable_compilation_cache()
    rows = []
    for count in parse_seeds(args.seeds):
        cfg = bench_config(args, count, args.envs_per_seed)
        row = measure(cfg, args.iters)
        rows.append(row)
        if args.json:
            print(json.dumps(row))
    if not args.json:
        print(f"{'seeds':>5} {'frames/s':>10} {'update fr/s':>12} {'updates/s':>10} {'mem GiB':>8}  seconds per iteration")
        for r in rows:
            parts = " ".join(f"{k} {v:.3f}" for k, v in r["seconds"].items())
            print(f"{r['seeds']:>5} {r['frames_per_s']:>10.0f} {r['update_frames_per_s']:>12.0f} "
                  f"{r['updates_per_s']:>10.0f} {r['memory_gib']:>8.2f}  {parts}")
        print(f"({rows[0]['task']}, {rows[0]['method']}, obs {rows[0]['obs']}, {rows[0]['device']}; frames = env steps)")
    return 0
