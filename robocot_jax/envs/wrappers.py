"""Batched env: N envs under vmap, auto-reset with fresh randomisation, episode statistics.

Each env carries its own PRNG key (`info["rng"]`, raw uint32[2] as `jax.random.PRNGKey` makes) and draws a
new MetaWorld random vector from it at every reset. Episode stats live in `metrics`:
`episode_return`, `episode_length`, `episode_success` (success at any step) hold the running episode's
values; at a step with `done`, they hold the finished episode's values (the next step starts from 0),
and `info["final_obs"]` keeps the finished episode's last observation (the state itself is reset).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from robocot_jax.envs.env import MetaWorldEnv, State

EPISODE_KEYS = ("episode_return", "episode_length", "episode_success")


class BatchedEnv:
    """`reset(key) -> State[N]`, `step(state, actions [N, 4]) -> State[N]` with auto-reset on done."""

    def __init__(self, env: MetaWorldEnv, num_envs: int, auto_reset: bool = True):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.env, self.num_envs, self.auto_reset = env, num_envs, auto_reset

    @property
    def observation_size(self) -> int:
        return self.env.observation_size

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def max_episode_steps(self) -> int:
        return self.env.max_episode_steps

    def _reset_one(self, rng: jax.Array) -> State:
        rng, sub = jax.random.split(rng)
        state = self.env.reset(sub)
        zero = jnp.zeros(())
        metrics = {**state.metrics, **{k: zero for k in EPISODE_KEYS}}
        return state.replace(metrics=metrics, info={**state.info, "rng": rng, "final_obs": state.obs})

    def reset(self, key: jax.Array) -> State:
        """N fresh episodes, one independent key per env split from `key`."""
        return jax.vmap(self._reset_one)(jax.random.split(key, self.num_envs))

    def step(self, state: State, actions: jax.Array) -> State:
        """Step all envs; envs whose episode ended are reset (unless `auto_reset=False`: see `reset_done`)."""
        if actions.shape != (self.num_envs, self.action_size):
            raise ValueError(f"actions must have shape ({self.num_envs}, {self.action_size}), got {actions.shape}")
        before = state.metrics
        inner = state.replace(metrics={k: v for k, v in state.metrics.items() if k not in EPISODE_KEYS})
        stepped = jax.vmap(self.env.step)(inner, actions)
        fresh_start = state.info["step"] == 0  # the running stats restart with each episode
        ret = jnp.where(fresh_start, 0.0, before["episode_return"]) + stepped.reward
        success = jnp.maximum(jnp.where(fresh_start, 0.0, before["episode_success"]), stepped.success)
        length = stepped.info["step"].astype(jnp.float32)
        metrics = {**stepped.metrics, "episode_return": ret, "episode_length": length, "episode_success": success}
        stepped = stepped.replace(metrics=metrics, info={**stepped.info, "final_obs": stepped.obs})
        return self.reset_done(stepped) if self.auto_reset else stepped

    def reset_done(self, state: State) -> State:
        """Reset the envs with `done` (fresh random vectors from their keys); keeps reward/done/metrics."""
        fresh = jax.vmap(self._reset_one)(state.info["rng"])
        done = state.done > 0

        def pick(new, old):
            mask = done.reshape(done.shape + (1,) * (old.ndim - 1))
            return jnp.where(mask, new, old)

        data = jax.tree.map(pick, fresh.data, state.data)
        info = jax.tree.map(pick, {k: v for k, v in fresh.info.items() if k != "final_obs"},
                            {k: v for k, v in state.info.items() if k != "final_obs"})
        info["final_obs"] = state.info["final_obs"]
        return state.replace(data=data, obs=pick(fresh.obs, state.obs), info=info)
