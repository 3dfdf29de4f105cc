import json

from experiments import task_table


def _write(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_later_rows_replace_earlier_ones_and_missing_tasks_show_a_dash(tmp_path, capsys):
    row = {"task": "reach-v3", "physics": "native", "expert_ours": 0.5, "expert_metaworld": 1.0,
           "reset_obs_error": 2e-2, "hand_error_mm": 7.0, "passed": False}
    old = _write(tmp_path / "old.jsonl", [row, {"summary": True, "checked": 1}])
    new = _write(tmp_path / "new.jsonl", [row | {"expert_ours": 1.0, "reset_obs_error": 1e-7, "passed": True},
                                           {"task": "push-v3", "expert_ours": 0.9, "expert_metaworld": 1.0,
                                            "reset_obs_error": 1e-6, "hand_error_mm": 0.1, "passed": True}])
    bench = _write(tmp_path / "bench.jsonl", [{"task": "reach-v3", "backend": "native", "ours_steps_per_s": 12345.6,
                                               "ratio": 4.26}, {"task": "push-v3", "backend": "native",
                                                                "error": "RuntimeError: boom"}])
    assert task_table.main(["--check", str(old), str(new), "--bench", str(bench)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 + 50 and "jax expert ours / MW" in lines[0] and "native env steps/s" in lines[0]
    reach = next(line for line in lines if line.startswith("| reach-v3 "))
    assert reach == "| reach-v3 | - | - | - | - | 1.00 / 1.00 | 1.0e-07 | 7.00 | yes | 12,346 | 4.3 |"
    push = next(line for line in lines if line.startswith("| push-v3 "))  # no physics key: the check's old default
    assert push.startswith("| push-v3 | 0.90 / 1.00 | 1.0e-06 | 0.10 | yes | - | - | - | - | RuntimeError: boom")


def test_a_missing_file_is_named(tmp_path, capsys):
    assert task_table.main(["--check", str(tmp_path / "nope.jsonl")]) == 2
    assert "nope.jsonl" in capsys.readouterr().err
