"""CLIP BPE tokenizer on a synthetic merges file; expected ids worked out by hand below."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from robocot_jax.encoders.clip_tokenizer import ClipTokenizer, bytes_to_unicode


@pytest.fixture()
def tokenizer(tmp_path):
    # ranks: (h,e)=0, (l,l)=1, (he,ll)=2, (l,o</w>)=3 -> ids 512..515; SOT 516, EOT 517.
    path = tmp_path / "bpe_simple_vocab_16e6.txt.gz"
    with gzip.open(path, "wt", encoding="utf-8") as handle:
        handle.write("#version: 0.2\nh e\nl l\nhe ll\nl o</w>\n")
    return ClipTokenizer.from_file(path)


def test_byte_map_is_a_bijection_with_printables_first():
    table = bytes_to_unicode()
    assert len(set(table.values())) == 256
    assert list(table.values())[:3] == ["!", '"', "#"] and table[ord("a")] == "a"


def test_merges_and_ids(tokenizer):
    assert (tokenizer.sot, tokenizer.eot) == (516, 517)
    # "hello": h e l l o</w> -> (h,e) -> he l l o</w> -> (l,l) -> he ll o</w> -> (he,ll) -> hell o</w>; stop
    # ("hell","o</w>") is no merge.  'o' is printable #78 (ord 111 - 33) -> 'o</w>' = 256 + 78 = 334.
    assert tokenizer.bpe("hello") == ["hell", "o</w>"]
    # "!" -> "!</w>" = 256 + 0.  "low": (l,o) and (o,w</w>) are no merges -> l=75, o=78, w</w>=256+86.
    assert tokenizer.encode("Hello  hello!") == [514, 334, 514, 334, 256]
    assert tokenizer.encode("low") == [75, 78, 342]
    # "é" = bytes C3 A9: C3 is printable #(94 + 12 + 195 - 174) = 127, A9 is #(94 + 169 - 161) = 102.
    assert tokenizer.encode("é") == [127, 256 + 102]
    # HTML entities are unescaped: "&amp;" -> "&" (printable #5) -> "&</w>" = 261.
    assert tokenizer.encode("&amp;") == [261]


def test_tokenize_pads_and_truncates_with_eot(tokenizer):
    out = tokenizer.tokenize(["hello hello!", "hello hello!"], context_length=8)
    np.testing.assert_array_equal(out[0], [516, 514, 334, 514, 334, 256, 517, 0])
    assert out.dtype == np.int32 and out.shape == (2, 8)
    np.testing.assert_array_equal(tokenizer.tokenize(["hello hello!"], context_length=5)[0], [516, 514, 334, 514, 517])
    assert np.all(np.argmax(out, axis=1) == 6)  # EOT is the argmax the text tower pools at
    with pytest.raises(TypeError, match="list of strings"):
        tokenizer.tokenize("hello")


def test_bad_merges_file(tmp_path):
    path = tmp_path / "merges.txt"
    path.write_text("#version\nh e x\n", encoding="utf-8")
    with pytest.raises(ValueError, match="line 2 must be a merge"):
        ClipTokenizer.from_file(path)
    with pytest.raises(FileNotFoundError, match="merges file not found"):
        ClipTokenizer.from_file(tmp_path / "absent.gz")
