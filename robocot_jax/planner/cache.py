"""On-disk cache of VLM answers, so a run that asked a VLM once is reproducible offline afterwards.

Entries live under `cache_dir()/vlm/<kind>/<key>.json`; the key is a hash of the request's identity
(model, template text hash, task, image hash, ...), passed in as plain fields. The API key is never a field.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

from robocot_jax.utils.jax_setup import cache_dir


def text_digest(text: str) -> str:
    """Short content hash of a template or prompt text."""
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class AnswerCache:
    """`get(fields) -> str | None`, `put(fields, answer)`; one JSON file per entry, written atomically."""

    def __init__(self, kind: str, root: str | Path | None = None):
        self.folder = Path(root) if root is not None else cache_dir() / "vlm" / kind

    @staticmethod
    def key(fields: Mapping[str, Any]) -> str:
        return hashlib.sha256(json.dumps(dict(fields), sort_keys=True).encode()).hexdigest()[:32]

    def path(self, fields: Mapping[str, Any]) -> Path:
        return self.folder / f"{self.key(fields)}.json"

    def get(self, fields: Mapping[str, Any]) -> str | None:
        path = self.path(fields)
        if not path.is_file():
            return None
        entry = json.loads(path.read_text())
        if entry.get("fields") != dict(fields):  # a hash collision or a hand-edited file
            return None
        return entry["answer"]

    def put(self, fields: Mapping[str, Any], answer: str) -> Path:
        path = self.path(fields)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump({"fields": dict(fields), "answer": answer}, f, indent=1)
        os.replace(tmp, path)
        return path
