"""Word-level tokenizer for the small default encoder: the vocabulary is a word list stored with the weights.

Text is lower-cased and split by `[\\w']+` (as S3D's MIL-NCE tokenizer).  Ids: 0 = padding, 1 = UNK (any word
not in the list), word i of the list = i + 2.  Texts longer than `context_length` words are cut.
"""

from __future__ import annotations

import re
from typing import Sequence

import numpy as np

PAD_ID, UNK_ID, FIRST_WORD_ID = 0, 1, 2
WORD = re.compile(r"[\w']+")


def split_words(text: str) -> list[str]:
    return WORD.findall(text.lower())


def build_vocab(texts: Sequence[str], min_count: int = 1) -> list[str]:
    """Sorted distinct words of `texts` seen at least `min_count` times (a vocabulary for training)."""
    counts: dict[str, int] = {}
    for text in texts:
        for word in split_words(text):
            counts[word] = counts.get(word, 0) + 1
    return sorted(w for w, c in counts.items() if c >= min_count)


class WordTokenizer:
    def __init__(self, words: Sequence[str], context_length: int):
        words = list(words)
        bad = [w for w in words if split_words(w) != [w]]
        if bad:
            raise ValueError(f"vocabulary words must be lower-case single [\\w']+ words; bad entries: {bad[:10]}")
        if len(set(words)) != len(words):
            dupes = sorted({w for w in words if words.count(w) > 1})
            raise ValueError(f"vocabulary has duplicate words: {dupes[:10]}")
        if context_length < 1:
            raise ValueError(f"context_length must be >= 1; got {context_length}")
        self.words = words
        self.ids = {w: i + FIRST_WORD_ID for i, w in enumerate(words)}
        self.context_length = context_length

    @property
    def vocab_size(self) -> int:
        return len(self.words) + FIRST_WORD_ID

    def tokenize(self, texts: Sequence[str]) -> np.ndarray:
        """`[P, context_length]` int32 ids, 0-padded."""
        if isinstance(texts, str):
            raise TypeError("tokenize takes a list of strings; got one string")
        out = np.zeros((len(texts), self.context_length), np.int32)
        for row, text in enumerate(texts):
            ids = [self.ids.get(w, UNK_ID) for w in split_words(text)][: self.context_length]
            out[row, : len(ids)] = ids
        return out

    def to_text(self) -> str:
        """The vocabulary file's contents: one word per line."""
        return "\n".join(self.words) + "\n"

    @staticmethod
    def words_from_text(text: str) -> list[str]:
        return [line for line in text.split("\n") if line]
