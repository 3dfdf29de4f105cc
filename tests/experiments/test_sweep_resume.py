"""The sweep's run states and resumability on the fake env: a run with a checkpoint short of its target
continues through `train --resume` (no restart, no duplicated rows), a finished run is skipped, and the
results table has every seed's evals with the final one marked."""

import json
from pathlib import Path

from experiments import results, sweep
from robocot_jax import train

TINY = {"frames": 800, "episode_frames": 40, "seed_frames": 320, "eval_every_frames": 400, "eval_episodes": 2,
        "checkpoint_every_frames": 400, "success_min_steps": 1, "agent.hidden_dim": 32, "agent.feature_dim": 16,
        "agent.batch_size": 16, "agent.bc_batch_size": 16, "replay.capacity": 800, "replay.success_capacity": 200,
        "video": False, "obs": "state"}


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_run_status_from_the_folder(tmp_path):
    assert results.run_status(tmp_path, 800, (0, 1)) == "new"
    (tmp_path / "checkpoints" / "400").mkdir(parents=True)
    rows = [{"frame": f, "seed": s, "success_rate": 0.0, "return": 0.0} for f in (0, 400) for s in (0, 1)]
    (tmp_path / "eval.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert results.run_status(tmp_path, 800, (0, 1)) == "interrupted"
    with (tmp_path / "eval.jsonl").open("a") as f:
        f.write(json.dumps({"frame": 800, "seed": 0, "success_rate": 1.0, "return": 1.0}) + "\n")
    assert results.run_status(tmp_path, 800, (0, 1)) == "interrupted"  # seed 1 has not reached 800
    with (tmp_path / "eval.jsonl").open("a") as f:
        f.write(json.dumps({"frame": 800, "seed": 1, "success_rate": 0.5, "return": 1.0}) + "\n")
    assert results.run_status(tmp_path, 800, (0, 1)) == "finished"


def test_interrupted_run_resumes_then_finished_run_is_skipped(tmp_path, capsys):
    config = {"name": "tiny", "about": "test", "tasks": ["fake-reach"], "seeds": "0,1", "base": TINY,
              "methods": {"oracle": {}}, "variants": {"v": {}}}
    path, out = tmp_path / "tiny.json", tmp_path / "sweep"
    path.write_text(json.dumps(config))
    run_dir = out / "fake-reach" / "oracle" / "v"
    # an interrupted run: the same run stopped at frame 400 with its checkpoint (as after a kill)
    (spec,) = sweep.expand(sweep.load_config(path), out)
    assert train.main(spec.train_flags() + ["--frames", "400", "--out", str(run_dir)]) == 0
    assert results.run_status(run_dir, 800, (0, 1)) == "interrupted"
    first_rows = _jsonl(run_dir / "train.jsonl")

    assert sweep.main([str(path), "--out", str(out)]) == 0
    (attempt,) = results.attempts(run_dir)
    assert attempt["mode"] == "resume" and attempt["rc"] == 0 and "--resume" in attempt["command"]
    assert "resumed" in (run_dir / "train.log").read_text()
    evals = _jsonl(run_dir / "eval.jsonl")
    assert sorted((r["seed"], r["frame"]) for r in evals) == [(s, f) for s in (0, 1) for f in (0, 400, 800)]
    train_rows = _jsonl(run_dir / "train.jsonl")
    assert train_rows[: len(first_rows)] == first_rows  # continued, not restarted
    assert [r["frame"] for r in train_rows] == sorted({r["frame"] for r in train_rows})

    capsys.readouterr()
    assert sweep.main([str(path), "--out", str(out)]) == 0
    assert "[finished -> skip] fake-reach/oracle/v" in capsys.readouterr().out
    assert len(results.attempts(run_dir)) == 1  # nothing launched

    table = results.read_table(out / "results.csv")
    assert len(table) == 6 and {r["status"] for r in table} == {"finished"}
    finals = sorted((r["seed"], r["frame"]) for r in table if r["is_final"])
    assert finals == [(0, 800), (1, 800)]
    row = table[0]
    assert (row["encoder"], row["judge"], row["frames_target"], row["self_imitation"]) == \
        ("none (MetaWorld dense reward)", "gt", 800, True)
    assert row["wall_s"] > 0 and row["frames_per_s"] > 0


def test_time_limit_starts_nothing_more_and_still_writes_the_table(tmp_path, capsys):
    config = {"name": "tiny", "about": "test", "tasks": ["fake-reach"], "seeds": "0,1", "base": TINY,
              "methods": {"oracle": {}, "robocot": {}}, "variants": {"v": {}}}
    path, out = tmp_path / "tiny.json", tmp_path / "sweep"
    path.write_text(json.dumps(config))
    assert sweep.main([str(path), "--out", str(out), "--time-limit", "1e-9"]) == 1  # runs left unfinished
    assert capsys.readouterr().out.count("[time limit] not started") == 2
    table = results.read_table(out / "results.csv")
    assert len(table) == 4 and {r["status"] for r in table} == {"missing"} and {r["frame"] for r in table} == {None}
    (out / "results.csv").unlink()
    assert sweep.main([str(path), "--out", str(out), "--table-only"]) == 0  # rebuilt from the folders, nothing run
    assert len(results.read_table(out / "results.csv")) == 4 and not (out / "fake-reach").exists()
