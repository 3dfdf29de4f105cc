"""Convert PyTorch checkpoints to Flax checkpoints, without torch:
`python -m robocot_jax.encoders.convert s3d --weights s3d_howto100m.pth --dict s3d_dict.npy --out DIR`.

The Flax models name their modules as the torch ones, so a torch key is the Flax path joined by "." with
the leaf renamed: kernel -> weight (Linear (O, I) -> (I, O); Conv (O, I, *k) -> (*k, I, O)), scale ->
weight, embedding -> weight, batch_stats mean/var -> running_mean/running_var.  Every missing, extra or
mis-shaped key is reported in one error (`checkpoint.check_keys`).  Output: a `checkpoint.save_checkpoint`
folder (`params.safetensors` with keys like "params/conv1/bn1/scale", "batch_stats/conv1/bn1/mean",
`config.json` with sha256s, `vocab.json` = the word list).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
import sys
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from robocot_jax.encoders.checkpoint import check_keys, flatten_params, save_checkpoint, unflatten_params

# torch BatchNorm bookkeeping, not a weight.
IGNORED_SUFFIXES = ("num_batches_tracked",)
_LEAF_NAMES = {
    ("params", "kernel"): "weight", ("params", "scale"): "weight", ("params", "embedding"): "weight",
    ("params", "bias"): "bias", ("batch_stats", "mean"): "running_mean", ("batch_stats", "var"): "running_var",
}


def _torch_layout(flax_path: str, shape: tuple[int, ...]) -> tuple[str, tuple[int, ...], Callable]:
    """Flax leaf path -> (torch key, torch shape, torch array -> flax array)."""
    collection, *modules, leaf = flax_path.split("/")
    if (collection, leaf) not in _LEAF_NAMES:
        raise ValueError(f"no torch name for Flax leaf {flax_path!r}; known leaves: {sorted(_LEAF_NAMES)}")
    key = ".".join([*modules, _LEAF_NAMES[(collection, leaf)]])
    if leaf == "kernel" and len(shape) >= 2:  # flax (*k, I, O) <- torch (O, I, *k)
        n = len(shape)
        torch_shape = (shape[-1], shape[-2], *shape[:-2])
        return key, torch_shape, lambda a: np.transpose(a, (*range(2, n), 1, 0))
    return key, tuple(shape), lambda a: a


def state_dict_to_variables(
    state_dict: Mapping[str, np.ndarray], expected: Mapping[str, Any], *, source: str
) -> dict[str, Any]:
    """Map a torch state dict onto the Flax variables tree whose shapes `expected` gives; float32 numpy."""
    layouts = {path: _torch_layout(path, tuple(leaf.shape)) for path, leaf in flatten_params(expected).items()}
    by_key = {key: (path, shape, to_flax) for path, (key, shape, to_flax) in layouts.items()}
    given = {k: v for k, v in state_dict.items() if not k.endswith(IGNORED_SUFFIXES)}
    want = {k: shape for k, (_, shape, _) in by_key.items()}
    check_keys(want, {k: tuple(v.shape) for k, v in given.items()}, what=source)
    flat = {path: np.ascontiguousarray(to_flax(np.asarray(given[key])).astype(np.float32))
            for key, (path, _, to_flax) in by_key.items()}
    return unflatten_params(flat)


def load_word_list(path: str | Path) -> list[str]:
    """The words of an `s3d_dict.npy` (a 1-D numpy string array; pickled object arrays are refused)."""
    try:
        words = np.load(path, allow_pickle=False)
    except ValueError as err:
        raise ValueError(f"{path}: expected a 1-D numpy string array (s3d_dict.npy); {err}") from None
    if words.ndim != 1 or words.dtype.kind not in "US":
        raise ValueError(f"{path}: expected a 1-D numpy string array; got dtype {words.dtype} shape {words.shape}")
    return [w.decode() if isinstance(w, bytes) else str(w) for w in words.tolist()]


def convert_s3d(weights: str | Path, dictionary: str | Path, out: str | Path) -> Path:
    """s3d_howto100m.pth + s3d_dict.npy -> Flax checkpoint folder (vocab size read from the checkpoint)."""
    from robocot_jax.encoders.s3d import VOCAB_FILE, S3DConfig, unfused_shapes
    from robocot_jax.encoders.torch_checkpoint import find_state_dict, load_torch_checkpoint

    state_dict = find_state_dict(load_torch_checkpoint(weights), path=str(weights))
    embedding = state_dict.get("text_module.word_embd.weight")
    rows = int(embedding.shape[0]) if embedding is not None and embedding.ndim == 2 else None
    config = S3DConfig(**({"vocab_size": rows} if rows else {}))
    variables = state_dict_to_variables(state_dict, unfused_shapes(config), source=str(weights))
    vocab = load_word_list(dictionary)
    if len(vocab) + 1 > config.vocab_size:
        print(f"convert s3d: {dictionary} has {len(vocab)} words but the embedding has {config.vocab_size} rows; "
              f"words past id {config.vocab_size - 1} are treated as unknown", file=sys.stderr)
    extra = {VOCAB_FILE: json.dumps(vocab) + "\n"}
    return save_checkpoint(out, encoder="s3d", params=variables, config=dataclasses.asdict(config), extra_files=extra)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m robocot_jax.encoders.convert")
    sub = parser.add_subparsers(dest="encoder", required=True)
    s3d = sub.add_parser("s3d", help="S3D-G MIL-NCE (s3d_howto100m.pth + s3d_dict.npy)")
    s3d.add_argument("--weights", required=True, help="PyTorch checkpoint (zip or legacy), e.g. s3d_howto100m.pth")
    s3d.add_argument("--dict", required=True, dest="dictionary", help="word list s3d_dict.npy")
    s3d.add_argument("--out", required=True, help="output folder")
    args = parser.parse_args(argv)
    try:
        out = convert_s3d(args.weights, args.dictionary, args.out)
    except (OSError, ValueError, pickle.UnpicklingError) as err:  # bad input: one clear line, exit 2
        print(f"convert {args.encoder}: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
