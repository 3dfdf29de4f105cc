"""Atomic file writes for caches shared by concurrent processes (scene builds, rollouts, corpus, VLM answers).

Each writer gets its own temporary file in the target's folder and renames it over the target when the
write is complete, so a reader never sees a half-written file and two processes building the same cache
entry at once (two training runs starting together) never collide on one temporary name.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


_UMASK = os.umask(0o022)
os.umask(_UMASK)  # read once at import (reading it means setting it)
_CREATE_MODE = 0o666 & ~_UMASK


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a fresh temporary path beside `path` (ending in `suffix`, for writers that check the extension);
    on a clean exit it replaces `path`, on an error it is removed and `path` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{suffix}")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _CREATE_MODE)  # mkstemp makes 0600 files; caches are shared like any file open() makes
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
