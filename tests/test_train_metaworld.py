"""`python -m robocot_jax.train` on a real MetaWorld task with the default physics (`auto`: native C MuJoCo on
a CPU): two vmapped seeds x two envs through collection, updates and evaluation; the resolved backend is
recorded in config.json and the seeds see different episodes."""

import json

from robocot_jax import train
from robocot_jax.envs.physics import resolve_backend

TINY_METAWORLD = [
    "--task", "button-press-topdown-v3", "--method", "oracle", "--obs", "state", "--seeds", "0,1",
    "--envs_per_seed", "2", "--frames", "128", "--episode_frames", "32", "--seed_frames", "64",
    "--eval_every_frames", "128", "--eval_episodes", "2", "--eval_envs", "2", "--checkpoint_every_frames", "128",
    "--video", "false", "--agent.hidden_dim", "32", "--agent.feature_dim", "16", "--agent.batch_size", "16",
    "--agent.bc_batch_size", "16", "--replay.capacity", "256", "--replay.success_capacity", "64",
]


def test_metaworld_run_on_default_physics(tmp_path):
    out = tmp_path / "run"
    assert train.main(TINY_METAWORLD + ["--out", str(out)]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["physics"] == resolve_backend("auto") != "auto"
    evals = [json.loads(line) for line in (out / "eval.jsonl").read_text().splitlines()]
    assert sorted({(r["frame"], r["seed"]) for r in evals}) == [(0, 0), (0, 1), (128, 0), (128, 1)]
    final = {r["seed"]: r["return"] for r in evals if r["frame"] == 128}
    assert final[0] != final[1]  # no key shared across seeds
    rows = [json.loads(line) for line in (out / "train.jsonl").read_text().splitlines()]
    assert rows[-1]["frame"] == 128 and "critic_loss" in rows[-1]
