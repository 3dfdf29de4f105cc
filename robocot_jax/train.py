"""`python -m robocot_jax.train`: DrQ-v2 + self-imitation on MetaWorld with all seeds vmapped in one program.

Per iteration (one episode of every env of every seed): jitted rollout scan -> host render + reward model +
success judge -> jitted store (+bonus, D_E) -> jitted scan of fused updates.  Frames = env steps (agent
steps x action_repeat), so `--frames 1100000` is the paper's budget.  Every config field is a flag:
`--task`, `--agent.lr 3e-4`, `--replay.capacity 100000` (see `robocot_jax/config.py`).
With no arguments: a short RoboCoT run on drawer-open-v3 (SHORT_RUN below) that fits a 2-core CPU.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from robocot_jax.config import TrainConfig, add_config_args, apply_overrides, load_json, save_json, validate

# The embedded no-argument run: RoboCoT on drawer-open-v3, scaled down to finish on a 2-core CPU.
SHORT_RUN = TrainConfig(
    task="drawer-open-v3",
    method="robocot",
    obs="state",
    seeds=(0,),
    frames=6_000,
    episode_frames=200,
    seed_frames=2_000,
    eval_every_frames=2_000,
    eval_episodes=2,
    checkpoint_every_frames=2_000,
    out="runs/short_default",
)


def parse_args(argv: list[str]) -> tuple[TrainConfig, Path, bool]:
    parser = argparse.ArgumentParser(prog="python -m robocot_jax.train", description=__doc__.split("\n")[0])
    parser.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue RUN_DIR from its last checkpoint")
    parser.add_argument("--distributed", action="store_true",
                        help="jax.distributed.initialize() from JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES, "
                             "JAX_PROCESS_ID (or SLURM/MPI); seeds are sharded over every process's devices")
    add_config_args(parser)
    args = parser.parse_args(argv)
    if args.resume:
        base = load_json(Path(args.resume) / "config.json")
        cfg = apply_overrides(dataclasses.replace(base, out=args.resume), args)
        return cfg, Path(args.resume), True
    cfg = apply_overrides(SHORT_RUN if not argv else TrainConfig(), args)
    return cfg, Path(cfg.out), False


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        cfg, out, resume = parse_args(argv)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    from robocot_jax import parallel
    from robocot_jax.utils.jax_setup import enable_compilation_cache, setup_rendering

    if "--distributed" in argv:
        try:
            parallel.initialize_distributed()
        except ValueError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    setup_rendering()
    enable_compilation_cache()
    from robocot_jax.agents.loop import NonFiniteError, train_run

    if not argv:
        print("No arguments: running the embedded short RoboCoT run (robocot_jax.train.SHORT_RUN).")
    if not resume and (out / "checkpoints").exists() and any((out / "checkpoints").iterdir()):
        print(f"error: {out} already has checkpoints; pass --resume {out} or another --out", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    if parallel.is_main_process():  # once per run, not once per process
        save_json(validate(cfg), out / "config.json")
    start = time.time()
    try:
        summary = train_run(cfg, out, resume=resume)
    except NonFiniteError as err:
        print(f"STOPPED: {err}", file=sys.stderr)
        return 3
    print(f"done in {time.time() - start:.0f} s: {summary}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
