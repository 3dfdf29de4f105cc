"""Two `jax.distributed` processes on loopback (127.0.0.1, an ephemeral port), 2 CPU devices each: the
seeds are sharded over all 4 devices of both processes, a seed's training equals the same seed run alone,
and (slow) `python -m robocot_jax.train --distributed` writes its logs and checkpoints once per run.

Each process is this file run as a script in a subprocess; the test bounds their time.
"""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).parent))
from test_train import TINY  # noqa: E402


def _digest(leaves) -> str:
    import hashlib

    return hashlib.sha256(b"".join(np.ascontiguousarray(x).tobytes() for x in leaves)).hexdigest()


def programs_worker() -> None:
    """Seed 2 of [0, 1, 2, 3] over both processes' 4 devices vs seed 2 alone on this process's device."""
    import jax

    from robocot_jax import parallel
    from test_parallel import train_two_iterations

    parallel.initialize_distributed()
    mesh = parallel.SeedMesh.create(4)
    result, _ = train_two_iterations([0, 1, 2, 3], jax.devices())
    alone, _ = train_two_iterations([2], jax.local_devices()[:1])
    print(json.dumps({
        "process": jax.process_index(), "processes": jax.process_count(), "global_devices": len(jax.devices()),
        "local_seeds": mesh.local_seeds([0, 1, 2, 3]),
        "seed2": _digest([np.asarray(x)[2] for x in jax.tree.leaves(result)]),
        "alone": _digest([np.asarray(x)[0] for x in jax.tree.leaves(alone)]),
    }))


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def run_two_processes(args: list[str], timeout: float) -> list[subprocess.CompletedProcess]:
    port = _free_port()
    procs = []
    for process_id in range(2):
        env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "JAX_PLATFORMS": "cpu",
               "PYTHONPATH": str(REPO), "JAX_COORDINATOR_ADDRESS": f"127.0.0.1:{port}", "JAX_NUM_PROCESSES": "2",
               "JAX_PROCESS_ID": str(process_id)}
        procs.append(subprocess.Popen(args, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    results = []
    try:
        for proc in procs:
            out, err = proc.communicate(timeout=timeout)
            results.append(subprocess.CompletedProcess(proc.args, proc.returncode, out, err))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return results


@pytest.mark.slow  # passed by hand (same worker pair, ~5.5 min wall on the shared 2-core CPU: over the CI budget)
def test_two_processes_shard_seeds_and_match_a_lone_seed():
    results = run_two_processes([sys.executable, __file__, "programs"], timeout=420)
    for r in results:
        assert r.returncode == 0, r.stderr[-4000:]
    rows = [json.loads(r.stdout.strip().splitlines()[-1]) for r in results]
    assert [(r["process"], r["processes"], r["global_devices"]) for r in rows] == [(0, 2, 4), (1, 2, 4)]
    assert [r["local_seeds"] for r in rows] == [[0, 1], [2, 3]]
    assert rows[0]["seed2"] == rows[1]["seed2"]  # all-gathered: both processes see seed 2's numbers
    assert rows[1]["seed2"] == rows[1]["alone"], "seed 2 across two processes differs from seed 2 alone"


@pytest.mark.slow
def test_train_cli_distributed_writes_once_and_matches_one_process(tmp_path):
    out = tmp_path / "two_processes"
    args = TINY + ["--frames", "800", "--seeds", "0-3", "--video", "false", "--out", str(out)]
    results = run_two_processes([sys.executable, "-m", "robocot_jax.train", "--distributed", *args], timeout=900)
    for r in results:
        assert r.returncode == 0, r.stderr[-4000:]
    single = tmp_path / "one_process"
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4", "JAX_PLATFORMS": "cpu",
           "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-m", "robocot_jax.train", *args[:-1], str(single)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    rows = lambda path: [{k: v for k, v in json.loads(line).items() if k != "frames_per_s"}  # noqa: E731
                         for line in path.read_text().splitlines()]
    assert rows(out / "eval.jsonl") == rows(single / "eval.jsonl")  # one writer: no duplicated rows
    assert rows(out / "train.jsonl") == rows(single / "train.jsonl")
    assert sorted(p.name for p in (out / "checkpoints").iterdir() if p.name.isdigit()) == ["400", "800"]


if __name__ == "__main__":
    {"programs": programs_worker}[sys.argv[1]]()
