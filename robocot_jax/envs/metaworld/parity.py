"""Parity measurements of our MJX env against MetaWorld (the installed package is the reference).

All functions take the same random vectors for both sides and run our env in fixed chunks of CHUNK
episodes (one compile per env, shared by the tests and the CLI through the persistent compilation
cache): expert success, reset-observation error, hand tracking under random actions, rendered frames.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from robocot_jax.envs.metaworld import reference
from robocot_jax.render import renderer_for_env

CHUNK = 4  # episodes per batched call


def _chunks(rand_vecs: np.ndarray):
    """(start, padded chunk [CHUNK, d], valid count) over `rand_vecs`, padding with the last vector."""
    for start in range(0, len(rand_vecs), CHUNK):
        part = rand_vecs[start:start + CHUNK]
        pad = np.repeat(part[-1:], CHUNK - len(part), axis=0)
        yield start, np.concatenate([part, pad]), len(part)


@functools.lru_cache(maxsize=None)
def _batched(env: Any):
    return jax.jit(jax.vmap(env.reset_to)), jax.jit(jax.vmap(env.step))


def run_policy(env: Any, rand_vecs: np.ndarray, policy, steps: int,
               until_success: bool = False) -> dict[str, np.ndarray]:
    """`_run_chunk` over CHUNK-sized pieces of `rand_vecs`; `policy(i, t, obs)` gets the global episode index.

    `until_success=True` stops each chunk once all its episodes have succeeded and returns `first_success` only
    (MetaWorld's side of `expert_success` stops at success too; the steps after it change nothing read).
    """
    keys = ("first_success",) if until_success else ("first_success", "hand", "reward")
    parts = [_run_chunk(env, vecs, lambda i, t, o, s=start: policy(s + i, t, o) if s + i < len(rand_vecs)
                        else np.zeros(4, np.float32), steps, valid if until_success else 0) | {"valid": valid}
             for start, vecs, valid in _chunks(np.asarray(rand_vecs))]
    return {k: np.concatenate([p[k][:p["valid"]] for p in parts]) for k in keys}


def _run_chunk(env: Any, rand_vecs: np.ndarray, policy, steps: int, stop_after_success_of: int = 0) -> dict:
    """Drive our env from `rand_vecs` [N, d] with a numpy policy (obs [39] -> action [4]) for `steps`.

    Returns per-episode `first_success` (env step of the first success, -1 if none), the hand
    trajectory `hand` [N, steps + 1, 3] (obs[:3], starting at reset) and `reward` [N, steps]. With
    `stop_after_success_of=k > 0` the loop ends once the first k episodes (the chunk's unpadded ones) have all
    succeeded; then `hand` and `reward` are shorter.
    """
    reset, step = _batched(env)
    state = reset(jnp.asarray(rand_vecs, jnp.float32))
    first = np.full(len(rand_vecs), -1)
    hands, rewards = [np.asarray(state.obs[:, :3])], []
    for t in range(steps):
        if stop_after_success_of and (first[:stop_after_success_of] > 0).all():
            break
        obs = np.asarray(state.obs, dtype=np.float64)
        actions = np.stack([policy(i, t, o) for i, o in enumerate(obs)]).astype(np.float32)
        state = step(state, jnp.asarray(actions))
        success = np.asarray(state.success) > 0
        first[(first < 0) & success] = t + 1
        hands.append(np.asarray(state.obs[:, :3]))
        rewards.append(np.asarray(state.reward))
    return {"first_success": first, "hand": np.stack(hands, axis=1), "reward": np.stack(rewards, axis=1)}


def expert_success(env: Any, ref_env: Any, rand_vecs: np.ndarray, steps: int = 500) -> dict[str, Any]:
    """MetaWorld's scripted expert in our env and in MetaWorld's, from the same random vectors."""
    expert = reference.expert_policy(env.task.name)
    ours = run_policy(env, rand_vecs, lambda i, t, o: expert(o), steps, until_success=True)["first_success"]
    theirs = np.array([reference.run_reference_expert(ref_env, v, steps)[1] for v in rand_vecs])
    return {"ours": float(np.mean(ours > 0)), "metaworld": float(np.mean(theirs > 0)),
            "ours_steps": ours.tolist(), "metaworld_steps": theirs.tolist()}


def reset_obs_error(env: Any, ref_env: Any, rand_vecs: np.ndarray) -> float:
    """Max |our reset obs - MetaWorld's| over episodes and the 39 entries."""
    reset, _ = _batched(env)
    ours = np.concatenate([np.asarray(reset(jnp.asarray(vecs, jnp.float32)).obs)[:valid]
                           for _, vecs, valid in _chunks(np.asarray(rand_vecs))])
    theirs = np.stack([reference.reset_reference(ref_env, v) for v in rand_vecs])
    return float(np.abs(ours - theirs).max())


def hand_tracking_error(env: Any, ref_env: Any, rand_vecs: np.ndarray, steps: int = 50, seed: int = 0) -> float:
    """Max hand-position distance (m) between the envs under the same uniform random actions."""
    actions = np.random.default_rng(seed).uniform(-1, 1, size=(len(rand_vecs), steps, 4)).astype(np.float32)
    ours = run_policy(env, rand_vecs, lambda i, t, o: actions[i, t], steps)["hand"]
    worst = 0.0
    for i, v in enumerate(rand_vecs):
        obs = reference.reset_reference(ref_env, v)
        hand = [obs[:3]]
        for t in range(steps):
            obs = ref_env.step(actions[i, t])[0]
            hand.append(obs[:3])
        worst = max(worst, float(np.linalg.norm(ours[i] - np.stack(hand), axis=-1).max()))
    return worst


def render_error(env: Any, rand_vec: np.ndarray, camera: str = "corner2", size: tuple[int, int] = (120, 160)
                 ) -> dict[str, Any]:
    """Mean |pixel| difference (0-255) between our `renderer` backend and MetaWorld's renderer at the same reset."""
    ref_env = reference.reference_env(env.task.name, render_mode="rgb_array", camera_name=camera, size=size)
    reference.reset_reference(ref_env, rand_vec)
    theirs = np.asarray(ref_env.render())
    ref_env.close()
    reset, _ = _batched(env)
    state = reset(jnp.asarray(np.repeat(np.asarray(rand_vec)[None], CHUNK, axis=0), jnp.float32))
    renderer = renderer_for_env(env, "renderer", camera, size)
    ours = renderer.render(jax.tree.map(lambda x: x[:1], env.sim_state(state)))[0]
    renderer.close()
    return {"mean_abs_diff": float(np.abs(ours.astype(np.float32) - theirs.astype(np.float32)).mean()),
            "ours": ours, "metaworld": theirs}
