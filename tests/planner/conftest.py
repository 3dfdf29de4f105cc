"""Fixtures for the planner tests: the scripted loopback VLM server (see planner_testkit.py), a temp cache."""

import pytest
from planner_testkit import ScriptedVLMServer


@pytest.fixture
def vlm_server():
    server = ScriptedVLMServer().start()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def vlm_cache_root(tmp_path, monkeypatch):
    """Point the project cache (cache_dir()) at a temp folder so tests never touch .cache/vlm."""
    monkeypatch.setenv("ROBOCOT_JAX_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"
