"""Atomic file writes for caches shared by concurrent processes (scene builds, rollouts, corpus, VLM answers).

Each writer gets its own temporary file in the target's folder and renames it over the target when the
write is complete, so a reader never sees a half-written file and two processes building the same cache
entry at once (two training runs starting together) never collide on one temporary name.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a fresh temporary path beside `path` (ending in `suffix`, for writers that check the extension);
    on a clean exit it replaces `path`, on an error it is removed and `path` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp{suffix}"
    # O_EXCL: the name is this writer's alone; mode 0666 less the umask, as open() gives (mkstemp's would be 0600)
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
