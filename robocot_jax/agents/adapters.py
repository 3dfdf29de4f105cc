"""Small adapters between the trainer and the other packages (envs, render bridge, rewards, judges).

Every cross-package call of the trainer goes through here, so an interface change is fixed in one place.
`fake-reach` selects the pure-JAX test env (`robocot_jax.envs.fake`); other task names go to
`robocot_jax.envs.make`.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from robocot_jax.config import TrainConfig


def is_fake(task: str) -> bool:
    return task.startswith("fake-")


def make_env(cfg: TrainConfig):
    """The env for cfg.task with episodes of `episode_frames` env steps (0: the env's default)."""
    if is_fake(cfg.task):
        from robocot_jax.envs import fake

        return fake.make(cfg.task, **({"max_episode_steps": cfg.episode_frames} if cfg.episode_frames else {}))
    from robocot_jax import envs

    return envs.make(cfg.task, **({"episode_length": cfg.episode_frames} if cfg.episode_frames else {}))


def episode_len(cfg: TrainConfig, env) -> int:
    """Agent steps per episode: env steps // action_repeat (must divide exactly)."""
    frames = env.max_episode_steps
    if frames % cfg.action_repeat:
        raise ValueError(f"episode of {frames} env steps is not a multiple of action_repeat {cfg.action_repeat}")
    return frames // cfg.action_repeat


def needs_frames(cfg: TrainConfig) -> bool:
    """Whether episodes must be rendered on the host (reward model frames)."""
    return cfg.method != "oracle"


def render_state_fn(env) -> Callable:
    """env State -> the small pytree the renderer needs (recorded every agent step)."""
    if hasattr(env, "render"):  # the fake env renders from its whole (tiny) data
        return lambda state: state.data
    from robocot_jax.envs import render

    return render.render_state(env) if hasattr(render, "render_state") else (lambda state: state.data.qpos)


def host_renderer(env, size: int) -> Callable[[Any], np.ndarray]:
    """render_state pytree [B, T, ...] -> uint8 frames [B, T, size, size, 3] on the host."""
    if hasattr(env, "render"):
        fn = jax.jit(jax.vmap(jax.vmap(lambda data: env.render(data, size))))
        return lambda render_state: np.asarray(fn(render_state))
    try:
        from robocot_jax.envs import render
    except ImportError as err:
        raise RuntimeError(f"rendering {env!r} needs robocot_jax.envs.render, not in this build: {err}") from err
    return render.make_renderer(env, size)


def observe_fn(cfg: TrainConfig, env) -> Callable:
    """env State -> single observation: the 39-D float32 vector, or a uint8 [S, S, 3] frame for pixels."""
    if cfg.obs == "state":
        return lambda state: state.obs.astype(jnp.float32)
    size = cfg.agent.image_size
    if hasattr(env, "render"):
        return lambda state: env.render(state.data, size)
    render_host = host_renderer(env, size)
    capture = render_state_fn(env)
    shape = jax.ShapeDtypeStruct((size, size, 3), jnp.uint8)

    def observe(state):  # host render of the current physics state, one frame per agent step
        def call(render_state):
            flat = jax.tree.map(lambda x: np.asarray(x).reshape(-1, 1, *np.shape(x)[-1:]), render_state)
            lead = np.shape(jax.tree.leaves(render_state)[0])[:-1]
            return render_host(flat).reshape(*lead, size, size, 3)

        return jax.pure_callback(call, shape, capture(state), vmap_method="expand_dims")

    return observe


def gt_judge(cfg: TrainConfig) -> Callable[[np.ndarray], np.ndarray]:
    """success_steps [..., T] -> bool [...]: the simulator success flag was on for >= success_min_steps env
    steps of the episode, or during the last agent step (RoboCoT's code: sum(info['success']) > 10)."""

    def judge(success_steps: np.ndarray) -> np.ndarray:
        success_steps = np.asarray(success_steps)
        return (success_steps.sum(-1) >= cfg.success_min_steps) | (success_steps[..., -1] > 0)

    return judge


def make_rewarder(cfg: TrainConfig, env) -> tuple[Callable, str]:
    """(fn(traj) -> rewards [S, N, T] float32, description).  oracle = MetaWorld's dense env reward."""
    if cfg.method == "oracle":
        return (lambda traj, frames=None: np.asarray(traj.env_reward, np.float32)), "oracle: env dense reward"
    try:
        from robocot_jax import rewards
        from robocot_jax.encoders import get_encoder
        from robocot_jax.planner import library
    except ImportError as err:
        raise RuntimeError(f"method {cfg.method!r} needs robocot_jax.rewards/planner, not in this build: {err}") from err
    encoder = get_encoder(cfg.encoder)
    params = encoder.init(jax.random.PRNGKey(0))
    prompts = library.prompts_for(cfg.task) if hasattr(library, "prompts_for") else library.get_prompts(cfg.task)
    reward_fn = rewards.make_reward_fn(rewards.RewardConfig(method=cfg.method), encoder, params, prompts)

    def rewarder(traj, frames):
        env_rewards = np.asarray(traj.env_reward, np.float32)
        lead = env_rewards.shape[:-1]
        flat = frames.reshape(-1, *frames.shape[-4:])
        valid = np.ones(flat.shape[:2], bool)
        out = reward_fn(jnp.asarray(flat), jnp.asarray(env_rewards.reshape(flat.shape[:2])), jnp.asarray(valid))
        return np.asarray(out, np.float32).reshape(*lead, -1)

    return rewarder, f"{cfg.method}: encoder {cfg.encoder!r} (RANDOM-INIT weights)"
