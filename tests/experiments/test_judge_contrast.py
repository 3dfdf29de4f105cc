"""The contrast-set scores of experiments/judge_contrast.py against a direct softmax."""

import numpy as np

from experiments.judge_contrast import scores


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _softmax_at_best_positive(video, positives, negatives, temperature):
    logits = np.concatenate([[np.max(positives @ video)], negatives @ video]) / temperature
    return np.exp(logits[0]) / np.exp(logits).sum()


def test_scores_are_the_softmax_at_the_best_positive_and_contrast_other_tasks_only():
    rng = np.random.default_rng(1)
    text = {t: {k: _unit(rng.normal(size=(n, 8))) for k, n in (("success", 1), ("failures", 3), ("subgoals", 4))}
            for t in ("a-v3", "b-v3", "c-v3")}
    video = _unit(rng.normal(size=(6, 8)))
    out = scores(video, text, "a-v3", "cosine", 0.1)
    assert set(out) == {"failures", "raw", "tasks", "failures+tasks", "subgoals"}
    own = text["a-v3"]
    others = np.concatenate([text["b-v3"]["success"], text["c-v3"]["success"]])
    sets = {"failures": (own["success"], own["failures"]), "tasks": (own["success"], others),
            "failures+tasks": (own["success"], np.concatenate([own["failures"], others])),
            "subgoals": (own["subgoals"], own["failures"])}
    for i in range(6):
        for name, (positives, negatives) in sets.items():
            np.testing.assert_allclose(out[name][i], _softmax_at_best_positive(video[i], positives, negatives, 0.1),
                                       rtol=1e-5, err_msg=name)
    np.testing.assert_allclose(out["raw"], video @ own["success"][0], rtol=1e-5)
    # cosine: the scale of the embeddings does not matter
    np.testing.assert_allclose(scores(3 * video, text, "a-v3", "cosine", 0.1)["tasks"], out["tasks"], rtol=1e-5)
    # a video equal to the task's own success text wins against any contrast set
    aligned = scores(own["success"], text, "a-v3", "cosine", 0.01)
    assert aligned["failures+tasks"][0] > 0.5
