"""CLIP's byte-level BPE tokenizer (OpenAI `simple_tokenizer.py` semantics), host side, no extra packages.

Vocabulary, as OpenAI builds it from the gzip merges file (`bpe_simple_vocab_16e6.txt.gz`; line 1 is a
header, then one merge "a b" per line, at most 48,894 used): the 256 byte symbols, the same with `</w>`, one
entry per merge, then `<|startoftext|>` and `<|endoftext|>` (49,408 ids for the real file).  Text is
HTML-unescaped, whitespace-collapsed, lower-cased and split by CLIP's pattern; each piece's UTF-8 bytes are
mapped to symbols and merged by rank.  `tokenize` gives `[P, 77]` int32: SOT, tokens, EOT, zero padding; too
long texts are cut and end with EOT (as open_clip).  Differences from OpenAI: no `ftfy` repair, and the
pattern uses Python's `re` (letters = `[^\\W\\d_]`, numbers = `\\d`, i.e. Unicode Nd rather than `\\p{N}`),
which splits ordinary English prompts identically.
"""

from __future__ import annotations

import functools
import gzip
import html
import re
from pathlib import Path
from typing import Sequence

import numpy as np

SOT, EOT = "<|startoftext|>", "<|endoftext|>"
MAX_MERGES = 49152 - 256 - 2
PATTERN = re.compile(
    r"""<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[^\W\d_]+|\d|(?:[^\s\w]|_)+""",
    re.IGNORECASE,
)


@functools.lru_cache(maxsize=1)
def bytes_to_unicode() -> dict[int, str]:
    """Byte -> printable unicode symbol, the reversible map GPT-2/CLIP BPE works on."""
    printable = [*range(ord("!"), ord("~") + 1), *range(ord("¡"), ord("¬") + 1), *range(ord("®"), ord("ÿ") + 1)]
    codes = printable[:]
    extra = 0
    for byte in range(256):
        if byte not in printable:
            printable.append(byte)
            codes.append(256 + extra)
            extra += 1
    return dict(zip(printable, (chr(c) for c in codes)))


def clean_text(text: str) -> str:
    return re.sub(r"\s+", " ", html.unescape(html.unescape(text))).strip().lower()


class ClipTokenizer:
    def __init__(self, merges: Sequence[tuple[str, str]]):
        symbols = list(bytes_to_unicode().values())
        vocab = symbols + [s + "</w>" for s in symbols] + ["".join(m) for m in merges] + [SOT, EOT]
        self.encoder = {token: i for i, token in enumerate(vocab)}
        self.ranks = {tuple(m): i for i, m in enumerate(merges)}
        self.sot, self.eot = self.encoder[SOT], self.encoder[EOT]
        self._cache: dict[str, list[str]] = {}

    @classmethod
    def from_file(cls, path: str | Path) -> "ClipTokenizer":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"CLIP BPE merges file not found: {path}")
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt", encoding="utf-8") as handle:
            lines = handle.read().split("\n")[1 : MAX_MERGES + 1]
        merges = []
        for number, line in enumerate(lines, start=2):
            if not line.strip():
                continue
            parts = line.split()
            if len(parts) != 2:
                raise ValueError(f"{path}: line {number} must be a merge 'a b'; got {line!r}")
            merges.append((parts[0], parts[1]))
        return cls(merges)

    def bpe(self, piece: str) -> list[str]:
        """Merge one pre-tokenised piece (already byte-mapped) into BPE symbols."""
        if piece in self._cache:
            return self._cache[piece]
        word = list(piece[:-1]) + [piece[-1] + "</w>"]
        while len(word) > 1:
            pairs = {(word[i], word[i + 1]) for i in range(len(word) - 1)}
            best = min(pairs, key=lambda pair: self.ranks.get(pair, float("inf")))
            if best not in self.ranks:
                break
            merged, i = [], 0
            while i < len(word):
                if i < len(word) - 1 and (word[i], word[i + 1]) == best:
                    merged.append(word[i] + word[i + 1])
                    i += 2
                else:
                    merged.append(word[i])
                    i += 1
            word = merged
        self._cache[piece] = word
        return word

    def encode(self, text: str) -> list[int]:
        """Token ids of `text` (no SOT/EOT)."""
        byte_map = bytes_to_unicode()
        ids: list[int] = []
        for piece in PATTERN.findall(clean_text(text)):
            mapped = "".join(byte_map[b] for b in piece.encode("utf-8"))
            ids.extend(self.encoder[symbol] for symbol in self.bpe(mapped))
        return ids

    def tokenize(self, texts: Sequence[str], context_length: int = 77) -> np.ndarray:
        """`[P, context_length]` int32: SOT, ids, EOT, zeros (cut texts end in EOT)."""
        if isinstance(texts, str):
            raise TypeError("tokenize takes a list of strings; got one string")
        out = np.zeros((len(texts), context_length), np.int32)
        for row, text in enumerate(texts):
            ids = [self.sot] + self.encode(text) + [self.eot]
            if len(ids) > context_length:
                ids = ids[: context_length - 1] + [self.eot]
            out[row, : len(ids)] = ids
        return out
