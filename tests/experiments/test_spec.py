"""Sweep config expansion: every shipped config expands and validates, one run per (task, method, variant)
with all seeds, override precedence, clear errors, and the quick profile's dry run."""

import json
from pathlib import Path

import pytest

from experiments import sweep
from experiments.spec import expand, load_config, parse_set

CONFIGS = sorted((Path(__file__).resolve().parents[2] / "experiments" / "configs").glob("*.json"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_every_shipped_config_expands(path, tmp_path):
    data = load_config(path)
    runs = expand(data, tmp_path)
    tasks = 10 if data["tasks"] == "paper10" else len(data["tasks"])
    assert len(runs) == tasks * len(data["methods"]) * len(data["variants"])
    assert len({r.run_dir for r in runs}) == len(runs)
    for r in runs:
        assert r.config.seeds == r.seeds and r.config.method == r.method and r.config.out == str(r.run_dir)


def test_main_comparison_matches_the_paper_setting(tmp_path):
    runs = expand(load_config(CONFIGS[[p.stem for p in CONFIGS].index("main")]), tmp_path)
    assert {r.method for r in runs} == {"robocot", "roboclip", "clip", "liv"}
    for r in runs:
        c = r.config
        assert (c.frames, c.eval_every_frames, c.eval_episodes, c.seeds) == (1_100_000, 20_000, 20, (0, 1, 2))
        assert (c.agent.bc_weight > 0) == (r.method == "robocot")  # only RoboCoT self-imitates in Fig. main
        assert c.reward.method == r.method


def _config(**changes):
    data = {"name": "t", "about": "", "tasks": ["fake-reach"], "seeds": "0,1", "base": {"frames": 800, "agent.lr": 1e-3},
            "methods": {"oracle": {"agent.lr": 2e-3}, "robocot": {}},
            "variants": {"a": {}, "b": {"agent.lr": 3e-3, "reward.use_failure_prompts": False}}}
    return {**data, **changes}


def test_override_precedence_and_flags(tmp_path):
    runs = {r.run_id: r for r in expand(_config(), tmp_path, extra=parse_set(["frames=1600"]))}
    assert runs["fake-reach/robocot/a"].config.agent.lr == 1e-3  # base
    assert runs["fake-reach/oracle/a"].config.agent.lr == 2e-3  # method over base
    assert runs["fake-reach/oracle/b"].config.agent.lr == 3e-3  # variant over method
    assert not runs["fake-reach/robocot/b"].config.reward.use_failure_prompts
    assert all(r.config.frames == 1600 for r in runs.values())  # --set over everything
    flags = runs["fake-reach/robocot/b"].train_flags()
    assert flags[flags.index("--seeds") + 1] == "0,1" and "--reward.use_failure_prompts" in flags
    assert flags[flags.index("--reward.use_failure_prompts") + 1] == "false"
    only = expand(_config(), tmp_path, methods=["oracle"], variants=["b"])
    assert [r.run_id for r in only] == ["fake-reach/oracle/b"]


@pytest.mark.parametrize("changes, message", [
    ({"base": {"agent.nosuch": 1}}, "unknown trainer flags"),
    ({"base": {"judge": "oracle"}}, "judge must be one of"),
    ({"base": {"seeds": "0"}}, "may not set"),
    ({"tasks": ["drawer-opne-v3"]}, "unknown tasks"),
    ({"seeds": "0,0"}, "distinct"),
])
def test_bad_overrides_are_clear_errors(tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        expand(_config(**changes), tmp_path)


def test_bad_config_shape_and_filters(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({**_config(), "extra": 1}))
    with pytest.raises(ValueError, match="unknown keys"):
        load_config(path)
    with pytest.raises(ValueError, match="not in this config"):
        expand(_config(), tmp_path, methods=["liv"])
    assert sweep.main([str(tmp_path / "missing.json"), "--dry-run"]) == 2


def test_quick_profile_dry_run(tmp_path, capsys):
    quick = CONFIGS[[p.stem for p in CONFIGS].index("quick")]
    assert sweep.main([str(quick), "--dry-run", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "6 runs in 'quick': 0 finished, 6 to run" in out
    assert out.count("-m robocot_jax.train --task drawer-open-v3") == 3 and out.count("--task fake-reach") == 3
    assert not any(tmp_path.iterdir())  # a dry run writes nothing
