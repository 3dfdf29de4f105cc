"""Loose train run folders (not made by a sweep) -> the sweep's results table -> the report."""

import dataclasses

import pytest

from experiments import report, results
from robocot_jax.config import TrainConfig, save_json
from robocot_jax.utils.logging import MetricsLog


def _run_dir(root, name, method, seed, successes, csv_only=False):
    """A train run folder; `csv_only` keeps eval.csv alone, as the copies committed under experiments/results/."""
    run = root / name
    run.mkdir()
    cfg = dataclasses.replace(TrainConfig(), task="button-press-topdown-v3", method=method, seeds=(seed,),
                              frames=40, out=str(run))
    save_json(cfg, run / "config.json")
    log = MetricsLog(run, "eval")
    for i, s in enumerate(successes):
        log.write({"frame": 20 * i, "seed": seed, "success_rate": s, "return": 1.0 + i / 3})
    if csv_only:
        log.jsonl.unlink()
    return run


def test_run_dirs_table_feeds_the_report(tmp_path):
    dirs = [_run_dir(tmp_path, "rc0", "robocot", 0, [0.0, 0.2]),
            _run_dir(tmp_path, "or0", "oracle", 0, [0.0, 0.4, 0.6]),
            _run_dir(tmp_path, "or1", "oracle", 1, [0.0, 0.8, 1.0])]
    out = tmp_path / "table.csv"
    assert results.main([str(d) for d in dirs] + ["--sweep", "loose", "--out", str(out)]) == 0
    rows = results.read_table(out)
    assert {(r["method"], r["seed"]) for r in rows} == {("robocot", 0), ("oracle", 0), ("oracle", 1)}
    status = {r["method"]: r["status"] for r in rows}
    assert status == {"robocot": "partial", "oracle": "finished"}  # robocot stopped at 20 of 40 frames
    assert all(r["wall_s"] is None and r["task"] == "button-press-topdown-v3" for r in rows)
    assert report.main([str(out), "--out", str(tmp_path / "rep")]) == 0
    text = (tmp_path / "rep" / "report.md").read_text()
    line = next(x for x in text.splitlines() if x.startswith("| button-press-topdown-v3"))
    # compared at the last frame every run reached (20): oracle 0.4 and 0.8 -> 60 ± 20 %, robocot 20 %
    assert "60 ± 20 (n=2)" in line and "20 (1 seed)" in line
    assert "| not recorded |" in text  # no sweep recorded a wall time for these runs
    assert (tmp_path / "rep" / "curves_loose.png").stat().st_size > 0


def test_run_dirs_refuse_a_seed_twice_and_a_folder_without_config(tmp_path, capsys):
    a = _run_dir(tmp_path, "a", "oracle", 0, [0.0])
    b = _run_dir(tmp_path, "b", "oracle", 0, [0.5])
    with pytest.raises(ValueError, match="both ran button-press-topdown-v3 oracle seed 0"):
        results.run_dir_specs([a, b], "loose")
    (tmp_path / "empty").mkdir()
    assert results.main([str(tmp_path / "empty"), "--sweep", "x", "--out", str(tmp_path / "t.csv")]) == 2
    assert "has no config.json" in capsys.readouterr().err
    assert not (tmp_path / "t.csv").exists()


def test_run_dir_variants_tell_two_runs_of_a_seed_apart(tmp_path):
    before = _run_dir(tmp_path, "before", "robocot", 0, [0.0, 0.0])
    after = _run_dir(tmp_path, "after", "robocot", 0, [0.0, 0.2])
    plain = _run_dir(tmp_path, "plain", "oracle", 0, [0.0, 0.6])
    out = tmp_path / "table.csv"
    args = [f"{before}=shadows_on", f"{after}=fixed", str(plain), "--sweep", "loose", "--out", str(out)]
    assert results.main(args) == 0
    variants = {(r["method"], r["variant"]) for r in results.read_table(out)}
    assert variants == {("robocot", "shadows_on"), ("robocot", "fixed"), ("oracle", "run")}
    with pytest.raises(ValueError, match="empty variant"):
        results.run_dir_specs([f"{before}="], "loose")
    assert results.split_variant(str(before), "run") == (str(before), "run")  # a real folder is never split


def test_a_copy_with_eval_csv_only_gives_the_same_table(tmp_path):
    full = _run_dir(tmp_path, "full", "oracle", 0, [0.0, 0.35, 1.0])
    copy = _run_dir(tmp_path, "copy", "oracle", 0, [0.0, 0.35, 1.0], csv_only=True)
    assert not (copy / "eval.jsonl").exists()
    assert results.eval_rows(copy) == results.eval_rows(full)
    assert [type(r["frame"]) for r in results.eval_rows(copy)] == [int, int, int]
    tables = []
    for run in (full, copy):
        out = tmp_path / f"{run.name}.csv"
        assert results.main([str(run), "--sweep", "s", "--out", str(out)]) == 0
        tables.append([{k: v for k, v in r.items() if k != "run_dir"} for r in results.read_table(out)])
    assert tables[0] == tables[1] and tables[0][-1]["status"] == "finished"
    assert results.eval_rows(tmp_path / "nothing_here") == []
