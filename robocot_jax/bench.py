"""Throughput benchmarks: `python -m robocot_jax.bench {env,reward,render,train,sweep} ...`.

Each subcommand lives in `robocot_jax.benchmarks.<name>` and exposes `add_args(parser)` and `run(args)`.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = {
    "env": "robocot_jax.benchmarks.env",
    "reward": "robocot_jax.benchmarks.reward",
    "render": "robocot_jax.benchmarks.render",
    "train": "robocot_jax.benchmarks.train",
    "sweep": "robocot_jax.benchmarks.sweep",
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in SUBCOMMANDS:
        got = argv[0] if argv else "(none)"
        print(f"usage: python -m robocot_jax.bench {{{','.join(SUBCOMMANDS)}}} ...; got {got!r}", file=sys.stderr)
        return 2
    name, rest = argv[0], argv[1:]
    try:
        module = importlib.import_module(SUBCOMMANDS[name])
    except ModuleNotFoundError as err:
        print(f"bench {name!r} is not available in this build: {err}", file=sys.stderr)
        return 2
    parser = argparse.ArgumentParser(prog=f"python -m robocot_jax.bench {name}")
    module.add_args(parser)
    args = parser.parse_args(rest)
    try:
        return int(module.run(args) or 0)
    except ValueError as err:  # a bad task or setting named by the code that checks it: one line, not a traceback
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
