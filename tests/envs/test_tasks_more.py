"""Parity of window/faucet/door/soccer tasks with MetaWorld v3 itself (the installed package is the reference).

* reward/success/object-obs ports: our `Task` functions evaluated on MetaWorld's own native MjData along
  noisy-expert rollouts equal what MetaWorld's env returns (no MJX needed, so fast);
* reset parity: same random vector -> our MJX reset observation within 1e-3 of MetaWorld's;
* a short MJX run per task: MetaWorld's scripted expert succeeds in 2 episodes, and a third episode under
  50 random actions keeps the hand within 5 mm of MetaWorld's (one compiled batch of 3 for both);
* slow: the expert's success rate over 20 seeded episodes within 500 steps is >= 0.9.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from robocot_jax.envs import reference
from robocot_jax.envs.env import EnvConfig, MetaWorldEnv
from robocot_jax.envs.tasks import door, faucet, soccer, window
from robocot_jax.envs.tasks.base import Sim

TASKS = {cls.name: cls for cls in (window.WindowOpen, window.WindowClose, faucet.FaucetOpen, faucet.FaucetClose,
                                   door.DoorOpen, door.DoorClose, soccer.Soccer)}
INFO_KEYS = ("grasp_reward", "in_place_reward", "obj_to_target", "near_object", "grasp_success")
BATCH = 3  # two expert episodes + one random-action episode share one compiled step
SHORT_STEPS = 200


def rand_vecs(name: str, count: int, seed: int) -> np.ndarray:
    """MetaWorld-valid random vectors (soccer's reset loops forever on a ball closer than 15 cm to the goal)."""
    env = reference.reference_env(name)
    vecs = reference.rand_vecs(env, 8 * count, seed)
    if name == "soccer-v3":
        vecs = vecs[np.linalg.norm(vecs[:, :2] - vecs[:, 3:5], axis=1) >= soccer.MIN_BALL_GOAL_DIST]
    return vecs[:count]


@functools.lru_cache(maxsize=None)
def compiled(name: str):
    """(env, jitted batched reset_to, jitted batched step), shared by the tests of one task."""
    env = MetaWorldEnv(TASKS[name](), EnvConfig())
    return env, jax.jit(jax.vmap(env.reset_to)), jax.jit(jax.vmap(env.step))


@pytest.mark.parametrize("name", sorted(TASKS))
def test_reward_success_and_object_obs_match_metaworld(name):
    task, ref = TASKS[name](), reference.reference_env(name)
    policy = reference.expert_policy(name)
    rng = np.random.default_rng(0)
    compared = succeeded = 0
    for rand_vec in rand_vecs(name, 2, seed=1):
        obs = reference.reset_reference(ref, rand_vec)
        mujoco.mj_forward(ref.model, ref.data)  # window-close's reset leaves the data one forward behind
        sim = Sim(ref.model, ref.data)
        vectors = {"init_tcp": ref.init_tcp, **task.init_vectors(jnp.asarray(rand_vec), sim)}
        vectors = jax.tree.map(jnp.array, vectors)  # copies: Sim's native arrays are live views of ref.data
        np.testing.assert_allclose(task.goal_obs(vectors), ref._target_pos, atol=1e-5)
        for t in range(150):
            action = np.clip(policy(obs) + rng.normal(0, 0.3, 4), -1, 1).astype(np.float32)
            obs, reward, _, _, info = ref.step(action)
            if t % 3:
                continue
            sim = Sim(ref.model, ref.data)
            objects = np.asarray(task.object_obs(sim, vectors))
            np.testing.assert_allclose(objects, obs[4:4 + objects.size], atol=1e-5, err_msg=f"{name} object obs")
            ours, our_info = task.evaluate(jnp.asarray(obs), jnp.asarray(action), sim, vectors)
            np.testing.assert_allclose(float(ours), reward, rtol=1e-4, atol=1e-4, err_msg=f"{name} reward, t={t}")
            assert float(our_info["success"]) == float(info["success"]), (name, t)
            for key in INFO_KEYS:
                if name == "soccer-v3" and key == "grasp_success":
                    continue  # needs MetaWorld's contact forces (see soccer.py)
                np.testing.assert_allclose(float(our_info[key]), float(info[key]), rtol=1e-4, atol=1e-4,
                                           err_msg=f"{name} info[{key}], t={t}")
            compared += 1
            succeeded += int(info["success"])
    assert compared >= 90 and succeeded > 0, (compared, succeeded)  # the rollouts must reach success states


@pytest.mark.parametrize("name", sorted(TASKS))
def test_reset_obs_matches_metaworld(name):
    env, reset, _ = compiled(name)
    vecs = rand_vecs(name, BATCH, seed=2)
    ours = np.asarray(reset(jnp.asarray(vecs, jnp.float32)).obs)
    ref = reference.reference_env(name)
    for i, vec in enumerate(vecs):
        theirs = reference.reset_reference(ref, vec)
        np.testing.assert_allclose(ours[i], theirs, atol=1e-3, err_msg=f"{name} reset obs, episode {i}")


def run_batch(name: str, steps: int, vecs: np.ndarray, random_actions: dict[int, np.ndarray]):
    """Step our env: the expert drives every episode except those in `random_actions` (index -> [T, 4]).

    Returns (first success step or -1 per episode, hand positions [steps, batch, 3])."""
    env, reset, step = compiled(name)
    policy = reference.expert_policy(name)
    state = reset(jnp.asarray(vecs, jnp.float32))
    first, hands = np.full(len(vecs), -1), []
    for t in range(steps):
        obs = np.asarray(state.obs)
        actions = np.stack([random_actions[i][t] if i in random_actions and t < len(random_actions[i])
                            else policy(obs[i]) for i in range(len(vecs))]).astype(np.float32)
        state = step(state, jnp.asarray(actions))
        hands.append(np.asarray(state.obs[:, :3]))
        first = np.where((first < 0) & (np.asarray(state.success) > 0), t + 1, first)
        if (first[[i for i in range(len(vecs)) if i not in random_actions]] >= 0).all() and t >= 50:
            break
    return first, np.stack(hands)


@pytest.mark.parametrize("name", sorted(TASKS))
def test_expert_succeeds_and_random_actions_track_metaworld(name):
    vecs = rand_vecs(name, BATCH, seed=3)
    actions = np.random.default_rng(4).uniform(-1, 1, (50, 4)).astype(np.float32)
    first, hands = run_batch(name, SHORT_STEPS, vecs, {BATCH - 1: actions})
    assert (first[: BATCH - 1] > 0).all(), f"{name}: expert first-success steps {first[:BATCH - 1]}"
    ref = reference.reference_env(name)
    reference.reset_reference(ref, vecs[-1])
    theirs = np.stack([ref.step(a)[0][:3] for a in actions])
    error = np.abs(hands[:50, -1] - theirs).max()
    assert error < 5e-3, f"{name}: hand differs from MetaWorld's by {error * 1000:.1f} mm under random actions"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TASKS))
def test_expert_success_rate_20_episodes(name):
    vecs = rand_vecs(name, 20, seed=5)
    first, _ = run_batch(name, 500, vecs, {})
    ref = reference.reference_env(name)
    theirs = np.mean([reference.run_reference_expert(ref, v)[0] for v in vecs])
    ours = float(np.mean(first > 0))
    print(f"{name}: expert success ours {ours:.2f} metaworld {theirs:.2f}")
    assert ours >= 0.9, f"{name}: expert success {ours:.2f} in MJX (MetaWorld {theirs:.2f}); first steps {first}"
