"""Env API and parity with MetaWorld (reduced CI version; full: `python -m robocot_jax.envs.metaworld.check`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from robocot_jax import envs
from robocot_jax.envs.metaworld import parity, reference


def test_unknown_task_and_option_errors():
    with pytest.raises(ValueError, match="task 'drawer-opne-v3' is not a MetaWorld v3 task; registered: .*drawer-open"):
        envs.make("drawer-opne-v3")
    with pytest.raises(ValueError, match="unknown env option.*episode_len'.*episode_length"):
        envs.make("drawer-open-v3", episode_len=10)
    with pytest.raises(ValueError, match="exceeds"):
        envs.make("drawer-open-v3", episode_length=501)


def test_sizes_and_wrong_action_shape(task_pair):
    env, _, vecs = task_pair("drawer-open-v3")
    assert (env.observation_size, env.action_size, env.max_episode_steps) == (39, 4, 500)
    with pytest.raises(ValueError, match=r"action must have shape \(4,\), got \(3,\)"):
        env.step(None, jnp.zeros(3))


def test_reset_obs_equals_metaworld(task_pair):
    env, ref, vecs = task_pair("drawer-open-v3")
    assert parity.reset_obs_error(env, ref, vecs) <= 1e-3


def test_hand_and_reward_track_metaworld_under_random_actions(task_pair):
    env, ref, vecs = task_pair("drawer-open-v3")
    steps = 50
    actions = np.random.default_rng(1).uniform(-1, 1, size=(len(vecs), steps, 4)).astype(np.float32)
    ours = parity.run_policy(env, vecs, lambda i, t, o: actions[i, t], steps)
    for i, v in enumerate(vecs):
        obs = reference.reset_reference(ref, v)
        hand, rewards = [obs[:3]], []
        for t in range(steps):
            obs, reward, *_ = ref.step(actions[i, t])
            hand.append(obs[:3])
            rewards.append(reward)
        assert np.linalg.norm(ours["hand"][i] - np.stack(hand), axis=-1).max() <= 5e-3
        np.testing.assert_allclose(ours["reward"][i], rewards, atol=0.05)


def test_run_policy_until_success_stops_at_the_last_first_success_and_keeps_every_first_step():
    """6 episodes = one full chunk and one padded one (whose padding never succeeds and must not hold it up)."""
    from robocot_jax.envs import fake

    env = fake.make()
    vecs = np.asarray(jax.vmap(env.sample_rand_vec)(jax.random.split(jax.random.key(0), 6)))
    calls = []

    def toward_goal(i, t, obs):  # episode i starts moving at step i: first successes differ per episode
        calls.append(t)
        return np.r_[np.clip((obs[-3:] - obs[:3]) * 40, -1, 1) * (t >= i), 0.0].astype(np.float32)

    full = parity.run_policy(env, vecs, toward_goal, 120)
    steps_full, calls[:] = len(calls), []
    early = parity.run_policy(env, vecs, toward_goal, 120, until_success=True)
    assert (full["first_success"] > 0).all() and list(early) == ["first_success"]
    np.testing.assert_array_equal(early["first_success"], full["first_success"])
    last = [full["first_success"][:4].max(), full["first_success"][4:].max()]
    # each chunk ends at its last first success (the padded chunk's 2 padding episodes call no policy)
    assert len(calls) == 4 * last[0] + 2 * last[1] < steps_full


@pytest.mark.parametrize("name,steps", [("drawer-open-v3", 160), ("drawer-close-v3", 200),
                                        ("button-press-topdown-v3", 200)])
def test_expert_succeeds_in_our_env(task_pair, name, steps):
    env, ref, vecs = task_pair(name)
    expert = reference.expert_policy(name)
    first = parity.run_policy(env, vecs, lambda i, t, o: expert(o), steps, until_success=True)["first_success"]
    theirs = [reference.run_reference_expert(ref, v, steps)[1] for v in vecs]
    print(f"{name}: expert first-success steps ours {first.tolist()} metaworld {theirs}")
    assert np.mean(first > 0) >= 0.75  # 3 of 4 here; the 20-episode >= 0.9 check is envs.check / slow test


@pytest.mark.slow
def test_full_parity_check_paper_tasks():
    """The issue's check: 20 seeded expert episodes per registered paper task, >= 0.9 in our env."""
    from robocot_jax.envs.metaworld.check import main

    assert main(["--tasks", "paper10", "--episodes", "20", "--render", "--json"]) == 0
