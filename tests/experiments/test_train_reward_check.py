"""experiments/train_reward_check.py on hand-made run folders whose figures are known."""

import csv
import json

import pytest

from experiments.train_reward_check import main, summarize, train_episodes

FIELDS = ("frame", "agent_step", "episode_env_return", "episode_reward", "judged_success", "success_buffer_episodes")


def _run(path, rewards, successes, seeds=(0,), envs_per_seed=1):
    path.mkdir()
    (path / "config.json").write_text(json.dumps({"task": "drawer-close-v3", "method": "robocot",
                                                  "seeds": list(seeds), "envs_per_seed": envs_per_seed}))
    with (path / "train.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        writer.writeheader()
        for i, (reward, success) in enumerate(zip(rewards, successes)):
            writer.writerow({"frame": 500 * (i + 1), "agent_step": 250 * i, "episode_env_return": 10.0 * i,
                             "episode_reward": reward, "judged_success": success, "success_buffer_episodes": 0})
    return path


def test_a_reward_that_pays_failing_more_scores_below_half(tmp_path):
    # successes earn 1 and 2, failures 3 and 4: every failure out-earns every success -> AUROC 0
    run = _run(tmp_path / "hacked", [1.0, 3.0, 2.0, 4.0], [1, 0, 1, 0])
    report = summarize(train_episodes(run), bin_frames=1000)
    assert (report["episodes"], report["successes"]) == (4, 2)
    assert report["auroc"] == 0.0
    assert report["mean_reward_success"] == pytest.approx(1.5) and report["mean_reward_other"] == pytest.approx(3.5)
    assert report["ratio"] == pytest.approx(1.5 / 3.5)
    # frames 500, 1000 | 1500, 2000: two bins of two episodes
    assert [(b["episodes"], b["successes"], b["mean_reward"]) for b in report["bins"]] == [(2, 1, 2.0), (2, 1, 3.0)]


def test_ties_count_half_and_one_class_gives_no_auroc(tmp_path):
    tied = summarize(train_episodes(_run(tmp_path / "tied", [2.0, 2.0, 5.0], [1, 0, 1])), bin_frames=10000)
    assert tied["auroc"] == pytest.approx(0.75)  # (0.5 + 1) / 2 pairs
    none = summarize(train_episodes(_run(tmp_path / "none", [1.0, 2.0], [0, 0])), bin_frames=10000)
    assert none["successes"] == 0 and none["auroc"] is None and none["ratio"] is None


def test_cli_labels_and_refusals(tmp_path, capsys):
    good = _run(tmp_path / "good", [5.0, 1.0, 6.0], [1, 0, 1])
    assert main([f"{good}=mine", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mine"]["auroc"] == 1.0
    averaged = _run(tmp_path / "two_seeds", [1.0], [0.5], seeds=(0, 1))
    assert main([str(averaged)]) == 2
    assert "averages 2 episodes" in capsys.readouterr().err
    assert main([str(tmp_path / "missing")]) == 2
    assert "no config.json" in capsys.readouterr().err
    assert main([f"{good}=x", f"{good}=x"]) == 2
    assert "two runs are labelled 'x'" in capsys.readouterr().err
