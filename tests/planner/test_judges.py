"""Success judges: one interface for gt, encoder (tiny fake Encoder) and vlm (loopback server)."""

import concurrent.futures
import logging

import numpy as np
import pytest
from planner_testkit import TEST_KEY, Reply, fake_encoder

from robocot_jax.planner.answers import AnswerCache, parse_judge_answer
from robocot_jax.planner.judges import JudgeResult, make_judge
from robocot_jax.planner.vlm_client import VLMAnswerError, VLMError

TASK = "drawer-open-v3"  # success "the drawer is open", 3 failure prompts

pytestmark = pytest.mark.timeout(120)  # every loop and server here is bounded; this is a backstop


def _frames(reds):
    """One 16x16 frame per value: red channel = value, blue = 255 - value."""
    frames = np.zeros((len(reds), 16, 16, 3), np.uint8)
    frames[..., 0] = np.asarray(reds, np.uint8)[:, None, None]
    frames[..., 2] = 255 - frames[..., 0]
    return frames


def test_gt_judge_passes_the_simulator_flags_through():
    judge = make_judge("gt")
    result = judge(_frames([0, 0, 0]), TASK, sim_success=[True, False, True])
    assert isinstance(result, JudgeResult)
    np.testing.assert_array_equal(result.success, [True, False, True])
    np.testing.assert_array_equal(result.confidence, [1.0, 0.0, 1.0])
    assert judge.judge_async(None, TASK, sim_success=np.array([False])).result().success.tolist() == [False]
    with pytest.raises(ValueError, match="gt judge: needs sim_success"):
        judge(_frames([0]), TASK)
    with pytest.raises(ValueError, match=r"sim_success must be bool \[N\] with N = 2 frames; got shape \(3,\)"):
        judge(_frames([0, 0]), TASK, sim_success=[True, True, False])


def test_encoder_judge_scores_success_against_failures():
    encoder = fake_encoder()
    judge = make_judge("encoder", encoder=encoder, params=encoder.init(None), threshold=0.5, batch_size=2)
    result = judge(_frames([255, 0, 230, 10, 128]), TASK)
    np.testing.assert_array_equal(result.success, [True, False, True, False, False])
    # eq.-3 form at tau = 1: the red frame scores 10 for the success prompt and 0 for each of 3 failures.
    np.testing.assert_allclose(result.confidence[0], np.exp(10) / (np.exp(10) + 3), rtol=1e-5)
    assert result.confidence.dtype == np.float32 and result.confidence[1] < 1e-4
    clip = np.repeat(_frames([255])[:, None], 2, axis=1)  # [N, T, H, W, 3] clips are accepted as they are
    assert judge(clip, TASK).success.tolist() == [True]
    long_clip = _frames([255, 0, 0, 0, 255])[None]  # T = 5 -> the encoder's 2 frames: the first and the last
    np.testing.assert_array_equal(judge.clips(long_clip), long_clip[:, [0, 4]])
    assert judge(long_clip, TASK).success.tolist() == [True]  # all five frames averaged would read blue
    future = judge.judge_async(_frames([255, 0]), TASK)
    assert isinstance(future, concurrent.futures.Future) and future.result().success.tolist() == [True, False]


def test_encoder_judge_cosine_and_bad_input():
    encoder = fake_encoder("cosine")
    judge = make_judge("encoder", encoder=encoder, params=encoder.init(None))
    assert judge.temperature == 0.01 and judge(_frames([250, 5]), TASK).success.tolist() == [True, False]
    with pytest.raises(ValueError, match=r"final_frames must be uint8 \[N, H, W, 3\]; got float32"):
        judge(np.zeros((1, 16, 16, 3), np.float32), TASK)
    with pytest.raises(ValueError, match="H, W >= 8"):
        judge(np.zeros((1, 4, 4, 3), np.uint8), TASK)
    with pytest.raises(ValueError, match=r"threshold must be in \(0, 1\); got 1.5"):
        make_judge("encoder", encoder=encoder, params=None, threshold=1.5)
    with pytest.raises(ValueError, match=r"encoder judge: similarity must be one of \('dot', 'cosine'\); got 'l2'"):
        make_judge("encoder", encoder=fake_encoder("l2"), params=None)


def test_make_judge_errors():
    with pytest.raises(ValueError, match=r"unknown judge 'gpt'; choose one of \['encoder', 'gt', 'vlm'\]"):
        make_judge("gpt")
    with pytest.raises(ValueError, match="judge 'gt': bad configuration"):
        make_judge("gt", threshold=0.3)


@pytest.mark.parametrize("answer, verdict", [("1", True), ("0", False), (" 1.\n", True), ("Output: 0", False),
                                             ("**1**", True), ("The output is 1", True)])
def test_strict_judge_answers(answer, verdict):
    assert parse_judge_answer(answer) is verdict


@pytest.mark.parametrize("answer", ["yes", "1 or 0", "10", "I think it is 1", "0 1", ""])
def test_judge_rejects_anything_else(answer):
    with pytest.raises(VLMAnswerError, match="judge answer must be 1 or 0"):
        parse_judge_answer(answer)


def _red_rule(request):
    """Answer 1 when the image being judged (the last one sent) is mostly red."""
    return Reply("1" if request.images()[-1][..., 0].mean() > 128 else "0")


def test_vlm_judge_async_batch_prompt_and_cache(vlm_server, tmp_path):
    vlm_server.rule = _red_rule
    reference = _frames([255])[0]
    judge = make_judge("vlm", client=vlm_server.client(), cache=AnswerCache("judge", root=tmp_path),
                       reference_frames={TASK: reference}, fallback=None, max_workers=3)
    future = judge.judge_async(_frames([255, 0, 200, 30]), TASK)
    result = future.result(timeout=10)
    assert result.success.tolist() == [True, False, True, False]
    assert result.confidence.tolist() == [1.0, 0.0, 1.0, 0.0]
    request = vlm_server.requests[0]
    first, second = request.body["messages"]
    assert first["content"][0]["text"] == ("Consider the following image; this is a simulation environment. In "
                                           "this image, the drawer is open. We define it when the drawer is open, "
                                           "the output is 1. Otherwise, the output is 0.")
    assert second["content"][0]["text"].startswith("What is the output of this image?")
    assert len(request.images()) == 2  # the reference success frame, then the frame being judged
    np.testing.assert_array_equal(request.images()[0], reference)
    assert all(TEST_KEY not in p.read_text() for p in tmp_path.glob("*.json"))
    vlm_server.stop()  # cached: no network needed for the same frames
    assert judge(_frames([255, 0, 200, 30]), TASK).success.tolist() == [True, False, True, False]
    judge.close()


def test_vlm_judge_falls_back_on_api_failure_and_logs(vlm_server, tmp_path, caplog):
    vlm_server.rule = lambda request: Reply(status=500, raw=b'{"error": "down"}')
    judge = make_judge("vlm", client=vlm_server.client(max_retries=1), cache=AnswerCache("judge", root=tmp_path))
    with caplog.at_level(logging.WARNING):
        result = judge(_frames([255, 0]), TASK, sim_success=[False, True])
    assert result.success.tolist() == [False, True]  # the gt fallback's verdicts
    assert "vlm judge: 2/2 frames failed" in caplog.text and "falling back to the 'gt' judge" in caplog.text
    assert not list(tmp_path.glob("*.json"))  # failures are not cached


def test_vlm_judge_unparseable_answer_falls_back_per_frame(vlm_server, tmp_path):
    vlm_server.rule = lambda request: Reply("1" if request.images()[-1][..., 0].mean() > 128 else "maybe?")
    judge = make_judge("vlm", client=vlm_server.client(), cache=AnswerCache("judge", root=tmp_path))
    result = judge(_frames([255, 0, 0]), TASK, sim_success=[False, True, False])
    assert result.success.tolist() == [True, True, False]  # frame 0 from the VLM, frames 1-2 from gt


def test_vlm_judge_without_fallback_raises(vlm_server, tmp_path):
    vlm_server.rule = lambda request: Reply(status=503, raw=b"busy")
    judge = make_judge("vlm", client=vlm_server.client(max_retries=0), cache=AnswerCache("judge", root=tmp_path),
                       fallback=None)
    with pytest.raises(VLMError, match="1/1 frames failed and no fallback is configured"):
        judge.judge_async(_frames([255]), TASK).result(timeout=10)
    with pytest.raises(ValueError, match="fallback must not be 'vlm'"):
        make_judge("vlm", client=vlm_server.client(), fallback="vlm")
