"""VLM client against a real loopback chat-completions server: good, malformed, slow, 500 and 429 answers."""

import logging
import time

import numpy as np
import pytest
from planner_testkit import TEST_KEY, Reply

from robocot_jax.planner.vlm_client import (
    VLMAnswerError, VLMClient, VLMConfig, VLMError, VLMHTTPError, image_digest, user_message,
)

pytestmark = pytest.mark.timeout(120)  # every loop and server here is bounded; this is a backstop


def _frame(value=0):
    frame = np.zeros((24, 32, 3), np.uint8)
    frame[..., 0] = value
    frame[3, 5] = (1, 2, 3)
    return frame


def test_good_answer_with_image_part_and_auth_header(vlm_server):
    vlm_server.script(Reply("the drawer is open"))
    answer = vlm_server.client().chat([user_message("describe", [_frame(200)])])
    assert answer == "the drawer is open"
    (request,) = vlm_server.requests
    assert request.path == "/v1/chat/completions"
    assert request.headers["Authorization"] == f"Bearer {TEST_KEY}"
    assert request.body["model"] == "test-vlm" and request.body["temperature"] == 0.0
    parts = request.body["messages"][0]["content"]
    assert [p["type"] for p in parts] == ["text", "image_url"] and parts[0]["text"] == "describe"
    (image,) = request.images()
    np.testing.assert_array_equal(image, _frame(200))  # the PNG round-trips the exact pixels


def test_content_as_list_of_parts_is_joined(vlm_server):
    vlm_server.script(Reply(raw=b'{"choices": [{"message": {"content": [{"type": "text", "text": "a"},'
                             b' {"type": "text", "text": "b"}]}}]}'))
    assert vlm_server.client().chat([user_message("x")]) == "ab"


@pytest.mark.parametrize("raw", [b"not json at all", b'{"choices": []}', b'{"choices": [{"message": {}}]}',
                                 b'{"choices": [{"message": {"content": "   "}}]}'])
def test_malformed_answer_is_a_clear_error_without_retry(vlm_server, raw):
    vlm_server.script(Reply(raw=raw))
    with pytest.raises(VLMAnswerError, match="VLM endpoint http://127.0.0.1:.*/chat/completions sent"):
        vlm_server.client().chat([user_message("x")])
    assert len(vlm_server.requests) == 1


def test_http_500_is_retried_then_succeeds(vlm_server):
    vlm_server.script(Reply(status=500, raw=b'{"error": "boom"}'), Reply(status=503, raw=b"busy"), Reply("ok"))
    assert vlm_server.client(max_retries=2).chat([user_message("x")]) == "ok"
    assert len(vlm_server.requests) == 3


def test_http_500_gives_up_after_bounded_retries(vlm_server):
    vlm_server.rule = lambda request: Reply(status=500, raw=b'{"error": "boom"}')
    with pytest.raises(VLMError, match=r"HTTP 500.*boom.*gave up after 3 tries"):
        vlm_server.client(max_retries=2).chat([user_message("x")])
    assert len(vlm_server.requests) == 3


def test_http_400_is_not_retried(vlm_server):
    vlm_server.script(Reply(status=400, raw=b'{"error": "bad model"}'))
    with pytest.raises(VLMHTTPError, match="HTTP 400") as info:
        vlm_server.client().chat([user_message("x")])
    assert info.value.status == 400 and len(vlm_server.requests) == 1


def test_429_honours_retry_after(vlm_server):
    vlm_server.script(Reply(status=429, raw=b"slow down", headers={"Retry-After": "0.3"}), Reply("ok"))
    start = time.monotonic()
    assert vlm_server.client(backoff_s=0.01, max_backoff_s=1.0).chat([user_message("x")]) == "ok"
    assert time.monotonic() - start >= 0.3  # waited the server's Retry-After, not the 0.01 s backoff
    assert len(vlm_server.requests) == 2


def test_slow_answer_times_out_and_is_retried(vlm_server):
    vlm_server.script(Reply("late", delay_s=1.0), Reply("on time"))
    assert vlm_server.client(timeout_s=0.3).chat([user_message("x")]) == "on time"
    vlm_server.script(*[Reply("late", delay_s=1.0)] * 2)
    with pytest.raises(VLMError, match=r"timed out after 0.3s \(gave up after 2 tries\)"):
        vlm_server.client(timeout_s=0.3, max_retries=1).chat([user_message("x")])


def test_unreachable_endpoint(vlm_server):
    url = vlm_server.base_url
    vlm_server.stop()
    with pytest.raises(VLMError, match="cannot reach VLM endpoint"):
        vlm_server.client(base_url=url, max_retries=0).chat([user_message("x")])


def test_rate_limit_spaces_requests(vlm_server):
    client = vlm_server.client(requests_per_minute=600)  # one request per 0.1 s
    start = time.monotonic()
    for _ in range(4):
        client.chat([user_message("x")])
    assert time.monotonic() - start >= 0.3


def test_api_key_never_in_logs_errors_or_repr(vlm_server, caplog):
    caplog.set_level(logging.DEBUG)
    vlm_server.rule = lambda request: Reply(status=500, raw=f'{{"error": "bad key {TEST_KEY}"}}'.encode())
    client = vlm_server.client(max_retries=1)
    with pytest.raises(VLMError) as info:
        client.chat([user_message("x")])
    vlm_server.script(Reply(raw=f"garbage {TEST_KEY}".encode()))
    with pytest.raises(VLMAnswerError) as answer_info:
        client.chat([user_message("x")])
    texts = [str(info.value), str(info.value.__cause__), str(answer_info.value), caplog.text,
             repr(client), repr(client.config)]
    assert "retry 1/1" in caplog.text and "***" in str(info.value)
    assert all(TEST_KEY not in text for text in texts)


def test_hosted_default_endpoint_needs_a_key():
    client = VLMClient(VLMConfig(api_key=""))
    with pytest.raises(VLMError, match="needs an API key: set ROBOCOT_VLM_API_KEY or OPENAI_API_KEY"):
        client.chat([user_message("x")])  # refused before any network access


def test_config_from_env_and_bad_values(monkeypatch):
    monkeypatch.setenv("ROBOCOT_VLM_BASE_URL", "http://localhost:11434/v1")
    monkeypatch.setenv("ROBOCOT_VLM_MODEL", "llava")
    monkeypatch.delenv("ROBOCOT_VLM_API_KEY", raising=False)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-env")
    cfg = VLMConfig.from_env(timeout_s=5.0, model=None)
    assert (cfg.base_url, cfg.model, cfg.timeout_s) == ("http://localhost:11434/v1", "llava", 5.0)
    assert cfg.api_key == "sk-env"
    assert "sk-env" not in repr(cfg)
    with pytest.raises(ValueError, match="base_url must start with http:// or https://; got 'localhost'"):
        VLMConfig(base_url="localhost")
    with pytest.raises(ValueError, match="timeout_s must be > 0; got 0"):
        VLMConfig(timeout_s=0)


def test_image_digest_depends_on_pixels_and_shape():
    assert image_digest(_frame(1)) == image_digest(_frame(1))
    assert image_digest(_frame(1)) != image_digest(_frame(2))
    assert image_digest(np.zeros((2, 3, 3), np.uint8)) != image_digest(np.zeros((3, 2, 3), np.uint8))
    with pytest.raises(ValueError, match=r"image must be uint8 \[H, W, 3\]; got float32"):
        user_message("x", [np.zeros((4, 4, 3), np.float32)])
