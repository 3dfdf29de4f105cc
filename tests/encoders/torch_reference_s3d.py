"""Test-only PyTorch S3D-G + MIL-NCE text module, written from the architecture's public description.

Same state-dict keys as `s3d_howto100m.pth` (conv1.conv1.weight, mixed_4b.conv_b1_b.bn2.running_var,
text_module.word_embd.weight, ...), channels-first (B, 3, T, H, W) input in [0, 1], torch's own padding
conventions (symmetric conv padding then a crop after conv1; constant-0 pad + ceil-mode max pool for the
TF-"same" pools) so that the Flax port is checked against them, not against itself.
Needs torch (`.venv/bin/pip install torch==2.13.0`); it is not a project dependency.
"""

from __future__ import annotations

import torch
from torch import nn

from robocot_jax.encoders.s3d_model import INCEPTION_CHANNELS


class Unit(nn.Module):
    """conv -> BN -> ReLU, the (t, h, w) kernel split in two (spatial conv1, temporal conv2) when separable."""

    def __init__(self, cin: int, cout: int, kernel, padding=0, separable: bool = False):
        super().__init__()
        t, h, w = kernel
        p = (padding,) * 3 if isinstance(padding, int) else padding
        self.separable = separable
        first = ((1, h, w), (0, p[1], p[2])) if separable else (kernel, p)
        self.conv1 = nn.Conv3d(cin, cout, first[0], padding=first[1], bias=False)
        self.bn1 = nn.BatchNorm3d(cout, eps=1e-5)
        if separable:
            self.conv2 = nn.Conv3d(cout, cout, (t, 1, 1), padding=(p[0], 0, 0), bias=False)
            self.bn2 = nn.BatchNorm3d(cout, eps=1e-5)

    def forward(self, x):
        x = torch.relu(self.bn1(self.conv1(x)))
        return torch.relu(self.bn2(self.conv2(x))) if self.separable else x


class Gate(nn.Module):
    def __init__(self, channels: int):
        super().__init__()
        self.fc = nn.Linear(channels, channels)

    def forward(self, x):
        return x * torch.sigmoid(self.fc(x.mean(dim=(2, 3, 4))))[:, :, None, None, None]


class TFSamePool(nn.Module):
    """Zero padding of k - s split low/high in each of T, H, W, then MaxPool3d(ceil_mode=True)."""

    def __init__(self, kernel, stride):
        super().__init__()
        pads = []
        for k, s in zip(kernel, stride):
            along = max(k - s, 0)
            pads.append((along // 2, along - along // 2))
        (t0, t1), (h0, h1), (w0, w1) = pads
        self.pad = nn.ConstantPad3d((w0, w1, h0, h1, t0, t1), 0.0)
        self.pool = nn.MaxPool3d(kernel, stride, ceil_mode=True)

    def forward(self, x):
        return self.pool(self.pad(x))


class Mixed(nn.Module):
    def __init__(self, cin: int, channels):
        super().__init__()
        c0, c1a, c1b, c2a, c2b, c3b = channels
        self.conv_b0 = Unit(cin, c0, (1, 1, 1))
        self.conv_b1_a = Unit(cin, c1a, (1, 1, 1))
        self.conv_b1_b = Unit(c1a, c1b, (3, 3, 3), 1, separable=True)
        self.conv_b2_a = Unit(cin, c2a, (1, 1, 1))
        self.conv_b2_b = Unit(c2a, c2b, (3, 3, 3), 1, separable=True)
        self.maxpool_b3 = nn.MaxPool3d(3, stride=1, padding=1)
        self.conv_b3_b = Unit(cin, c3b, (1, 1, 1))
        for i, c in enumerate((c0, c1b, c2b, c3b)):
            setattr(self, f"gating_b{i}", Gate(c))
        self.out_channels = c0 + c1b + c2b + c3b

    def forward(self, x):
        branches = (
            self.conv_b0(x),
            self.conv_b1_b(self.conv_b1_a(x)),
            self.conv_b2_b(self.conv_b2_a(x)),
            self.conv_b3_b(self.maxpool_b3(x)),
        )
        return torch.cat([getattr(self, f"gating_b{i}")(b) for i, b in enumerate(branches)], dim=1)


class Text(nn.Module):
    def __init__(self, vocab_size: int, embed_dim: int, word_dim: int = 300, hidden: int = 2048):
        super().__init__()
        self.word_embd = nn.Embedding(vocab_size, word_dim)
        self.fc1 = nn.Linear(word_dim, hidden)
        self.fc2 = nn.Linear(hidden, embed_dim)

    def forward(self, ids):
        return self.fc2(torch.relu(self.fc1(self.word_embd(ids))).max(dim=1).values)


class TorchS3DG(nn.Module):
    def __init__(self, vocab_size: int = 66250, embed_dim: int = 512):
        super().__init__()
        self.conv1 = Unit(24, 64, (2, 4, 4), padding=(1, 2, 2))
        self.conv_2b = Unit(64, 64, (1, 1, 1))
        self.conv_2c = Unit(64, 192, (3, 3, 3), 1, separable=True)
        self.gating = Gate(192)
        cin = 192
        for name, channels in INCEPTION_CHANNELS.items():
            block = Mixed(cin, channels)
            setattr(self, name, block)
            cin = block.out_channels
        self.pools = {"2a": TFSamePool((1, 3, 3), (1, 2, 2)), "3a": TFSamePool((1, 3, 3), (1, 2, 2)),
                      "4a": TFSamePool((3, 3, 3), (2, 2, 2)), "5a": TFSamePool((2, 2, 2), (2, 2, 2))}
        self.fc = nn.Linear(cin, embed_dim)
        self.text_module = Text(vocab_size, embed_dim)

    @staticmethod
    def space_to_depth(x):
        b, c, t, h, w = x.shape
        x = x.view(b, c, t // 2, 2, h // 2, 2, w // 2, 2).permute(0, 3, 5, 7, 1, 2, 4, 6)
        return x.reshape(b, 8 * c, t // 2, h // 2, w // 2)

    def forward(self, video):
        x = self.conv1(self.space_to_depth(video))[:, :, 1:, 1:, 1:]
        x = self.pools["2a"](x)
        x = self.gating(self.conv_2c(self.conv_2b(x)))
        x = self.pools["3a"](x)
        x = self.mixed_3c(self.mixed_3b(x))
        x = self.pools["4a"](x)
        for name in ("mixed_4b", "mixed_4c", "mixed_4d", "mixed_4e", "mixed_4f"):
            x = getattr(self, name)(x)
        x = self.pools["5a"](x)
        x = self.mixed_5c(self.mixed_5b(x))
        return self.fc(x.mean(dim=(2, 3, 4)))


def randomize(model: nn.Module, seed: int) -> None:
    """Random weights and BatchNorm running stats (so the fold and the stats mapping are exercised)."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for module in model.modules():
            if isinstance(module, nn.BatchNorm3d):
                module.weight.copy_(torch.rand(module.weight.shape, generator=gen) + 0.5)
                module.bias.copy_(torch.randn(module.bias.shape, generator=gen) * 0.1)
                module.running_mean.copy_(torch.randn(module.running_mean.shape, generator=gen) * 0.1)
                module.running_var.copy_(torch.rand(module.running_var.shape, generator=gen) + 0.5)
            elif isinstance(module, nn.Conv3d):
                fan_in = module.weight[0].numel()
                module.weight.copy_(torch.randn(module.weight.shape, generator=gen) * (2.0 / fan_in) ** 0.5)
            elif isinstance(module, nn.Linear):
                module.weight.copy_(torch.randn(module.weight.shape, generator=gen) / module.in_features**0.5)
                module.bias.copy_(torch.randn(module.bias.shape, generator=gen) * 0.1)
