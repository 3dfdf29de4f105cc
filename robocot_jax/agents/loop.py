"""The host side of training: builds the device programs, runs iterations, evaluates, logs, checkpoints.

Order per iteration: collect -> (render) reward + judge -> store -> train (once frames >= seed_frames)
-> eval (every eval_every_frames, and at frame 0 and at the end) -> checkpoint (every
checkpoint_every_frames and at the end).  Checkpoints hold everything that decides the future (agent,
optimizers, both replays, keys, counters), so a resumed run reproduces an uninterrupted one exactly.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np
from tqdm import tqdm

from robocot_jax import parallel, replay
from robocot_jax.agents import adapters
from robocot_jax.agents.drqv2.agent import Agent
from robocot_jax.agents.trainer import Programs
from robocot_jax.config import TrainConfig, to_dict
from robocot_jax.utils.checkpoint import Checkpointer
from robocot_jax.utils.logging import MetricsLog, plot_success_curve
from robocot_jax.utils.video import write_video


class NonFiniteError(RuntimeError):
    """A loss or reward became NaN/inf; the message names the frame, agent step and seed(s)."""


def build_programs(cfg: TrainConfig, check_memory: bool = True, seed_mesh: parallel.SeedMesh | None = None) -> Programs:
    """`seed_mesh`: the devices the seeds are sharded over (default: every device of every process)."""
    env = adapters.make_env(cfg)
    steps = adapters.episode_len(cfg, env)
    pixels = cfg.obs == "pixels"
    common = dict(
        episode_len=steps,
        obs_shape=(cfg.agent.image_size, cfg.agent.image_size, 3) if pixels else (env.observation_size,),
        obs_dtype="uint8" if pixels else "float32",
        action_dim=env.action_size,
        frame_stack=cfg.agent.frame_stack if pixels else 1,
        nstep=cfg.agent.nstep,
        discount=cfg.agent.discount,
    )
    if steps < cfg.agent.nstep:
        raise ValueError(f"episodes of {steps} agent steps are shorter than agent.nstep {cfg.agent.nstep}")
    main_spec = replay.ReplaySpec.from_capacity(cfg.replay.capacity, **common)
    success_spec = replay.ReplaySpec.from_capacity(cfg.replay.success_capacity, **common)
    if check_memory:
        replay.check_fits([main_spec, success_spec], len(cfg.seeds))
    return Programs(
        cfg=cfg,
        env=env,
        agent=Agent(cfg.agent, cfg.obs, env.action_size),
        replay_spec=main_spec,
        success_spec=success_spec,
        observe=adapters.observe_fn(cfg, env),
        render_state=adapters.render_state_fn(env),
        seed_mesh=seed_mesh or parallel.SeedMesh.create(len(cfg.seeds)),
    )


def _check_finite(what: str, values: np.ndarray, seeds, frame: int, agent_step: int) -> str | None:
    bad = ~np.isfinite(np.asarray(values).reshape(len(seeds), -1)).all(-1)
    if bad.any():
        return f"non-finite {what} at frame {frame} (agent step {agent_step}), seed(s) {[int(s) for s in np.array(seeds)[bad]]}"
    return None


def _frames_after_steps(renderer, render_state) -> np.ndarray:
    """render_state [S, N, T+1, ...] -> frames [S, N, T, H, W, 3], the frame after each agent step."""
    return renderer(jax.tree.map(lambda x: np.asarray(x)[:, :, 1:], render_state))


def collect_episode(programs: Programs, ts, random: bool, rewarder, judge, renderer, timings: dict | None = None):
    """One episode per env per seed: rollout (device) -> render, reward, judge (host).  `timings`, when
    given, accumulates seconds per phase (with device sync), for the bench."""
    clock = time.perf_counter()

    def lap(name, value):
        nonlocal clock
        if timings is not None:
            jax.block_until_ready(value)
            now = time.perf_counter()
            timings[name] = timings.get(name, 0.0) + now - clock
            clock = now
        return value

    ts, traj = lap("rollout", programs.collect(ts, random))
    # the host side sees this process's seeds only (all of them on one host); results go back sharded
    host = traj.replace(env_reward=parallel.local(traj.env_reward), success_steps=parallel.local(traj.success_steps))
    frames = lap("render", _frames_after_steps(renderer, parallel.local(traj.render_state))) if renderer else None
    rewards = lap("reward", rewarder(host, frames))
    judged = lap("judge", judge(host.success_steps, None if frames is None else frames[:, :, -1]))
    rewards, judged = programs.seed_mesh.from_local((rewards, judged), len(programs.cfg.seeds))
    return ts, traj, rewards, judged


def next_point(scheduled: int, frames: int, every: int) -> int:
    """The first point of the `every`-frame schedule after `frames`: an eval or checkpoint made only because a run
    ended (at a `--frames` short of `scheduled`) leaves the schedule where it was for a later `--resume`."""
    while scheduled <= frames:
        scheduled += every
    return scheduled


def train_run(cfg: TrainConfig, out: Path, resume: bool = False) -> dict:
    programs = build_programs(cfg)
    seeds = np.array(cfg.seeds)
    ts = jax.jit(programs.over_seeds(programs.init_seed))(programs.seed_mesh.put(seeds))  # on its seed's device
    ckpt = Checkpointer(out / "checkpoints", cfg.keep_checkpoints)
    train_log, eval_log = MetricsLog(out, "train"), MetricsLog(out, "eval")
    counters = {"frames": 0, "next_eval": 0, "next_ckpt": cfg.checkpoint_every_frames}
    main = parallel.is_main_process()
    if resume:
        ts, meta = ckpt.restore(ts)
        counters = meta["counters"]
        if main:
            train_log.truncate(counters["frames"])
            eval_log.truncate(counters["frames"])
        print(f"resumed {out} at frame {counters['frames']}")
    rewarder, reward_encoder, reward_desc = adapters.make_rewarder(cfg, programs.env)
    judge = adapters.make_success_judge(cfg, reward_encoder)
    renderer = adapters.host_renderer(programs.env, cfg) if adapters.needs_frames(cfg) else None
    frames_per_iter = cfg.envs_per_seed * programs.episode_len * cfg.action_repeat
    print(f"task {cfg.task} | reward {reward_desc} | obs {cfg.obs} | seeds {list(cfg.seeds)} | "
          f"{cfg.frames} frames = {frames_per_iter} per iteration ({cfg.envs_per_seed} env(s)/seed x "
          f"{programs.episode_len} agent steps x action repeat {cfg.action_repeat}) | judge {cfg.judge} | "
          f"replay {programs.replay_spec.num_episodes} + D_E {programs.success_spec.num_episodes} episode slots/seed")
    if renderer is not None and cfg.render_backend == "warp":
        print("note: render_backend warp draws untextured frames in other lighting than mujoco.Renderer's; the shipped "
              "default encoder embeds them unlike MuJoCo's (cosine 0.41-0.43, experiments/results/gpu_session38), so "
              "these rewards are not the ones its reward-quality report measured")

    def save(meta_extra=None):
        ckpt.save(counters["frames"], ts, {"counters": counters, "config": to_dict(cfg), **(meta_extra or {})})

    def stop(message: str):
        save({"stopped": message})
        raise NonFiniteError(f"{message}; checkpoint saved at frame {counters['frames']} in {out / 'checkpoints'}")

    renderers = {}

    def evaluate():
        returns, traj = programs.evaluate(ts)
        success = adapters.sim_success(cfg, parallel.gather(traj.success_steps))  # eval success is the simulator's
        returns = parallel.gather(returns)
        if not main:
            return float(success.mean())
        for i, seed in enumerate(cfg.seeds):
            eval_log.write({"frame": counters["frames"], "seed": int(seed), "success_rate": float(success[i].mean()),
                            "return": float(np.asarray(returns)[i].mean())})
        plot_success_curve(eval_log.rows(), out / "success_curve.png", f"{cfg.task} {cfg.method} {cfg.obs}")
        if cfg.video:
            try:
                if "video" not in renderers:  # the reward's renderer draws the same frames when there is one
                    renderers["video"] = renderer or adapters.host_renderer(programs.env, cfg)
                first = jax.tree.map(lambda x: x[0, 0], parallel.local(traj.render_state))  # seed 0, episode 0
                write_video(out / "videos" / f"eval_{counters['frames']:08d}", renderers["video"](first))
            except (ImportError, RuntimeError) as err:
                print(f"no eval video: {err}")
        return float(success.mean())

    (out / "videos").mkdir(exist_ok=True)
    bar = tqdm(total=cfg.frames, initial=counters["frames"], unit="frame", dynamic_ncols=True, disable=not main)
    eval_success = float("nan")
    start, start_frames = time.time(), counters["frames"]
    if counters["frames"] >= counters["next_eval"]:
        eval_success = evaluate()
        counters["next_eval"] = next_point(counters["next_eval"], counters["frames"], cfg.eval_every_frames)
    while counters["frames"] < cfg.frames:
        step = int(parallel.local(ts.agent_step)[0])
        ts, traj, rewards, judged = collect_episode(programs, ts, counters["frames"] < cfg.seed_frames, rewarder,
                                                    judge, renderer)
        if problem := _check_finite("reward", parallel.gather(rewards), cfg.seeds, counters["frames"], step):
            stop(problem)
        ts = programs.store(ts, traj, rewards, judged)
        counters["frames"] += frames_per_iter
        row = {"frame": counters["frames"], "agent_step": step, "episode_env_return": float(traj.env_reward.sum(-1).mean()),
               "episode_reward": float(rewards.sum(-1).mean()), "judged_success": float(judged.mean()),
               "success_buffer_episodes": float(ts.success.count.mean())}
        if counters["frames"] >= cfg.seed_frames:
            ts, metrics = programs.train(ts)
            for key, value in parallel.gather(metrics).items():
                if problem := _check_finite(key, value, cfg.seeds, counters["frames"], step):
                    stop(problem)
                row[key] = float(np.asarray(value).mean())
        fps = (counters["frames"] - start_frames) / max(time.time() - start, 1e-9)
        if main:  # logs once per run, not once per process
            train_log.write({**row, "frames_per_s": fps})
        if counters["frames"] >= counters["next_eval"] or counters["frames"] >= cfg.frames:
            eval_success = evaluate()
            counters["next_eval"] = next_point(counters["next_eval"], counters["frames"], cfg.eval_every_frames)
        if counters["frames"] >= counters["next_ckpt"] or counters["frames"] >= cfg.frames:
            counters["next_ckpt"] = next_point(counters["next_ckpt"], counters["frames"], cfg.checkpoint_every_frames)
            save()
        bar.update(frames_per_iter)
        bar.set_postfix(fps=f"{fps:.0f}", eval_success=f"{eval_success:.2f}")
    bar.close()
    ckpt.close()
    last = [row for row in eval_log.rows() if row["frame"] == counters["frames"]]
    return {"frames": counters["frames"], "final_eval_success": {r["seed"]: r["success_rate"] for r in last},
            "out": str(out), "reward": reward_desc}
