"""The report on a synthetic results table: the numbers in report.md (mean ± std over seeds, the
average over tasks, the RoboCoT / RoboCLIP ratio), the encoder/split/judge columns, and the figures."""

import csv

import pytest

from experiments import report
from experiments.results import COLUMNS

# final success per (task, method): three seeds each
FINALS = {("drawer-open-v3", "robocot"): [0.5, 0.7, 0.9], ("drawer-open-v3", "roboclip"): [0.1, 0.2, 0.3],
          ("door-open-v3", "robocot"): [0.5, 0.5, 0.5], ("door-open-v3", "roboclip"): [0.2, 0.2, 0.2]}
ENCODERS = {"robocot": ("default", "trained here, split heldout (default)"),
            "roboclip": ("s3d", "RANDOM-INIT (no weights)")}


def _write_results(path, finals=FINALS, status="finished"):
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for (task, method), values in finals.items():
            for seed, final in enumerate(values):
                for frame, success in ((0, 0.0), (10, final / 2), (20, final)):
                    writer.writerow({
                        "sweep": "main", "task": task, "method": method, "variant": "paper", "seed": seed,
                        "frame": frame, "success_rate": success, "return": 1.0, "is_final": frame == 20,
                        "frames_done": 20, "frames_target": 20, "status": status, "wall_s": 5.0,
                        "frames_per_s": 12.0, "obs": "pixels", "encoder": ENCODERS[method][0],
                        "encoder_weights": ENCODERS[method][1], "judge": "gt", "self_imitation": method == "robocot",
                        "run_dir": f"runs/{task}/{method}/paper"})


def test_report_numbers_and_figures(tmp_path):
    _write_results(tmp_path / "results.csv")
    assert report.main([str(tmp_path / "results.csv"), "--out", str(tmp_path / "rep")]) == 0
    text = (tmp_path / "rep" / "report.md").read_text()
    lines = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| ")}
    assert "| 70 ± 16 (n=3) | 20 ± 8 (n=3) |" in lines["drawer-open-v3"]  # mean ± population std over seeds, in %
    assert "| 50 ± 0 (n=3) | 20 ± 0 (n=3) |" in lines["door-open-v3"]
    assert "| 60.0 | 20.0 |" in lines["**average over tasks**"]
    assert "**3.00x** (paper: 5.4x)" in text
    assert "trained here, split heldout (default)" in lines["robocot"] and "| gt |" in lines["robocot"]
    assert lines["robocot"].startswith("| robocot | 0, 1, 2 |")  # each column's seeds
    assert "RANDOM-INIT" in lines["roboclip"] and "| s3d |" in lines["roboclip"]
    for name in ("curves_main.png", "final_main.png"):
        assert (tmp_path / "rep" / name).stat().st_size > 5000


def test_curves_are_mean_and_std_over_seeds():
    rows = [{"task": "t", "method": "m", "variant": "v", "frame": f, "success_rate": s, "is_final": f == 10}
            for f, s in ((0, 0.0), (0, 0.0), (10, 0.2), (10, 0.6))]
    frames, mean, std = report.curves(rows)[("t", "m")]
    assert frames.tolist() == [0, 10] and mean.tolist() == pytest.approx([0.0, 0.4]) and std[1] == pytest.approx(0.2)


def test_unfinished_runs_and_zero_baseline_are_stated(tmp_path):
    finals = {("drawer-open-v3", "robocot"): [0.5], ("drawer-open-v3", "roboclip"): [0.0]}
    _write_results(tmp_path / "results.csv", finals, status="partial")
    assert report.main([str(tmp_path / "results.csv")]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "undefined (RoboCLIP averages 0%" in text and "Not finished (2 run(s)" in text
    assert "| 50 (1 seed) | 0 (1 seed) |" in text  # no "± 0" for a single seed


def test_bad_table_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    assert report.main([str(tmp_path / "x.csv")]) == 2
    assert "missing columns" in capsys.readouterr().err


def test_partial_runs_are_compared_at_the_common_frame():
    rows = [{"task": "t", "method": m, "variant": "v", "seed": 0, "frame": f, "success_rate": s, "is_final": False}
            for m, points in (("robocot", ((0, 0.0), (10, 0.4), (20, 0.9))), ("roboclip", ((0, 0.0), (10, 0.1))))
            for f, s in points]
    assert report.common_frame(rows) == 10
    assert report.final_success(rows) == {("t", "robocot"): [0.4], ("t", "roboclip"): [0.1]}
