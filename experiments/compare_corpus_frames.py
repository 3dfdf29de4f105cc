"""Compare two caption corpora built from the same episodes with different render backends (issue 10).

    python experiments/compare_corpus_frames.py CORPUS_A CORPUS_B [--encoder default --checkpoint DIR]

For every episode file both corpora hold (`episodes/<task>/<kind>_<rep>.npz`; same seed and arguments, so
the same states), prints one JSON line per task: episodes compared, frames, the mean absolute pixel difference
on 0-255, and the cosine of the encoder's embeddings of the same frames (each frame a still clip), mean and
minimum; then one line over all tasks.  Corpora whose episodes differ in length are an error, not a row.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def episode_pairs(a: Path, b: Path) -> dict[str, list[tuple[Path, Path]]]:
    """{task: [(file in a, same file in b)]} over the episode files both corpora hold."""
    pairs: dict[str, list[tuple[Path, Path]]] = {}
    for path in sorted((a / "episodes").glob("*/*.npz")):
        other = b / path.relative_to(a)
        if other.exists():
            pairs.setdefault(path.parent.name, []).append((path, other))
    return pairs


def compare(pairs: list[tuple[Path, Path]], encoder=None, params=None) -> dict:
    from robocot_jax.envs.render_backends.fidelity import embedding_cosine, mean_abs_diff

    frames_a, frames_b = [], []
    for path_a, path_b in pairs:
        fa, fb = np.load(path_a)["frames"], np.load(path_b)["frames"]
        if fa.shape != fb.shape:
            raise ValueError(f"{path_a} and {path_b} hold frames of shapes {fa.shape} and {fb.shape}: not one episode")
        frames_a.append(fa)
        frames_b.append(fb)
    fa, fb = np.concatenate(frames_a), np.concatenate(frames_b)
    row = {"episodes": len(pairs), "frames": len(fa), "mad": mean_abs_diff(fa, fb)}
    if encoder is not None:
        cos = embedding_cosine(encoder, params, fa, fb)
        row.update(cosine_mean=float(cos.mean()), cosine_min=float(cos.min()))
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("corpus_a")
    parser.add_argument("corpus_b")
    parser.add_argument("--encoder", default="default")
    parser.add_argument("--checkpoint", default="assets/encoders/default", help="'' skips the cosine")
    args = parser.parse_args(argv)
    pairs = episode_pairs(Path(args.corpus_a), Path(args.corpus_b))
    if not pairs:
        raise SystemExit(f"no episode file is in both {args.corpus_a} and {args.corpus_b}")
    encoder = params = None
    if args.checkpoint:
        from robocot_jax.encoders import load_encoder

        encoder, params = load_encoder(args.encoder, args.checkpoint)
    for task, task_pairs in pairs.items():
        print(json.dumps({"task": task, **compare(task_pairs, encoder, params)}), flush=True)
    print(json.dumps({"task": "all", **compare([p for ps in pairs.values() for p in ps], encoder, params)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
