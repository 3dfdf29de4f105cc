"""Shared pytest setup: CPU-friendly JAX, persistent compilation cache, offscreen rendering."""

import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

from robocot_jax.utils.jax_setup import enable_compilation_cache, setup_rendering  # noqa: E402

setup_rendering()
enable_compilation_cache()
