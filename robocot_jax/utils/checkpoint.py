"""Orbax checkpoints of the whole training state (agent, optimizers, replay, keys) plus JSON metadata.

Orbax writes each step to a temporary folder and renames it when complete, so a run killed mid-save
leaves the previous checkpoint intact; `keep` bounds how many are kept.  Steps are frames done.  A checkpoint
damaged later (a file truncated or lost) fails to read back: `restore_newest_intact` then takes the newest one that
reads, and `set_aside` moves a damaged one out of the manager's folder (kept, not deleted).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import jax
import orbax.checkpoint as ocp

from robocot_jax.utils.errors import first_line


class Checkpointer:
    def __init__(self, directory: str | Path, keep: int):
        options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True)
        self.manager = ocp.CheckpointManager(Path(directory).absolute(), options=options)

    def save(self, step: int, state: Any, meta: dict) -> None:
        """Blocking save (returns once the checkpoint is complete on disk)."""
        args = ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta))
        self.manager.save(step, args=args, force=True)
        self.manager.wait_until_finished()

    def latest_step(self) -> int | None:
        return self.manager.latest_step()

    def steps(self) -> list[int]:
        return sorted(self.manager.all_steps())

    def _step(self, step: int | None) -> int:
        step = self.latest_step() if step is None else step
        if step is None:
            raise FileNotFoundError(f"no checkpoint under {self.manager.directory}")
        return step

    def read_meta(self, step: int | None = None) -> dict:
        """The JSON metadata alone (latest step by default): checks a resume's settings before the state's
        restore, whose tree error would not name the setting that differs."""
        return self.manager.restore(self._step(step), args=ocp.args.Composite(meta=ocp.args.JsonRestore())).meta

    def restore(self, like: Any, step: int | None = None) -> tuple[Any, dict]:
        """Restore into the structure/shapes/dtypes of `like` (a freshly initialised state)."""
        step = self._step(step)
        abstract = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), like)
        args = ocp.args.Composite(state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore())
        restored = self.manager.restore(step, args=args)
        return restored.state, restored.meta

    def restore_newest_intact(self, like: Any) -> tuple[Any, dict, int, list[tuple[int, str]]]:
        """(state, meta, step, failed): the newest checkpoint that reads back whole, after the newer ones that did not
        ([(step, the error's first line)]).  FileNotFoundError when there is none, ValueError when none reads."""
        failed = []
        for step in sorted(self.manager.all_steps(), reverse=True):
            try:
                state, meta = self.restore(like, step)
            except Exception as err:  # noqa: BLE001 -- orbax and tensorstore raise many types for one damaged file
                failed.append((step, first_line(err)))
                continue
            return state, meta, step, failed
        if not failed:
            raise FileNotFoundError(f"no checkpoint under {self.manager.directory}")
        raise ValueError(f"no checkpoint under {self.manager.directory} reads back: "
                         + "; ".join(f"step {step}: {error}" for step, error in failed))

    def close(self) -> None:
        self.manager.close()


def set_aside(directory: str | Path, step: int, to: str | Path) -> Path:
    """Move checkpoint `step` out of `directory` into the folder `to` (a fresh name if one is there); returns it."""
    target = Path(to) / str(step)
    n = 1
    while target.exists():
        target, n = Path(to) / f"{step}.{n}", n + 1
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(Path(directory) / str(step)), str(target))
    return target
