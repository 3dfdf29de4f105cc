import json

import pytest

from experiments import expert_success


def test_expert_success_rows_are_consistent_and_bad_tasks_are_named(tmp_path, capsys):
    out = tmp_path / "survey.json"
    assert expert_success.main(["--tasks", "reach-v3,handle-press-v3", "--episodes", "1", "--steps", "60",
                                "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert set(report["tasks"]) == {"reach-v3", "handle-press-v3"} and report["config"]["steps"] == 60
    for rows in report["tasks"].values():
        (row,) = rows
        assert 0.0 <= row["held_fraction"] <= 1.0
        assert row["ever"] == (row["held_fraction"] > 0) and (not row["last"] or row["ever"])
        assert (row["first_frame"] is None) == (not row["ever"])
    assert report["held_in_every_episode"] == sorted(t for t, (r,) in report["tasks"].items() if r["last"])
    with pytest.raises(SystemExit):
        expert_success.main(["--tasks", "drawer-opn-v3"])
    assert "drawer-opn-v3" in capsys.readouterr().err
