"""robocot_jax: RoboCoT rewards + DrQ-v2 self-imitation on MJX MetaWorld, in JAX."""

import contextlib
import importlib.util
import sys

__version__ = "0.1.0"


def _import_mjx_quietly() -> None:
    """mujoco.mjx prints "Failed to import warp" to *stdout* when warp-lang is absent (mjx 3.6), which breaks
    the JSON-lines output of our CLIs (`bench ... --json`, `envs.check --json`); import it once with that
    print sent to stderr. Nothing happens without jax/mujoco, with warp installed, or once mjx is loaded."""
    if "mujoco.mjx" in sys.modules or importlib.util.find_spec("warp") is not None:
        return
    if importlib.util.find_spec("jax") is None or importlib.util.find_spec("mujoco") is None:
        return
    with contextlib.redirect_stdout(sys.stderr):
        try:
            import mujoco.mjx  # noqa: F401
        except ImportError:
            pass


_import_mjx_quietly()
