"""Importing the package keeps stdout clean, so `--json` CLIs print JSON lines only."""

import subprocess
import sys


def test_mjx_import_noise_goes_to_stderr():
    """mjx 3.6 prints "Failed to import warp" to stdout when warp-lang is absent; after `import robocot_jax`
    that goes to stderr (without warp installed this fails if the package's quiet import is removed)."""
    code = "import robocot_jax; from mujoco import mjx; print('ok')"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert result.stdout == "ok\n", result.stdout
