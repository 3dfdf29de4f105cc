"""Reward formulas on small vectors; every expected value is worked out in the comments."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from robocot_jax.rewards import formulas


def test_similarity_dot_and_cosine():
    video, text = jnp.array([3.0, 4.0]), jnp.array([[1.0, 0.0], [0.0, 2.0]])
    np.testing.assert_allclose(formulas.similarity(video, text, "dot"), [3.0, 8.0])  # 3*1, 4*2
    np.testing.assert_allclose(formulas.similarity(video, text, "cosine"), [0.6, 0.8], rtol=1e-6)  # [3,4]/5
    with pytest.raises(ValueError, match="similarity must be one of"):
        formulas.similarity(video, text, "l2")


def test_robocot_nce_eq3():
    # τ = 1: m = max(1, 2) = 2; Σ_- e^0 + e^0 = 2  ->  r = e² / (e² + 2) = 7.389056 / 9.389056 = 0.786986
    r = formulas.robocot_nce(jnp.array([1.0, 2.0]), jnp.array([0.0, 0.0]), 1.0)
    assert float(r) == pytest.approx(math.e**2 / (math.e**2 + 2), rel=1e-6)
    assert float(r) == pytest.approx(0.786986, abs=1e-6)
    # τ = 2: m = 1  ->  r = e / (e + 2) = 0.576117
    assert float(formulas.robocot_nce(jnp.array([1.0, 2.0]), jnp.array([0.0, 0.0]), 2.0)) == pytest.approx(0.576117, abs=1e-6)
    # raw dot products of ~1000 (VideoCLIP scale): e^1000 / (e^1000 + 2 e^999) = 1 / (1 + 2/e) = 0.576117, no
    # overflow (fp32 spacing at 1000 is 6e-5, hence the tolerance)
    big = formulas.robocot_nce(jnp.array([1000.0, -5.0]), jnp.array([999.0, 999.0]), 1.0)
    assert float(big) == pytest.approx(1 / (1 + 2 / math.e), rel=1e-4)
    # batch dims: [2, 3] windows
    pos, neg = jnp.zeros((2, 3, 2)), jnp.zeros((2, 3, 1))
    np.testing.assert_allclose(formulas.robocot_nce(pos, neg, 1.0), np.full((2, 3), 0.5))  # e^0/(e^0+e^0)
    with pytest.raises(ValueError, match="at least one failure prompt"):
        formulas.robocot_nce(pos, jnp.zeros((2, 3, 0)), 1.0)


def test_max_positive():
    assert float(formulas.max_positive(jnp.array([0.3, -1.0, 0.7]))) == pytest.approx(0.7)


def test_vlmrm_projection_reward():
    # x = [0.6, 0.8] (unit); goal [0, 2] -> g = [0, 1]; baseline [1, 0] -> b = [1, 0]; d = g - b = [-1, 1].
    x, goal, base = jnp.array([0.6, 0.8]), jnp.array([[0.0, 2.0]]), jnp.array([[1.0, 0.0]])
    # α = 0: R = 1 - ‖x - g‖²/2 = 1 - (0.36 + 0.04)/2 = 0.8 = x·g (the cosine similarity)
    assert float(formulas.vlmrm_reward(x, goal, None, 0.0)) == pytest.approx(0.8, abs=1e-6)
    # α = 1: (x-g)·d/‖d‖ = (-0.6 - 0.2)/√2 -> projection [0.4, -0.4], ‖·‖² = 0.32 -> R = 1 - 0.16 = 0.84
    assert float(formulas.vlmrm_reward(x, goal, base, 1.0)) == pytest.approx(0.84, abs=1e-6)
    # α = 0.5: 0.5 [0.4, -0.4] + 0.5 [0.6, -0.2] = [0.5, -0.3], ‖·‖² = 0.34 -> R = 0.83
    assert float(formulas.vlmrm_reward(x, goal, base, 0.5)) == pytest.approx(0.83, abs=1e-6)
    # x is normalised first: [3, 4] gives the same as [0.6, 0.8]; goal prompts are averaged after normalising:
    # [[0, 2], [0, 5]] -> mean of [0,1], [0,1] = [0, 1]
    two_goals = jnp.array([[0.0, 2.0], [0.0, 5.0]])
    assert float(formulas.vlmrm_reward(jnp.array([[3.0, 4.0]]), two_goals, base, 0.5)[0]) == pytest.approx(0.83, abs=1e-6)
    with pytest.raises(ValueError, match="needs baseline prompts"):
        formulas.vlmrm_reward(x, goal, jnp.zeros((0, 2)), 0.5)


def test_liv_cosine():
    # cos([3, 4], [0, 5]) = 20 / (5 * 5) = 0.8
    assert float(formulas.cosine_reward(jnp.array([3.0, 4.0]), jnp.array([0.0, 5.0]))) == pytest.approx(0.8)
