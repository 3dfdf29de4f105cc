"""Device programs of the training loop, each ONE jitted function vmapped over seeds.

  rollout(n, ...)       scan over an episode of n envs per seed; each action is held `action_repeat` env
                        steps; `random` (uniform actions) and `deterministic` (policy mean) are traced, so
                        collection and evaluation share one compiled program when their env counts agree
  collect(ts, random)   rollout of `envs_per_seed` envs (uniform random actions while `random`, else sampled)
  store(ts, traj, r, j) add episodes to the replay (rewards r, +bonus on the last step where judged j)
                        and the judged ones to the success buffer D_E
  train(ts)             scan of `updates_per_iteration` fused DrQ-v2 + self-imitation updates
  evaluate(ts)          deterministic (policy mean) episodes, `eval_envs` at a time; per-episode return
The per-seed PRNG key lives in the state and is split by each program, so runs resume exactly.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any, Callable

import flax.struct
import jax
import jax.numpy as jnp

from robocot_jax import replay
from robocot_jax.agents.drqv2.agent import Agent, AgentState
from robocot_jax.config import TrainConfig


@flax.struct.dataclass
class TrainingState:
    agent: AgentState
    replay: replay.ReplayState
    success: replay.ReplayState  # D_E
    key: jax.Array  # this seed's PRNGKey (raw uint32[2])
    agent_step: jnp.ndarray  # agent steps taken so far by this seed (all its envs)


@flax.struct.dataclass
class Trajectory:
    obs: jnp.ndarray  # [N, T+1, *obs_shape]: state vectors or single pixel frames, o_0..o_T
    action: jnp.ndarray  # [N, T, A]
    env_reward: jnp.ndarray  # [N, T] summed over the action repeat
    success_steps: jnp.ndarray  # [N, T] env steps (of the repeat) with the simulator success flag on
    env_discount: jnp.ndarray  # [N, T] 0 at a true terminal step (not at a time-limit truncation)
    render_state: Any  # [N, T+1, ...] what the renderer needs (physics state)


@dataclasses.dataclass(frozen=True)
class Programs:
    cfg: TrainConfig
    env: Any
    agent: Agent
    replay_spec: replay.ReplaySpec
    success_spec: replay.ReplaySpec
    observe: Callable  # env state -> single observation ([D] float32 or [H, W, 3] uint8)
    render_state: Callable  # env state -> pytree the renderer needs
    seed_mesh: Any = None  # robocot_jax.parallel.SeedMesh: seeds sharded over its devices; None: plain vmap

    def over_seeds(self, per_seed: Callable) -> Callable:
        """vmap over the leading seed axis; under `seed_mesh`, each device maps its own seeds."""
        return jax.vmap(per_seed) if self.seed_mesh is None else self.seed_mesh.over_seeds(per_seed)

    @property
    def episode_len(self) -> int:
        return self.replay_spec.episode_len

    @property
    def updates_per_iteration(self) -> int:
        return self.cfg.envs_per_seed * self.episode_len // self.cfg.agent.update_every_steps

    def init_seed(self, seed) -> TrainingState:
        k_agent, k_run = jax.random.split(jax.random.PRNGKey(seed))
        env_state = self.env.reset(jax.random.PRNGKey(0))
        frame = self.observe(env_state)
        example = replay.stack_channels(jnp.stack([frame] * self.replay_spec.frame_stack), frame.ndim)
        return TrainingState(
            agent=self.agent.init(k_agent, example),
            replay=replay.init(self.replay_spec),
            success=replay.init(self.success_spec),
            key=k_run,
            agent_step=jnp.zeros((), jnp.int32),
        )

    def _rollout(self, agent_state, key, agent_step, num_envs: int, random, deterministic) -> Trajectory:
        """One seed's episode: uniform random actions where `random`, else the policy (its mean where
        `deterministic`, else sampled). Both flags may be traced."""
        k_reset, k_steps = jax.random.split(key)
        env_state = jax.vmap(self.env.reset)(jax.random.split(k_reset, num_envs))
        frame = jax.vmap(self.observe)(env_state)
        stack = jnp.repeat(frame[:, None], self.replay_spec.frame_stack, axis=1)  # first frame repeated
        done = jnp.zeros((num_envs,), bool)

        def repeat(carry, _):
            """One env step of the action repeat (a scan, so the env step is compiled once)."""
            env_state, action, reward, success_steps, terminal, done = carry
            env_state = jax.vmap(self.env.step)(env_state, action)
            reward = reward + jnp.where(done, 0.0, env_state.reward)
            success_steps = success_steps + (env_state.success.astype(bool) & ~done).astype(jnp.int32)
            # a time-limit `truncation` ends the episode but is bootstrapped through (discount 1)
            terminal = terminal | (env_state.done.astype(bool) & ~env_state.truncation.astype(bool) & ~done)
            return (env_state, action, reward, success_steps, terminal, done | env_state.done.astype(bool)), None

        def body(carry, step_key):
            env_state, stack, done, step = carry
            k_random, k_policy = jax.random.split(step_key)
            uniform = jax.random.uniform(k_random, (num_envs, self.env.action_size), minval=-1.0, maxval=1.0)
            obs = replay.stack_channels(stack, frame.ndim - 1)
            policy = self.agent.act(agent_state, obs, step, k_policy, deterministic)
            action = jnp.where(random, uniform, policy)
            was_done = done
            zeros = jnp.zeros((num_envs,))
            init = (env_state, action, zeros, zeros.astype(jnp.int32), zeros.astype(bool), done)
            (env_state, _, reward, success_steps, terminal, done), _ = jax.lax.scan(
                repeat, init, None, length=self.cfg.action_repeat)
            new_frame = jax.vmap(self.observe)(env_state)
            stack = jnp.concatenate([stack[:, 1:], new_frame[:, None]], axis=1)
            out = (new_frame, action, reward, success_steps, jnp.where(terminal & ~was_done, 0.0, 1.0),
                   jax.vmap(self.render_state)(env_state))
            return (env_state, stack, done, step + num_envs), out

        first_render = jax.vmap(self.render_state)(env_state)
        carry = (env_state, stack, done, agent_step)
        _, (frames, action, reward, success, discount, render) = jax.lax.scan(
            body, carry, jax.random.split(k_steps, self.episode_len)
        )
        time_major = lambda first, rest: jnp.concatenate([first[None], rest], 0)  # noqa: E731
        env_major = lambda x: jnp.swapaxes(x, 0, 1)  # noqa: E731
        return Trajectory(
            obs=env_major(time_major(frame, frames)),
            action=env_major(action),
            env_reward=env_major(reward),
            success_steps=env_major(success),
            env_discount=env_major(discount),
            render_state=jax.tree.map(lambda a, b: env_major(time_major(a, b)), first_render, render),
        )

    @partial(jax.jit, static_argnums=(0, 1))
    def rollout(self, num_envs: int, agent: AgentState, keys, agent_step, random, deterministic) -> Trajectory:
        """Episodes of `num_envs` envs for every seed (keys, agent_step: per seed; flags: traced bools)."""

        def one(agent, key, step):
            return self._rollout(agent, key, step, num_envs, random, deterministic)

        return self.over_seeds(one)(agent, keys, agent_step)

    @partial(jax.jit, static_argnums=0)
    def _split_keys(self, keys):
        return self.over_seeds(lambda key: tuple(jax.random.split(key)))(keys)

    @partial(jax.jit, static_argnums=0)
    def _eval_keys(self, keys, chunk):
        return self.over_seeds(lambda key: jax.random.fold_in(jax.random.fold_in(key, 0x5EED), chunk))(keys)

    def collect(self, ts: TrainingState, random) -> tuple[TrainingState, Trajectory]:
        """random: bool - uniform random actions (seed phase) instead of the sampled policy."""
        key, k_roll = self._split_keys(ts.key)
        traj = self.rollout(self.cfg.envs_per_seed, ts.agent, k_roll, ts.agent_step, random, False)
        steps = self.cfg.envs_per_seed * self.episode_len
        return ts.replace(key=key, agent_step=ts.agent_step + steps), traj

    @partial(jax.jit, static_argnums=0)
    def store(self, ts: TrainingState, traj: Trajectory, rewards, judged) -> TrainingState:
        """rewards [S, N, T] from the reward model; judged [S, N] bool from the success judge."""

        def one(ts, traj, rewards, judged):
            done = traj.env_discount == 0.0
            length = jnp.where(done.any(-1), jnp.argmax(done, -1) + 1, self.episode_len).astype(jnp.int32)
            last = jax.nn.one_hot(length - 1, self.episode_len)
            rewards = rewards + self.cfg.success_bonus * judged[:, None] * last
            args = (traj.obs, traj.action, rewards, traj.env_discount, length)
            return ts.replace(
                replay=replay.add_episodes(self.replay_spec, ts.replay, *args),
                success=replay.add_episodes(self.success_spec, ts.success, *args, mask=judged),
            )

        return self.over_seeds(one)(ts, traj, rewards, judged)

    @partial(jax.jit, static_argnums=0)
    def train(self, ts: TrainingState) -> tuple[TrainingState, dict]:
        """Returns the new state and per-seed metrics averaged over this iteration's updates."""
        cfg = self.cfg.agent
        first_step = ts.agent_step - self.cfg.envs_per_seed * self.episode_len  # step at episode start

        def one(ts, first_step):
            key, k_train = jax.random.split(ts.key)
            bc_valid = (ts.success.count > 0).astype(jnp.float32)

            def body(agent_state, inputs):
                index, step_key = inputs
                k_batch, k_bc, k_update = jax.random.split(step_key, 3)
                batch = replay.sample(self.replay_spec, ts.replay, k_batch, cfg.batch_size)
                bc_obs, bc_action = replay.sample_pairs(self.success_spec, ts.success, k_bc, cfg.bc_batch_size)
                step = first_step + index * cfg.update_every_steps
                return self.agent.update(agent_state, batch, bc_obs, bc_action, bc_valid, step, k_update)

            n = self.updates_per_iteration
            agent_state, metrics = jax.lax.scan(body, ts.agent, (jnp.arange(n), jax.random.split(k_train, n)))
            return ts.replace(agent=agent_state, key=key), jax.tree.map(jnp.mean, metrics)

        return self.over_seeds(one)(ts, first_step)

    def evaluate(self, ts: TrainingState) -> tuple[jnp.ndarray, Trajectory]:
        """Returns (returns [S, E], trajectories [S, E, ...]) for E = eval_episodes deterministic episodes, run
        `eval_envs` at a time (eval_envs == envs_per_seed reuses collect's compiled rollout). Eval does not
        advance the training key."""
        chunk = self.cfg.eval_envs or self.cfg.eval_episodes
        trajs = [self.rollout(chunk, ts.agent, self._eval_keys(ts.key, c), ts.agent_step, False, True)
                 for c in range(self.cfg.eval_episodes // chunk)]
        traj = trajs[0] if len(trajs) == 1 else jax.tree.map(lambda *xs: jnp.concatenate(xs, axis=1), *trajs)
        return traj.env_reward.sum(-1), traj
