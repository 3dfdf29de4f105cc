"""`python -m experiments.report RESULTS.csv [MORE.csv ...] [--out DIR]`: the paper's figures and tables
from sweep results tables.

Per sweep in the tables:
  curves_<sweep>.png   eval success vs frames, mean ± 1 std over seeds, one panel per task (paper Fig. main)
  final_<sweep>.png    final success per task and method/variant, mean ± 1 std over seeds (Fig. ablation)
  report.md            mean ± std final success per task and method/variant, the average over tasks, the
                       ratio RoboCoT / RoboCLIP of the averages over tasks (the paper: 5.4x), and for every
                       column its encoder, the encoder's weights/training split, judge, frames and status.
Std is over seeds (population std, ddof 0).  "Final" is the eval at the last frame every run of the sweep
of the task reached (the target when all finished), so time-boxed partial runs are compared at equal frames.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from experiments.results import read_table

PAPER_RATIO = 5.4


def label(row: dict, variants: set[str]) -> str:
    return row["method"] if len(variants) == 1 else f"{row['method']}/{row['variant']}"


def by_sweep(rows: list[dict]) -> dict[str, list[dict]]:
    out = defaultdict(list)
    for row in rows:
        out[row["sweep"]].append(row)
    return dict(out)


def common_frame(rows: list[dict]) -> int | None:
    """The last eval frame every (task, method/variant, seed) of these rows reached (None: no evals)."""
    last = defaultdict(int)
    for r in rows:
        if r["frame"] is not None:
            key = (r["task"], r["method"], r["variant"], r["seed"])
            last[key] = max(last[key], r["frame"])
    return min(last.values()) if last else None


def final_success(rows: list[dict]) -> dict[tuple[str, str], list[float]]:
    """(task, label) -> each seed's success at the task's `common_frame` (= the target frames when every run
    finished), so methods are compared after the same number of frames; seeds without evals are absent."""
    variants = {r["variant"] for r in rows}
    at = {t: common_frame([r for r in rows if r["task"] == t]) for t in {r["task"] for r in rows}}
    out = defaultdict(list)
    for r in rows:
        if r["frame"] is not None and r["frame"] == at[r["task"]]:
            out[(r["task"], label(r, variants))].append(r["success_rate"])
    return dict(out)


def curves(rows: list[dict]) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(task, label) -> (frames, mean, std) over the seeds evaluated at each frame."""
    variants = {r["variant"] for r in rows}
    points = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r["frame"] is not None:
            points[(r["task"], label(r, variants))][r["frame"]].append(r["success_rate"])
    out = {}
    for key, per_frame in points.items():
        frames = np.array(sorted(per_frame))
        out[key] = (frames, np.array([np.mean(per_frame[f]) for f in frames]),
                    np.array([np.std(per_frame[f]) for f in frames]))
    return out


def mean_std(values: list[float]) -> str:
    """Mean ± std in %, with the seed count: one seed has no spread to show."""
    if not values:
        return "—"
    if len(values) == 1:
        return f"{100 * values[0]:.0f} (1 seed)"
    return f"{100 * np.mean(values):.0f} ± {100 * np.std(values):.0f} (n={len(values)})"


def task_averages(finals: dict, tasks: list[str], lab: str) -> float | None:
    """Average over tasks of the seed-mean final success; None unless every task has a value."""
    values = [np.mean(finals[(t, lab)]) for t in tasks if (t, lab) in finals]
    return float(np.mean(values)) if values and len(values) == len(tasks) else None


def ratio_lines(finals: dict, tasks: list[str], labels: list[str]) -> list[str]:
    """RoboCoT / RoboCLIP of the average-over-tasks success, for each variant both have."""
    lines = []
    for lab in labels:
        if not lab.split("/")[0] == "robocot":
            continue
        other = "roboclip" + lab[len("robocot"):]
        if other not in labels:
            continue
        ours, theirs = task_averages(finals, tasks, lab), task_averages(finals, tasks, other)
        if ours is None or theirs is None:
            lines.append(f"- {lab} / {other}: not computed (a task lacks final evals)")
        elif theirs == 0:
            lines.append(f"- {lab} / {other}: undefined (RoboCLIP averages 0%; RoboCoT {100 * ours:.1f}%)")
        else:
            lines.append(f"- {lab} / {other} (averages over {len(tasks)} tasks, {100 * ours:.1f}% / "
                         f"{100 * theirs:.1f}%): **{ours / theirs:.2f}x** (paper: {PAPER_RATIO}x)")
    return lines


def setup_table(rows: list[dict], labels: list[str]) -> list[str]:
    variants = {r["variant"] for r in rows}
    lines = ["| column | seeds | encoder | weights / training split | judge | obs | self-imitation | "
             "frames done / target | runs finished | wall time (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for lab in labels:
        mine = [r for r in rows if label(r, variants) == lab]
        runs = {r["run_dir"]: r for r in mine}.values()
        pick = lambda key: ", ".join(sorted({str(r[key]) for r in runs}))  # noqa: E731
        done = f"{min(r['frames_done'] for r in runs):,}–{max(r['frames_done'] for r in runs):,} / {pick('frames_target')}"
        walls = [r["wall_s"] for r in runs if r["wall_s"] is not None]
        seeds = ", ".join(str(s) for s in sorted({r["seed"] for r in mine}))
        lines.append(f"| {lab} | {seeds} | {pick('encoder')} | {pick('encoder_weights')} | {pick('judge')} | "
                     f"{pick('obs')} | {pick('self_imitation')} | {done} | {sum(r['status'] == 'finished' for r in runs)}/{len(runs)} | "
                     f"{f'{sum(walls):.0f}' if walls else 'not recorded'} |")  # runs made outside a sweep
    return lines


def sweep_markdown(name: str, rows: list[dict]) -> list[str]:
    finals = final_success(rows)
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    variants = {r["variant"] for r in rows}
    labels = list(dict.fromkeys(label(r, variants) for r in rows))
    frames_at = ", ".join(f"{t} {common_frame([r for r in rows if r['task'] == t])}" for t in tasks)
    lines = [f"## {name}", "", f"Eval success (%) at the last frame every run of the task reached ({frames_at}), mean ± std "
             "over the seeds of each column (n, and which seeds in the table below, with each column's encoder, its "
             "weights (training split) and judge).", "",
             "| task | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for task in tasks:
        lines.append(f"| {task} | " + " | ".join(mean_std(finals.get((task, lab), [])) for lab in labels) + " |")
    averages = [task_averages(finals, tasks, lab) for lab in labels]
    lines.append("| **average over tasks** | " + " | ".join("—" if a is None else f"{100 * a:.1f}" for a in averages) + " |")
    lines += ["", *setup_table(rows, labels), ""]
    ratios = ratio_lines(finals, tasks, labels)
    if ratios:
        lines += ["Ratio of the average-over-tasks success:", "", *ratios, ""]
    missing = sorted({r["run_dir"] for r in rows if r["status"] != "finished"})
    if missing:
        lines += [f"Not finished ({len(missing)} run(s)): "
                  + ", ".join(f"`{m}`" for m in missing), ""]
    return lines


def plot_curves(name: str, rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = curves(rows)
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    labels = list(dict.fromkeys(lab for _, lab in data))
    cols = min(5, len(tasks))
    fig, axes = plt.subplots(-(-len(tasks) // cols), cols, figsize=(3.2 * cols, 2.6 * -(-len(tasks) // cols)),
                             squeeze=False, sharey=True)
    for ax, task in zip(axes.flat, tasks):
        for i, lab in enumerate(labels):
            if (task, lab) in data:
                frames, mean, std = data[(task, lab)]
                ax.plot(frames, mean, color=f"C{i}", label=lab)
                ax.fill_between(frames, np.clip(mean - std, 0, 1), np.clip(mean + std, 0, 1), color=f"C{i}", alpha=0.2)
        ax.set(title=task, xlabel="frames", ylim=(-0.02, 1.02))
    for ax in axes.flat[len(tasks):]:
        ax.axis("off")
    axes[0, 0].set_ylabel("success rate")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{name}:\neval success, mean ± 1 std over seeds", fontsize=10 if cols > 1 else 8)  # fits 1 panel
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_final_bars(name: str, rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    finals = final_success(rows)
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    labels = list(dict.fromkeys(lab for _, lab in finals))
    width = 0.8 / max(1, len(labels))
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(tasks) * max(1, len(labels)) * 0.5), 3.8))
    for i, lab in enumerate(labels):
        values = [finals.get((t, lab), []) for t in tasks]
        ax.bar(np.arange(len(tasks)) + i * width, [np.mean(v) if v else 0 for v in values], width,
               yerr=[np.std(v) if v else 0 for v in values], capsize=2, label=lab, color=f"C{i}")
    ax.set_xticks(np.arange(len(tasks)) + width * (len(labels) - 1) / 2, tasks, rotation=30, ha="right", fontsize=8)
    ax.set(ylabel="success rate", ylim=(0, 1.05), title=f"{name}: success at each task's common last frame, mean ± 1 std over seeds")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.report", description=__doc__.split("\n")[0])
    parser.add_argument("results", nargs="+", help="results CSV(s) written by experiments.sweep")
    parser.add_argument("--out", default=None, help="folder for the figures and report.md (default: next to the first CSV)")
    parser.add_argument("--title", default="Results", help="heading of report.md")
    args = parser.parse_args(argv)
    try:
        rows = [row for path in args.results for row in read_table(path)]
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = Path(args.out or Path(args.results[0]).parent)
    out.mkdir(parents=True, exist_ok=True)
    lines = [f"# {args.title}", "", "Made by `python -m experiments.report " + " ".join(args.results) + "`.", ""]
    for name, mine in by_sweep(rows).items():
        lines += sweep_markdown(name, mine) + [f"![curves](curves_{name}.png)", f"![final](final_{name}.png)", ""]
        plot_curves(name, mine, out / f"curves_{name}.png")
        plot_final_bars(name, mine, out / f"final_{name}.png")
    (out / "report.md").write_text("\n".join(lines))
    print(f"wrote {out / 'report.md'} and {2 * len(by_sweep(rows))} figure(s) in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
