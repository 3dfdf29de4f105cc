"""The train CLI under bad input and faults, and the outputs a run leaves: a used folder is never mixed into, bad
values are one line (exit 2) with nothing written, a damaged checkpoint is skipped, a NaN stop keeps the last finite
checkpoint, TensorBoard has one stream per log, and the end of a run says where everything is."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from test_train import TINY, _rows

from robocot_jax import train

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "planner"))
from planner_testkit import Reply, ScriptedVLMServer  # noqa: E402 -- the loopback chat-completions server
FRAMES_800 = [a if a != "2400" else "800" for a in TINY]


def cli(*args: str, timeout: int = 900) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "robocot_jax.train", *args], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=timeout)


def snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()} if folder.exists() else {}


def one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    return lines[0]


def tb_tags(folder: Path) -> dict[str, set[int]]:
    """{tag: steps} of the scalars in the one event file under `folder` (TFRecord framing, tensorboardX's protos)."""
    from tensorboardX.proto.event_pb2 import Event

    (path,) = folder.glob("events.out.tfevents.*")
    data, tags, at = path.read_bytes(), {}, 0
    while at < len(data):
        (length,) = struct.unpack("<Q", data[at:at + 8])
        event = Event.FromString(data[at + 12:at + 12 + length])
        at += 12 + length + 4
        for value in event.summary.value:
            tags.setdefault(value.tag, set()).add(event.step)
    return tags


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A tiny run of 800 frames through the CLI (checkpoints at 400 and 800), with what it printed."""
    out = tmp_path_factory.mktemp("runs") / "finished"
    result = cli(*FRAMES_800, "--out", str(out))
    assert result.returncode == 0, result.stderr[-3000:]
    return out, result


def test_the_end_of_a_run_says_what_it_made_and_where(finished):
    out, result = finished
    assert "Failed to import" not in result.stdout + result.stderr  # warp is not used: no word of it
    assert "  seed  final eval success" in result.stdout
    assert f"curve        {out / 'success_curve.png'}" in result.stdout
    assert f"checkpoints  {out / 'checkpoints'} (frames [400, 800]" in result.stdout
    assert "fps=" not in result.stderr  # one rate on the progress bar: tqdm's own
    videos = sorted((out / "videos").iterdir())
    assert [v.name for v in videos] == ["eval_00000000.mp4", "eval_00000400.mp4", "eval_00000800.mp4"]
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(videos[-1]))
    assert next(reader)["size"] == (256, 256)  # a size people can watch, whatever the reward frames' size
    reader.close()


def test_tensorboard_keeps_one_stream_per_log_and_logs_eval_per_seed(finished):
    out, _ = finished
    assert sorted(p.name for p in (out / "tb").iterdir()) == ["eval", "train"]
    evals = tb_tags(out / "tb" / "eval")
    assert evals["eval/success_rate/seed_0"] == evals["eval/success_rate/seed_1"] == {0, 400, 800}
    assert not any(tag.startswith("eval/seed") for tag in evals)  # the seed is the tag's split, not a scalar
    assert 800 in tb_tags(out / "tb" / "train")["train/critic_loss"]


def test_a_new_run_never_writes_into_a_used_folder(tmp_path, capsys):
    """What a run killed before its first checkpoint leaves: a new run refuses it, and so does --resume; only
    --overwrite starts over (and then nothing of the old run is left, while files that are no run's stay)."""
    out = tmp_path / "killed"
    (out / "videos").mkdir(parents=True)
    (out / "config.json").write_text(json.dumps({"task": "fake-reach"}))
    (out / "train.jsonl").write_text(json.dumps({"frame": 1100}) + "\n")
    (out / "videos" / "eval_00000999.mp4").write_bytes(b"old")
    (out / "notes.txt").write_text("mine")
    before = snapshot(out)
    result = cli(*FRAMES_800, "--out", str(out))
    assert result.returncode == 2 and "--overwrite" in one_error_line(result.stderr)
    assert train.main(["--resume", str(out)]) == 2
    assert "has no checkpoint (it ended at frame 1100 before its first)" in one_error_line(capsys.readouterr().err)
    assert snapshot(out) == before
    short = [a if a != "800" else "80" for a in FRAMES_800]
    assert train.main([*short, "--out", str(out), "--overwrite", "--video", "false"]) == 0
    assert [r["frame"] for r in _rows(out / "train.jsonl")] == [40, 80]
    assert not (out / "videos" / "eval_00000999.mp4").exists()  # by name: checkpoint files have random hex names
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("flags, named", [
    (["--task", "hammer-v9"], "--task 'hammer-v9' is not a registered task; registered:"),
    (["--method", "robocot", "--encoder", "/no/such/encoder"], "--encoder '/no/such/encoder': no such folder"),
    (["--episode_frames", "-100"], "episode_frames must be >= 0"),
])
def test_bad_values_are_one_line_through_the_cli(tmp_path, flags, named):
    out = tmp_path / "run"
    result = cli(*FRAMES_800, *flags, "--out", str(out), timeout=300)
    assert result.returncode == 2 and named in one_error_line(result.stderr) and not out.exists()


def test_bad_values_and_folders_write_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    bad_encoder = tmp_path / "encoder"
    bad_encoder.mkdir()
    (bad_encoder / "config.json").write_text("{not json")
    no_ckpt = tmp_path / "no_ckpt"
    no_ckpt.mkdir()
    (no_ckpt / "config.json").write_text("{}")
    cases = [
        (["--resume", str(tmp_path / "missing")], "no such folder"),
        (["--resume", str(no_ckpt)], "has no checkpoint"),
        ([*FRAMES_800, "--out", str(out), "--method", "robocot", "--encoder", str(bad_encoder)],
         f"{bad_encoder / 'config.json'} is not valid JSON"),
        ([*FRAMES_800, "--out", str(out), "--method", "clip", "--encoder", "clip"], "clip weights missing"),
        ([*FRAMES_800, "--out", str(out), "--replay.capacity", "0"], "replay.capacity must be >= 1; got 0"),
        ([*FRAMES_800, "--out", str(out), "--agent.batch_size", "0"], "agent.batch_size must be >= 1; got 0"),
        ([*FRAMES_800, "--out", str(out), "--agent.lr", "nan"], "agent.lr must be a finite number > 0"),
        ([*FRAMES_800, "--out", str(out), "--frames", "1.5"], "--frames must be int; got '1.5'"),
        ([*FRAMES_800, "--out", str(out), "--replay.capacity", "10"],  # checked when the run is built
         "replay.capacity must hold at least one episode (20 agent steps); got 10"),
    ]
    before = snapshot(no_ckpt)
    for argv, named in cases:
        assert train.main(argv) == 2, argv
        assert named in one_error_line(capsys.readouterr().err), argv
        assert not out.exists(), argv
    assert snapshot(no_ckpt) == before


def test_shipped_encoder_folders_are_encoders_of_train():
    """`--encoder stall_v6` (a folder under assets/encoders) is accepted, as the evaluation CLI accepts it."""
    from robocot_jax.config import TrainConfig, validate
    from robocot_jax.training import wiring

    wiring.check_inputs(validate(TrainConfig(task="fake-reach", encoder="stall_v6")))
    encoder, _, description = wiring.load_reward_encoder("stall_v6", None)
    assert "assets/encoders/stall_v6" in description and encoder.num_frames >= 1


def _damage(step_dir: Path) -> None:
    biggest = max((p for p in step_dir.rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    biggest.write_bytes(biggest.read_bytes()[: biggest.stat().st_size // 2])


def test_resume_skips_a_damaged_checkpoint_and_reproduces_the_run(finished, tmp_path, capsys):
    source, _ = finished
    out = tmp_path / "damaged"
    shutil.copytree(source, out)
    _damage(out / "checkpoints" / "800")
    assert train.main(["--resume", str(out)]) == 0
    err = capsys.readouterr().err
    assert "checkpoint 800" in err and "does not read back" in err and "frame 400" in err
    assert (out / "corrupt_checkpoints" / "800").is_dir()  # kept aside, not deleted
    assert _rows(out / "eval.jsonl") == _rows(source / "eval.jsonl")
    assert _rows(out / "train.jsonl") == _rows(source / "train.jsonl")
    assert json.loads((out / "environment.jsonl").read_text().splitlines()[-1])["from_checkpoint"] == 400

    every = tmp_path / "all_damaged"
    shutil.copytree(source, every)
    for step in ("400", "800"):
        _damage(every / "checkpoints" / step)
    before = snapshot(every)
    assert train.main(["--resume", str(every)]) == 2
    assert "reads back" in one_error_line(capsys.readouterr().err)
    assert snapshot(every) == before  # config.json and the rest as they were


def test_a_nan_stop_keeps_the_last_finite_checkpoint_and_a_resume_may_change_the_lr(tmp_path, capsys):
    """lr 1e30 diverges at the first updates (frame 800); the checkpoint at 400 (seed phase) is kept under
    keep_checkpoints 1, a resume unchanged stops again without pushing it out, one with a sane lr goes on."""
    out = tmp_path / "nan"
    args = [*FRAMES_800, "--seed_frames", "800", "--keep_checkpoints", "1", "--video", "false", "--out", str(out)]
    assert train.main([*args, "--agent.lr", "1e30"]) == 3
    assert "non-finite" in capsys.readouterr().err
    stop = json.loads((out / "stopped.json").read_text())
    assert (stop["kind"], stop["frame"], stop["resume_from_checkpoint"]) == ("non-finite", 800, 400)
    assert sorted(p.name for p in (out / "checkpoints").iterdir() if p.name.isdigit()) == ["400"]
    assert train.main(["--resume", str(out)]) == 3  # the same settings diverge again ...
    assert sorted(p.name for p in (out / "checkpoints").iterdir() if p.name.isdigit()) == ["400"]  # ... keeping 400
    assert train.main(["--resume", str(out), "--agent.hidden_dim", "64"]) == 2  # shapes stay refused after a stop
    assert "agent.lr" in capsys.readouterr().err
    assert train.main(["--resume", str(out), "--agent.lr", "1e-4"]) == 0
    assert not (out / "stopped.json").exists()
    assert json.loads((out / "config.json").read_text())["agent"]["lr"] == 1e-4
    record = json.loads((out / "environment.jsonl").read_text().splitlines()[-1])
    assert record["changed"] == {"agent.lr": [1e30, 1e-4]} and record["after_stop"]["frame"] == 800
    assert record["from_checkpoint"] == 400 and _rows(out / "train.jsonl")[-1]["frame"] == 800


@pytest.fixture
def vlm_endpoint(tmp_path, monkeypatch):
    """A loopback VLM server as the train CLI's endpoint, its answers cached in a temporary folder."""
    from robocot_jax.planner import answers

    server = ScriptedVLMServer().start()
    monkeypatch.setenv("ROBOCOT_VLM_BASE_URL", server.base_url)
    monkeypatch.setenv("ROBOCOT_VLM_API_KEY", "sk-test")
    monkeypatch.setattr(answers, "cache_dir", lambda: tmp_path / "cache")
    yield server
    server.stop()


VLM = ["--judge", "vlm", "--vlm_max_retries", "0", "--vlm_requests_per_minute", "0", "--vlm_timeout_s", "5"]


def test_a_vlm_judge_that_cannot_answer_is_refused_before_the_run(vlm_endpoint, tmp_path, capsys):
    vlm_endpoint.rule = lambda request: Reply(status=503, raw=b'{"error": "overloaded"}')
    out = tmp_path / "run"
    assert train.main([*FRAMES_800, *VLM, "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "the VLM endpoint does not answer" in line and "HTTP 503" in line and not out.exists()


def test_vlm_fallbacks_are_counted_and_a_judge_that_stops_working_stops_the_run(vlm_endpoint, tmp_path, capsys):
    """Judge request 3 fails (one episode of the second iteration falls back to gt), then from request 10 on all
    fail: the run stops at frame 200 with a checkpoint there; once the endpoint answers, --resume goes on."""
    asked, down, lock = [], [True], threading.Lock()

    def rule(request):
        if not request.images():
            return Reply("1")  # the start's probe (text only)
        with lock:  # an iteration's two requests come in parallel
            asked.append(1)
            n = len(asked)
        failing = n == 4 or (down[0] and n > 10)
        return Reply(status=500, raw=b"{}") if failing else Reply("1" if n % 2 else "0")

    vlm_endpoint.rule = rule
    out = tmp_path / "run"
    short = [a if a != "800" else "400" for a in FRAMES_800]
    assert train.main([*short, *VLM, "--video", "false", "--out", str(out)]) == 3
    assert "the vlm judge failed on all 2 episodes" in capsys.readouterr().err
    stop = json.loads((out / "stopped.json").read_text())
    assert (stop["kind"], stop["frame"], stop["resume_from_checkpoint"]) == ("judge", 200, 200)
    assert (out / "checkpoints" / "200").is_dir()
    down[0] = False
    assert train.main(["--resume", str(out)]) == 0
    assert "vlm judge: 1 of 20 episodes fell back to the gt judge" in capsys.readouterr().out
    rows = _rows(out / "train.jsonl")
    assert [r["frame"] for r in rows if r["judge_fallbacks"]] == [80] and rows[-1]["frame"] == 400


def test_bench_env_refuses_an_unknown_task_in_one_line():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    bad = subprocess.run([sys.executable, "-m", "robocot_jax.bench", "env", "--tasks", "drawer-opne-v3"], cwd=REPO,
                         env=env, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "'drawer-opne-v3'" in one_error_line(bad.stderr) and not bad.stdout


def test_bench_env_rows_come_under_a_header(monkeypatch, capsys):
    from robocot_jax import bench
    from robocot_jax.benchmarks import env as env_bench

    monkeypatch.setattr(env_bench, "metaworld_steps_per_second", lambda name, steps: 100.0)  # made-up timings:
    monkeypatch.setattr(env_bench, "ours_steps_per_second",  # the table's form is under test, not the env
                        lambda name, batch, steps, repeats, backend, colliders: {"steps_per_s": 250.0, "compile_s": 1.0})
    assert bench.main(["env", "--tasks", "drawer-open-v3", "--batch", "1", "4", "--backend", "native"]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert lines[0] == env_bench.HEADER and [line.split()[:3] for line in lines[1:3]] == [
        ["drawer-open-v3", "native", "1"], ["drawer-open-v3", "native", "4"]]
    assert lines[1].split()[3:6] == ["250.0", "100.0", "2.500"] and "timing MetaWorld's own drawer-open-v3" in err


@pytest.mark.slow
def test_bench_env_announces_its_compile_on_a_real_run():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    good = subprocess.run([sys.executable, "-m", "robocot_jax.bench", "env", "--tasks", "drawer-open-v3", "--batch",
                           "1", "--steps", "2", "--repeats", "1", "--metaworld-steps", "5", "--backend", "native"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert good.returncode == 0, good.stderr[-2000:]
    from robocot_jax.benchmarks.env import HEADER

    assert good.stdout.splitlines()[0] == HEADER
    assert "bench env: compiling drawer-open-v3 on native physics, 1 env(s) x 2 steps" in good.stderr


def test_help_gives_each_flag_its_meaning_default_and_allowed_values():
    text = " ".join(train.build_parser().format_help().split())
    assert "--agent.lr FLOAT Adam learning rate of actor, critic and encoder (default: 0.0001)" in text
    assert "one of: robocot, roboclip, clip, liv, oracle)" in text and "--reward.window INT W frames" in text
    assert "--replay.capacity INT transitions (agent steps) per seed in the main buffer (default: 150000)" in text
