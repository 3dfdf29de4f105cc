"""Orbax checkpoints of the whole training state (agent, optimizers, replay, keys) plus JSON metadata.

Orbax writes each step to a temporary folder and renames it when complete, so a run killed mid-save
leaves the previous checkpoint intact; `keep` bounds how many are kept.  Steps are frames done.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import orbax.checkpoint as ocp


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

    def close(self) -> None:
        self.manager.close()
