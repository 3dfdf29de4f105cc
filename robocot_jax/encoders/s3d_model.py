"""S3D-G video network and MIL-NCE text module (HowTo100M, Miech et al. 2020) in Flax linen.

Module and parameter names mirror the PyTorch checkpoint `s3d_howto100m.pth` one to one
(`mixed_4b.conv_b1_b.conv2.weight` <-> params['mixed_4b']['conv_b1_b']['conv2']['kernel']), so the
converter only renames leaves and transposes.  Layout is channels-last (N, T, H, W, C) throughout.

`fused=False` is the checkpoint's own structure (bias-free convs, BatchNorm eps 1e-5 with running
statistics, inference mode); `fused=True` is the same network with each BatchNorm folded into its conv
(kernel * gamma / sqrt(var + eps), bias beta - mean * gamma / sqrt(var + eps)), one op fewer per conv.
`s3d.fold_batchnorm` maps the first form's variables to the second's params.
"""

from __future__ import annotations

import functools
from typing import Any, Sequence

import flax.linen as nn
import jax.numpy as jnp
import numpy as np

BN_EPSILON = 1e-5
# Inception channels (branch 0, branch 1 reduce/out, branch 2 reduce/out, branch 3 out), from the paper.
INCEPTION_CHANNELS: dict[str, tuple[int, int, int, int, int, int]] = {
    "mixed_3b": (64, 96, 128, 16, 32, 32),
    "mixed_3c": (128, 128, 192, 32, 96, 64),
    "mixed_4b": (192, 96, 208, 16, 48, 64),
    "mixed_4c": (160, 112, 224, 24, 64, 64),
    "mixed_4d": (128, 128, 256, 24, 64, 64),
    "mixed_4e": (112, 144, 288, 32, 64, 64),
    "mixed_4f": (256, 160, 320, 32, 128, 128),
    "mixed_5b": (256, 160, 320, 32, 128, 128),
    "mixed_5c": (384, 192, 384, 48, 128, 128),
}
Padding = Sequence[tuple[int, int]]


def _pairs(padding: int | Padding) -> list[tuple[int, int]]:
    return [(padding, padding)] * 3 if isinstance(padding, int) else [tuple(p) for p in padding]


class STConv3D(nn.Module):
    """Conv + BN + ReLU; `separable` splits a (t, h, w) kernel into (1, h, w) then (t, 1, 1) (conv1, conv2)."""

    features: int
    kernel_size: tuple[int, int, int]
    padding: int | Padding = 0
    separable: bool = False
    fused: bool = True
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        pad_t, pad_h, pad_w = _pairs(self.padding)
        t, h, w = self.kernel_size
        if self.separable:
            stages = [((1, h, w), [(0, 0), pad_h, pad_w]), ((t, 1, 1), [pad_t, (0, 0), (0, 0)])]
        else:
            stages = [(self.kernel_size, [pad_t, pad_h, pad_w])]
        for i, (kernel, padding) in enumerate(stages, start=1):
            x = nn.Conv(self.features, kernel, padding=padding, use_bias=self.fused, dtype=self.dtype,
                        name=f"conv{i}")(x)
            if not self.fused:
                x = nn.BatchNorm(use_running_average=True, epsilon=BN_EPSILON, dtype=self.dtype, name=f"bn{i}")(x)
            x = nn.relu(x)
        return x


class SelfGating(nn.Module):
    """S3D-G feature gating: x * sigmoid(fc(mean over T, H, W of x)), per channel."""

    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        context = jnp.mean(x, axis=(1, 2, 3))
        weights = nn.sigmoid(nn.Dense(x.shape[-1], dtype=self.dtype, name="fc")(context))
        return x * weights[:, None, None, None, :]


def max_pool_tf_same(x: jnp.ndarray, window: tuple[int, int, int], strides: tuple[int, int, int]) -> jnp.ndarray:
    """The checkpoint's TF-"same" max pool: zero-pad k - s (low half first), then a ceil-mode max pool."""
    zero_pads, ceil_pads = [], []
    for length, k, s in zip(x.shape[1:4], window, strides):
        along = max(k - s, 0)
        zero_pads.append((along // 2, along - along // 2))
        padded = length + along
        out = -(-(padded - k) // s) + 1
        if (out - 1) * s >= padded:  # torch's ceil-mode rule: the last window must start inside the input
            out -= 1
        ceil_pads.append((0, max((out - 1) * s + k - padded, 0)))
    x = jnp.pad(x, [(0, 0), *zero_pads, (0, 0)])
    return nn.max_pool(x, window, strides=strides, padding=ceil_pads)  # pads beyond the input with -inf


class _PointwiseWeights(nn.Module):
    """Declares a fused 1x1x1 STConv3D's params under its names (<unit>/conv1/{kernel, bias}), as nn.Conv would."""

    features: int

    @nn.compact
    def __call__(self, in_features: int) -> tuple[jnp.ndarray, jnp.ndarray]:
        return _ConvWeights(self.features, name="conv1")(in_features)


class _ConvWeights(nn.Module):
    features: int

    @nn.compact
    def __call__(self, in_features: int) -> tuple[jnp.ndarray, jnp.ndarray]:
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (1, 1, 1, in_features, self.features))
        return kernel, self.param("bias", nn.initializers.zeros_init(), (self.features,))


class InceptionBlock(nn.Module):
    """Four gated branches: 1x1x1; 1x1x1 -> sep 3x3x3; 1x1x1 -> sep 3x3x3; 3x3x3 max pool -> 1x1x1.

    `merge_pointwise` (fused only): the three 1x1x1 convs that read the block input run as one matmul
    (kernels concatenated at call time; same params, same names), reading the input once instead of 3 times.
    """

    channels: tuple[int, int, int, int, int, int]
    fused: bool = True
    merge_pointwise: bool = False
    dtype: Any = jnp.float32

    def _merged_pointwise(self, x: jnp.ndarray, channels: list[tuple[str, int]]) -> list[jnp.ndarray]:
        weights = [_PointwiseWeights(c, name=name)(x.shape[-1]) for name, c in channels]
        kernel = jnp.concatenate([k.reshape(x.shape[-1], -1) for k, _ in weights], axis=-1).astype(self.dtype)
        bias = jnp.concatenate([b for _, b in weights]).astype(self.dtype)
        y = nn.relu(jnp.einsum("bthwc,cd->bthwd", x.astype(self.dtype), kernel) + bias)
        return jnp.split(y, np.cumsum([c for _, c in channels])[:-1].tolist(), axis=-1)

    @nn.compact
    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        c0, c1a, c1b, c2a, c2b, c3b = self.channels
        conv = functools.partial(STConv3D, fused=self.fused, dtype=self.dtype)
        point, sep = (1, 1, 1), dict(kernel_size=(3, 3, 3), padding=1, separable=True)
        if self.merge_pointwise:
            if not self.fused:
                raise ValueError("InceptionBlock.merge_pointwise needs fused=True (BatchNorm folded into the convs)")
            b0, b1, b2 = self._merged_pointwise(x, [("conv_b0", c0), ("conv_b1_a", c1a), ("conv_b2_a", c2a)])
        else:
            heads = (("conv_b0", c0), ("conv_b1_a", c1a), ("conv_b2_a", c2a))
            b0, b1, b2 = (conv(c, point, name=n)(x) for n, c in heads)
        branches = [
            b0,
            conv(c1b, name="conv_b1_b", **sep)(b1),
            conv(c2b, name="conv_b2_b", **sep)(b2),
            conv(c3b, point, name="conv_b3_b")(nn.max_pool(x, (3, 3, 3), padding=[(1, 1)] * 3)),
        ]
        gated = [SelfGating(self.dtype, name=f"gating_b{i}")(b) for i, b in enumerate(branches)]
        return jnp.concatenate(gated, axis=-1)


class TextModule(nn.Module):
    """MIL-NCE sentence embedding: word embedding -> fc1 ReLU -> max over tokens -> fc2 (pads included)."""

    vocab_size: int
    word_dim: int
    hidden: int
    embed_dim: int
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, tokens: jnp.ndarray) -> jnp.ndarray:
        x = nn.Embed(self.vocab_size, self.word_dim, dtype=self.dtype, name="word_embd")(tokens)
        x = nn.relu(nn.Dense(self.hidden, dtype=self.dtype, name="fc1")(x))
        return nn.Dense(self.embed_dim, dtype=self.dtype, name="fc2")(jnp.max(x, axis=1))


def space_to_depth(video: jnp.ndarray) -> jnp.ndarray:
    """[B, T, H, W, C] -> [B, T/2, H/2, W/2, 8C], channel index ((dt*2 + dh)*2 + dw)*C + c as in the checkpoint."""
    b, t, h, w, c = video.shape
    x = video.reshape(b, t // 2, 2, h // 2, 2, w // 2, 2, c)
    x = x.transpose(0, 1, 3, 5, 2, 4, 6, 7)
    return x.reshape(b, t // 2, h // 2, w // 2, 8 * c)


class S3DG(nn.Module):
    """S3D-G (space-to-depth variant) + text module; `__call__` embeds video, `embed_text` embeds tokens."""

    embed_dim: int = 512
    vocab_size: int = 66250
    word_dim: int = 300
    text_hidden: int = 2048
    fused: bool = True
    merge_pointwise: bool = False
    dtype: Any = jnp.float32

    def setup(self) -> None:
        conv = functools.partial(STConv3D, fused=self.fused, dtype=self.dtype)
        block = functools.partial(
            InceptionBlock, fused=self.fused, merge_pointwise=self.merge_pointwise, dtype=self.dtype
        )
        # torch pads (1, 2, 2) both sides and drops the first output in T, H, W: the same as (0,1), (1,2), (1,2).
        self.conv1 = conv(64, (2, 4, 4), padding=((0, 1), (1, 2), (1, 2)))
        self.conv_2b = conv(64, (1, 1, 1))
        self.conv_2c = conv(192, (3, 3, 3), padding=1, separable=True)
        self.gating = SelfGating(self.dtype)
        self.mixed_3b = block(INCEPTION_CHANNELS["mixed_3b"])
        self.mixed_3c = block(INCEPTION_CHANNELS["mixed_3c"])
        self.mixed_4b = block(INCEPTION_CHANNELS["mixed_4b"])
        self.mixed_4c = block(INCEPTION_CHANNELS["mixed_4c"])
        self.mixed_4d = block(INCEPTION_CHANNELS["mixed_4d"])
        self.mixed_4e = block(INCEPTION_CHANNELS["mixed_4e"])
        self.mixed_4f = block(INCEPTION_CHANNELS["mixed_4f"])
        self.mixed_5b = block(INCEPTION_CHANNELS["mixed_5b"])
        self.mixed_5c = block(INCEPTION_CHANNELS["mixed_5c"])
        self.fc = nn.Dense(self.embed_dim, dtype=self.dtype)
        self.text_module = TextModule(self.vocab_size, self.word_dim, self.text_hidden, self.embed_dim, self.dtype)

    def __call__(self, video: jnp.ndarray) -> jnp.ndarray:
        """video: float [B, T, H, W, 3] in [0, 1], T, H, W even -> float32 [B, embed_dim]."""
        x = self.conv1(space_to_depth(video.astype(self.dtype)))
        x = max_pool_tf_same(x, (1, 3, 3), (1, 2, 2))
        x = self.gating(self.conv_2c(self.conv_2b(x)))
        x = max_pool_tf_same(x, (1, 3, 3), (1, 2, 2))
        x = self.mixed_3c(self.mixed_3b(x))
        x = max_pool_tf_same(x, (3, 3, 3), (2, 2, 2))
        for block in (self.mixed_4b, self.mixed_4c, self.mixed_4d, self.mixed_4e, self.mixed_4f):
            x = block(x)
        x = max_pool_tf_same(x, (2, 2, 2), (2, 2, 2))
        x = self.mixed_5c(self.mixed_5b(x))
        return self.fc(jnp.mean(x, axis=(1, 2, 3))).astype(jnp.float32)

    def embed_text(self, tokens: jnp.ndarray) -> jnp.ndarray:
        """tokens: int [P, L] word ids (0 = pad) -> float32 [P, embed_dim]."""
        return self.text_module(tokens).astype(jnp.float32)

    def embed_both(self, video: jnp.ndarray, tokens: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        """Both towers in one call, so `init` creates every parameter."""
        return self(video), self.embed_text(tokens)
