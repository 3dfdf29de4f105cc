"""One row per MetaWorld v3 task from recorded `envs.metaworld.check --json` and `bench env --json` files.

    python -m experiments.task_table --check A.jsonl B.jsonl ... --bench C.jsonl ... [--out table.md]

Why: the expert checks and env speeds of the 50 tasks were recorded in several runs (by backend, by session);
this joins them into the per-task table the README and the results notes quote. A later file's row for the same
(task, backend) replaces an earlier one, so list files oldest first. Columns per backend found: our expert
success / MetaWorld's, reset-observation error, hand error (mm), pass; env steps/s and the ratio to MetaWorld's
env on the same host; a task with no row says `-`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from robocot_jax.envs import tasks


def rows_of(paths: list[Path], backend_key: str, default: str | None = None) -> dict[tuple[str, str], dict]:
    """(task, backend) -> its latest row; summary lines and rows without a task are skipped. Rows that name no
    backend (check rows from before `--physics` existed) count as `default`'s."""
    latest = {}
    for path in paths:
        for line in path.read_text().splitlines():
            if not line.startswith("{"):
                continue
            row = json.loads(line)
            backend = row.get(backend_key, default)
            if row.get("colliders", "auto") != "auto":  # a run that overrode the backend's colliders
                backend = f"{backend} ({row['colliders']})"
            if "task" in row and backend:
                latest[(row["task"], backend)] = row
    return latest


def check_cells(row: dict | None) -> list[str]:
    if row is None:
        return ["-"] * 4
    if "expert_ours" not in row:  # an error or a backend the task is not run on
        return [row.get("status", "?"), "", "", ""]
    return [f"{row['expert_ours']:.2f} / {row['expert_metaworld']:.2f}", f"{row['reset_obs_error']:.1e}",
            f"{row['hand_error_mm']:.2f}", "yes" if row["passed"] else "NO"]


def bench_cells(row: dict | None) -> list[str]:
    if row is None or "ours_steps_per_s" not in row:
        return ["-", "-"] if row is None else [row.get("error", "error")[:40], ""]
    return [f"{row['ours_steps_per_s']:,.0f}", f"{row['ratio']:.1f}"]


def table(checks: dict, benches: dict) -> list[str]:
    """Markdown lines: the 50 tasks in MetaWorld's order, the backends that have any row."""
    check_backends = sorted({b for _, b in checks})
    bench_backends = sorted({b for _, b in benches})
    head = ["task"]
    for b in check_backends:
        head += [f"{b} expert ours / MW", f"{b} reset err", f"{b} hand mm", f"{b} pass"]
    for b in bench_backends:
        head += [f"{b} env steps/s", f"{b} x MW"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in tasks.resolve_tasks("mt50"):
        cells = [name]
        for b in check_backends:
            cells += check_cells(checks.get((name, b)))
        for b in bench_backends:
            cells += bench_cells(benches.get((name, b)))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.task_table", description=__doc__.split("\n")[0])
    parser.add_argument("--check", nargs="*", type=Path, default=[], help="envs.metaworld.check --json files, oldest first")
    parser.add_argument("--bench", nargs="*", type=Path, default=[], help="bench env --json files, oldest first")
    parser.add_argument("--out", type=Path, help="write the markdown table here (default: stdout)")
    args = parser.parse_args(argv)
    missing = [str(p) for p in args.check + args.bench if not p.is_file()]
    if missing:
        print(f"error: no such file: {', '.join(missing)}", file=sys.stderr)
        return 2
    lines = table(rows_of(args.check, "physics", default="jax"), rows_of(args.bench, "backend"))
    text = "\n".join(lines) + "\n"
    if args.out:
        args.out.write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
