"""Clips/s of our jitted Flax S3D-G against torchvision's S3D, same card, same process, random weights.

    python experiments/gpu/s3d_vs_torchvision.py [--batches 8 32 64] [--frames 32] [--size 224]
        [--iters 20] [--torch-compile] [--out results.json]
    python experiments/gpu/s3d_vs_torchvision.py --quick      # CPU smoke run: 8 x 64^2, batches 1 2

Ours: `encode_video` (uint8 [B, T, H, W, 3] in, preprocessing included, BN folded) in fp32 and bf16
compute, with and without `merge_pointwise` (`--merge`).  torchvision:
`torchvision.models.video.s3d(weights=None)`, eval, inference_mode, channels_last_3d, cudnn.benchmark,
input already float [B, 3, T, H, W] on the device (its conversion is not timed: this favours torch), fp32 (cuDNN's default TF32 convs, as JAX's default precision) and bf16 autocast; `--torch-compile`
adds torch.compile rows.  The two nets are not the same architecture (torchvision's S3D has no gating and
no space-to-depth) but do the same job at about the same cost; XLA's FLOP count of ours is printed.
Each row: median of `--iters` timed calls after warm-up.  Prints one JSON object (and writes `--out`).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def _median_seconds(call, iters: int) -> float:
    times = []
    for _ in range(iters):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def time_ours(frames: int, size: int, batches: list[int], iters: int, merges: list[bool]) -> list[dict]:
    import jax
    import jax.numpy as jnp

    from robocot_jax.benchmarks.reward import flops_of
    from robocot_jax.encoders.s3d import S3DConfig, make_encoder

    rows = []
    for dtype, merge in [(d, m) for d in ("fp32", "bf16") for m in merges]:
        encoder = make_encoder(S3DConfig(num_frames=frames, image_size=size, dtype=dtype, merge_pointwise=merge))
        params = jax.jit(encoder.init)(jax.random.PRNGKey(0))
        for batch in batches:
            shape = (batch, frames, size, size, 3)
            video = jax.random.randint(jax.random.PRNGKey(batch), shape, 0, 256).astype(jnp.uint8)
            start = time.perf_counter()
            lowered = jax.jit(encoder.encode_video).lower(params, video)
            compiled = lowered.compile()
            compile_s = time.perf_counter() - start
            flops = flops_of(lowered)  # pre-optimisation HLO: counts the convs cuDNN hides on GPU
            compiled(params, video).block_until_ready()  # warm-up
            seconds = _median_seconds(lambda: compiled(params, video).block_until_ready(), iters)
            rows.append({"impl": "flax_s3dg", "dtype": dtype, "merge_pointwise": merge, "batch": batch,
                         "clips_per_s": batch / seconds,
                         "ms_per_call": 1e3 * seconds, "compile_s": compile_s, "gflops_per_clip": flops / batch / 1e9,
                         "tflops_per_s": flops / seconds / 1e12})
            print(json.dumps(rows[-1]), file=sys.stderr)
    return rows


def time_torchvision(frames: int, size: int, batches: list[int], iters: int, use_compile: bool) -> list[dict]:
    try:
        import torch
        from torchvision.models.video import s3d
    except Exception as err:  # noqa: BLE001 - report any import failure as a row, keep ours
        return [{"impl": "torchvision_s3d", "error": f"{type(err).__name__}: {err}"}]
    device = "cuda" if torch.cuda.is_available() else "cpu"
    torch.backends.cudnn.benchmark = True
    model = s3d(weights=None).eval().to(device).to(memory_format=torch.channels_last_3d)
    variants = [("fp32", False), ("bf16", False)] + ([("fp32", True), ("bf16", True)] if use_compile else [])
    rows = []
    for dtype, compiled in variants:
        net = torch.compile(model) if compiled else model
        for batch in batches:
            video = torch.rand(batch, 3, frames, size, size, device=device)
            video = video.contiguous(memory_format=torch.channels_last_3d)

            def call():
                with torch.inference_mode(), torch.autocast(device, torch.bfloat16, enabled=dtype == "bf16"):
                    net(video)
                if device == "cuda":
                    torch.cuda.synchronize()

            try:
                start = time.perf_counter()
                call()  # warm-up (and compile / cudnn autotune)
                warmup_s = time.perf_counter() - start
                call()
                seconds = _median_seconds(call, iters)
            except Exception as err:  # noqa: BLE001 - e.g. input too small for its (2, 7, 7) avg pool
                rows.append({"impl": "torchvision_s3d", "dtype": dtype, "batch": batch, "compiled": compiled,
                             "error": f"{type(err).__name__}: {str(err)[:200]}"})
                continue
            rows.append({"impl": "torchvision_s3d", "dtype": dtype, "batch": batch, "compiled": compiled,
                         "clips_per_s": batch / seconds, "ms_per_call": 1e3 * seconds, "warmup_s": warmup_s})
            print(json.dumps(rows[-1]), file=sys.stderr)
    return rows


def speedups(rows: list[dict]) -> list[dict]:
    """Best of ours / best torchvision variant, per (dtype, batch) and overall per batch."""
    best: dict[tuple[str, str, int], float] = {}
    for row in rows:
        if "clips_per_s" in row:
            key = (row["impl"], row["dtype"], row["batch"])
            best[key] = max(best.get(key, 0.0), row["clips_per_s"])
    out = []
    for (impl, dtype, batch), ours in sorted(best.items()):
        theirs = best.get(("torchvision_s3d", dtype, batch))
        if impl == "flax_s3dg" and theirs:
            out.append({"dtype": dtype, "batch": batch, "ours_over_torchvision": ours / theirs})
    for batch in sorted({b for _, _, b in best}):
        ours = max((v for (i, _, b), v in best.items() if i == "flax_s3dg" and b == batch), default=None)
        theirs = max((v for (i, _, b), v in best.items() if i == "torchvision_s3d" and b == batch), default=None)
        if ours and theirs:
            out.append({"dtype": "best", "batch": batch, "ours_over_torchvision": ours / theirs})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[8, 32, 64])
    parser.add_argument("--frames", type=int, default=32)
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--iters", type=int, default=20)
    parser.add_argument("--torch-compile", action="store_true", help="also time torch.compile'd torchvision")
    parser.add_argument("--skip-torch", action="store_true")
    parser.add_argument("--merge", choices=("both", "on", "off"), default="both",
                        help="our S3DConfig.merge_pointwise variants to time (three 1x1x1 convs as one matmul)")
    parser.add_argument("--quick", action="store_true", help="CPU smoke run: 8 frames of 64^2, batches 1 2, 2 iters")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.quick:
        args.batches, args.frames, args.size, args.iters = [1, 2], 8, 64, 2

    import jax

    from robocot_jax.utils.jax_setup import enable_compilation_cache

    enable_compilation_cache()
    merges = {"both": [False, True], "on": [True], "off": [False]}[args.merge]
    rows = time_ours(args.frames, args.size, args.batches, args.iters, merges)
    if not args.skip_torch:
        rows += time_torchvision(args.frames, args.size, args.batches, args.iters, args.torch_compile)
    result = {"device": str(jax.devices()[0].device_kind), "jax": jax.__version__, "python": platform.python_version(),
              "frames": args.frames, "size": args.size, "iters": args.iters, "rows": rows, "speedup": speedups(rows)}
    try:
        import torch

        result["torch"] = torch.__version__
        result["torch_device"] = torch.cuda.get_device_name() if torch.cuda.is_available() else "cpu"
    except ImportError:
        pass
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
