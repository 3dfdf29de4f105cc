"""The contrast-set scores of experiments/judge_contrast.py against a direct softmax."""

import numpy as np

from experiments.judge_contrast import nce_success, scores


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def test_nce_success_is_the_softmax_at_the_best_positive():
    rng = np.random.default_rng(0)
    video, positives, negatives = (_unit(rng.normal(size=(n, 8))) for n in (5, 3, 4))
    got = nce_success(video, positives, negatives, 0.1)
    for i in range(5):
        logits = np.concatenate([[np.max(positives @ video[i])], negatives @ video[i]]) / 0.1
        np.testing.assert_allclose(got[i], np.exp(logits[0]) / np.exp(logits).sum(), rtol=1e-10)
    np.testing.assert_allclose(nce_success(video, positives, negatives[:0], 0.1), 1.0)  # no negatives: certainty


def test_scores_contrast_other_tasks_but_never_the_own_success():
    rng = np.random.default_rng(1)
    text = {t: {k: _unit(rng.normal(size=(n, 8))) for k, n in (("success", 1), ("failures", 3), ("subgoals", 4))}
            for t in ("a-v3", "b-v3", "c-v3")}
    video = _unit(rng.normal(size=(6, 8)))
    out = scores(video, text, "a-v3", 0.05)
    assert set(out) == {"failures", "raw", "tasks", "failures+tasks", "subgoals"}
    np.testing.assert_allclose(out["raw"], video @ text["a-v3"]["success"][0])
    others = np.concatenate([text["b-v3"]["success"], text["c-v3"]["success"]])
    np.testing.assert_allclose(out["tasks"], nce_success(video, text["a-v3"]["success"], others, 0.05))
    # a video equal to the task's own success text wins against any contrast set
    aligned = scores(text["a-v3"]["success"], text, "a-v3", 0.01)
    assert aligned["failures+tasks"][0] > 0.5
