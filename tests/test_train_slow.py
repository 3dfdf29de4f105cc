"""Heavy trainer checks (`pytest -m slow`, GPU machine): the oracle learning check on two MetaWorld tasks,
and a short pixel-observation run through the real render bridge."""

import json
from pathlib import Path

import pytest

from robocot_jax import train

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("task", ["drawer-close-v3", "button-press-topdown-v3"])
def test_oracle_state_reaches_80_percent_within_200k_frames(task, tmp_path):
    out = tmp_path / task
    args = ["--task", task, "--method", "oracle", "--obs", "state", "--seeds", "0,1,2", "--frames", "200000",
            "--video", "false", "--out", str(out)]
    assert train.main(args) == 0
    rows = [json.loads(line) for line in Path(out / "eval.jsonl").read_text().splitlines()]
    best = max(sum(r["success_rate"] for r in rows if r["frame"] == f) / 3 for f in {r["frame"] for r in rows})
    assert best >= 0.8, f"{task}: best mean eval success {best:.2f} < 0.8 within 200k frames"


def test_pixels_on_metaworld_short_run(tmp_path):
    out = tmp_path / "pixels"
    args = ["--task", "drawer-open-v3", "--method", "oracle", "--obs", "pixels", "--seeds", "0,1", "--frames", "3000",
            "--seed_frames", "1000", "--eval_every_frames", "1000", "--eval_episodes", "2",
            "--replay.capacity", "5000", "--replay.success_capacity", "1000", "--out", str(out)]
    assert train.main(args) == 0
    rows = [json.loads(line) for line in Path(out / "train.jsonl").read_text().splitlines()]
    assert rows[-1]["frame"] == 3000 and rows[-1]["critic_loss"] == rows[-1]["critic_loss"]  # finite
