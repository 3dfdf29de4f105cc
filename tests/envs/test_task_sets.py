"""Task sets by MetaWorld's names (mt10, mt50, paper10), task-list parsing, the unknown-task error, and the
per-task backend table (`envs.tasks`), the README's task table, and that every registered task has a reward parity
test: fast, nothing is stepped."""

from __future__ import annotations

import json
import pathlib

import pytest

from robocot_jax import bench, envs
from robocot_jax.envs import tasks
from robocot_jax.envs.metaworld import check


def test_sets_are_metaworlds_own():
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS, MT10_V3

    assert list(tasks.MT10) == list(MT10_V3)
    assert list(tasks.MT50) == list(ALL_V3_ENVIRONMENTS) and len(set(tasks.MT50)) == 50
    assert set(tasks.PAPER10) <= set(tasks.MT50) and set(tasks.TASKS) <= set(tasks.MT50)
    assert tasks.resolve_tasks("mt10") == list(MT10_V3)
    assert tasks.resolve_tasks("all") == sorted(tasks.TASKS)
    assert tasks.resolve_tasks("reach-v3, push-v3") == ["reach-v3", "push-v3"]


@pytest.mark.parametrize("bad", ["drawer-opne-v3", "reach-v3,pusj-v3", ","])
def test_unknown_task_is_one_line_naming_it_the_registered_tasks_and_the_sets(bad):
    with pytest.raises(ValueError) as err:
        tasks.resolve_tasks(bad)
    message = str(err.value)
    assert "\n" not in message and "is not a MetaWorld v3 task" in message
    assert repr(bad.split(",")[-1].strip() or bad) in message
    assert "drawer-open-v3" in message and "mt10, mt50, paper10" in message
    with pytest.raises(ValueError, match="'drawer-opne-v3' is not a MetaWorld v3 task; registered: "):
        tasks.get_task("drawer-opne-v3")


def test_check_and_bench_refuse_an_unknown_task_with_exit_code_2(capsys):
    assert check.main(["--tasks", "drawer-opne-v3"]) == 2
    assert bench.main(["env", "--tasks", "drawer-opne-v3"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and all("'drawer-opne-v3' is not a MetaWorld v3 task" in line for line in lines), lines


def test_set_members_not_registered_are_reported(monkeypatch, capsys):
    monkeypatch.delitem(tasks.TASKS, "reach-v3")
    assert "not registered yet" in tasks.unknown_task_message("reach-v3")
    assert tasks.resolve_tasks("mt10")[0] == "reach-v3"  # kept, for the caller to report
    assert check.main(["--tasks", "reach-v3", "--json"]) == 0
    assert '"status": "not registered"' in capsys.readouterr().out
    assert bench.main(["env", "--tasks", "reach-v3"]) == 0
    assert "reach-v3: not registered" in capsys.readouterr().out


def test_a_backend_a_task_cannot_run_is_refused_in_one_line(monkeypatch, capsys):
    assert tasks.backends("reach-v3") == envs.physics.BACKENDS  # reach runs everywhere; stick-pull/push do not
    monkeypatch.setitem(tasks.UNSUPPORTED_BACKENDS, "reach-v3", {"jax": "MJX has no cylinder-box contact"})
    assert tasks.backends("reach-v3") == ("warp", "native")
    with pytest.raises(ValueError) as err:
        envs.make("reach-v3", backend="jax")
    assert str(err.value) == ("task 'reach-v3' does not run on physics backend 'jax': MJX has no cylinder-box "
                              "contact; it runs on: warp, native")
    assert check.main(["--tasks", "reach-v3", "--physics", "jax", "--json"]) == 0
    assert '"status": "not run on jax"' in capsys.readouterr().out


def test_sweep_configs_and_the_corpus_take_the_sets():
    from experiments.spec import config_tasks
    from robocot_jax.pretraining.corpus import resolve_tasks as corpus_tasks

    assert config_tasks("mt10") == list(tasks.MT10) and len(config_tasks("mt50")) == 50
    assert corpus_tasks("mt10") == tasks.MT10
    with pytest.raises(ValueError, match="a task set \\(mt10, mt50, paper10\\)"):
        config_tasks("mt11")


def test_readme_task_table_is_the_registrys():
    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    table = tasks.task_table()
    assert table.count("\n| `") == len(tasks.TASKS) == 50
    assert table in readme, ("README.md's task table differs from the registry: replace it with the output of "
                             "python -c 'from robocot_jax.envs.tasks import task_table; print(task_table())'")


def test_every_registered_task_has_a_reward_parity_test():
    """Each task is in one parity module's TASKS (its reward/success/info test runs on >= 100 MetaWorld states)."""
    import test_tasks_grasping
    import test_tasks_more
    import test_tasks_pick_peg_stick_sweep
    import test_tasks_pushing

    modules = (test_tasks_grasping, test_tasks_more, test_tasks_pick_peg_stick_sweep, test_tasks_pushing)
    covered = [(name, cls) for module in modules for name, cls in module.TASKS.items()]
    assert sorted(name for name, _ in covered) == sorted(tasks.TASKS)  # each once
    assert all(tasks.TASKS[name] is cls for name, cls in covered)


def test_a_task_that_raises_gets_an_error_row_and_the_others_still_run(monkeypatch, capsys):
    from robocot_jax.benchmarks import env as env_bench

    def fake_check(name, *args):
        if name == "reach-v3":
            raise RuntimeError("warp: kernel compile failed\nsecond line")
        return {"task": name, "expert_ours": 1.0, "expert_metaworld": 1.0, "reset_obs_error": 0.0,
                "hand_error_mm": 0.0, "passed": True, "seconds": 0.0}

    monkeypatch.setattr(check, "check_task", fake_check)
    assert check.main(["--tasks", "reach-v3,push-v3", "--json"]) == 1
    rows = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert rows[0] == {"task": "reach-v3", "physics": "jax", "status": "error", "passed": False,
                       "error": "RuntimeError: warp: kernel compile failed"}
    assert rows[1]["task"] == "push-v3" and rows[1]["passed"]
    assert rows[2]["errors"] == ["reach-v3"] and rows[2]["checked"] == 2 and rows[2]["passed"] == 1

    def fake_ours(name, batch, *args):
        if name == "reach-v3":
            raise MemoryError("out of memory")
        return {"steps_per_s": 10.0 * batch, "compile_s": 0.0}

    monkeypatch.setattr(env_bench, "ours_steps_per_second", fake_ours)
    monkeypatch.setattr(env_bench, "metaworld_steps_per_second", lambda name, steps: 5.0)
    assert bench.main(["env", "--tasks", "reach-v3,push-v3", "--batch", "2", "--json"]) == 1
    rows = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert rows[0] == {"task": "reach-v3", "backend": "jax", "batch": 2, "status": "error",
                       "error": "MemoryError: out of memory"}
    assert rows[1]["task"] == "push-v3" and rows[1]["ratio"] == 4.0
