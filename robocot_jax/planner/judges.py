"""Success judges for self-imitation: one interface, three judges (gt, encoder, vlm), built by `make_judge`.

The interface (`Judge`):
    judge(final_frames, task, *, sim_success=None) -> JudgeResult(success bool[N], confidence float32[N])
    judge.judge_async(final_frames, task, *, sim_success=None) -> Future[JudgeResult]
`final_frames` is uint8 [N, H, W, 3] (the last frame of each of N episodes; the encoder judge also takes
[N, T, H, W, 3] clips of each episode's end, resampled to its clip length). `confidence` is the judge's
estimate of P(success) in [0, 1]. `sim_success` (bool[N]) carries the simulator's flags, which frames alone
cannot give: the `gt` judge (the paper's GT ablation) needs it, the others ignore it unless they fall back to
`gt`. `judge_async` lets the train loop hand the batch to host threads and collect the verdicts later without
stalling the device loop.
"""

from __future__ import annotations

import concurrent.futures
import threading
from typing import Any, Callable, NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from robocot_jax.encoders.base import Encoder, check_frames, nce_temperature
from robocot_jax.planner.library import get_prompts
from robocot_jax.rewards.formulas import check_similarity, similarity
from robocot_jax.rewards.windows import resample_indices


class JudgeResult(NamedTuple):
    success: np.ndarray  # bool [N]
    confidence: np.ndarray  # float32 [N], estimated P(success)


class Judge(Protocol):
    name: str

    def __call__(self, final_frames: np.ndarray | None, task: str, *,
                 sim_success: np.ndarray | None = None) -> JudgeResult: ...

    def judge_async(self, final_frames: np.ndarray | None, task: str, *,
                    sim_success: np.ndarray | None = None) -> concurrent.futures.Future: ...


def check_final_frames(frames: Any, name: str) -> np.ndarray:
    """uint8 [N, H, W, 3] (or [N, T, H, W, 3]) as a numpy array, else ValueError naming the layout."""
    frames = np.asarray(frames)
    if frames.dtype != np.uint8 or frames.ndim not in (4, 5) or frames.shape[-1] != 3:
        raise ValueError(f"{name} judge: final_frames must be uint8 [N, H, W, 3]; got {frames.dtype} {frames.shape}")
    return frames


def _check_sim_success(sim_success: Any, n: int | None, name: str) -> np.ndarray:
    flags = np.asarray(sim_success)
    if flags.ndim != 1 or (n is not None and flags.shape[0] != n):
        raise ValueError(f"{name} judge: sim_success must be bool [N] with N = {n} frames; got shape {flags.shape}")
    return flags.astype(bool)


_POOL_LOCK = threading.Lock()
_POOL: concurrent.futures.ThreadPoolExecutor | None = None


def host_pool() -> concurrent.futures.ThreadPoolExecutor:
    """The shared host thread pool that runs synchronous judges asynchronously."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            _POOL = concurrent.futures.ThreadPoolExecutor(max_workers=2, thread_name_prefix="judge")
        return _POOL


class BaseJudge:
    """Gives a synchronous `__call__` its `judge_async` (inputs are copied, so buffers may be reused)."""

    name = "base"

    def __call__(self, final_frames, task, *, sim_success=None) -> JudgeResult:
        raise NotImplementedError

    def judge_async(self, final_frames, task, *, sim_success=None) -> concurrent.futures.Future:
        frames = None if final_frames is None else np.array(final_frames)
        flags = None if sim_success is None else np.array(sim_success)
        return host_pool().submit(self, frames, task, sim_success=flags)


class GTJudge(BaseJudge):
    """The simulator's success flag (MetaWorld `info['success']`), passed in as `sim_success`."""

    name = "gt"

    def __call__(self, final_frames, task, *, sim_success=None) -> JudgeResult:
        if sim_success is None:
            raise ValueError("gt judge: needs sim_success (bool [N], the simulator's success flags); got None")
        n = None if final_frames is None else len(check_final_frames(final_frames, self.name))
        flags = _check_sim_success(sim_success, n, self.name)
        return JudgeResult(flags, flags.astype(np.float32))


class EncoderJudge(BaseJudge):
    """Zero-shot judge with the reward encoder: the success description against the failure prompts.

    P(success) = softmax over [success, failures...] of similarity(video, text) / temperature, taken at
    the success entry (the same NCE form as paper eq. 3); success iff P >= threshold. A single final frame
    is repeated to the encoder's clip length. `temperature` defaults to 1 for raw dot products (S3D,
    VideoCLIP, as the paper's code) and 0.01 for cosine similarity (CLIP's logit scale of 100).
    """

    name = "encoder"

    def __init__(self, encoder: Encoder, params: Any, *, threshold: float = 0.5,
                 temperature: float | None = None, batch_size: int = 32,
                 prompts_for: Callable[[str], Any] = get_prompts):
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"encoder judge: threshold must be in (0, 1); got {threshold!r}")
        check_similarity(encoder.similarity, "encoder judge: ")
        self.temperature = temperature or float(nce_temperature(encoder, params))
        if self.temperature <= 0:
            raise ValueError(f"encoder judge: temperature must be > 0; got {temperature!r}")
        if batch_size < 1:
            raise ValueError(f"encoder judge: batch_size must be >= 1; got {batch_size!r}")
        self.encoder, self.params, self.threshold, self.batch_size = encoder, params, threshold, batch_size
        self._prompts_for = prompts_for
        self._text: dict[str, jnp.ndarray] = {}
        self._lock = threading.Lock()
        self._score = jax.jit(self._p_success)

    def _p_success(self, params, clips, text):
        logits = similarity(self.encoder.encode_video(params, clips), text, self.encoder.similarity) / self.temperature
        return jax.nn.softmax(logits, axis=-1)[:, 0]

    def text_embeddings(self, task: str) -> jnp.ndarray:
        """[1 + F, D]: the success description then the failure prompts (computed once per task)."""
        with self._lock:
            if task not in self._text:
                prompts = self._prompts_for(task)
                tokens = self.encoder.tokenize([prompts.success, *prompts.failures])
                self._text[task] = self.encoder.encode_text(self.params, jnp.asarray(tokens))
            return self._text[task]

    def clips(self, frames: np.ndarray) -> np.ndarray:
        """[N, H, W, 3] final frames repeated to the clip length; [N, T, H, W, 3] clips resampled to it as the
        reward resamples its windows (T evenly spaced frames, the last one kept)."""
        if frames.ndim == 4:
            frames = np.repeat(frames[:, None], self.encoder.num_frames, axis=1)
        elif frames.shape[1] != self.encoder.num_frames:
            frames = frames[:, np.asarray(resample_indices(jnp.int32(0), jnp.int32(frames.shape[1]),
                                                            self.encoder.num_frames))]
        check_frames(frames, num_frames=self.encoder.num_frames, min_size=self.encoder.min_size,
                     name=f"encoder judge ({self.encoder.name})")
        return frames

    def __call__(self, final_frames, task, *, sim_success=None) -> JudgeResult:
        clips = self.clips(check_final_frames(final_frames, self.name))
        text = self.text_embeddings(task)
        probs = [np.asarray(self._score(self.params, jnp.asarray(clips[i:i + self.batch_size]), text))
                 for i in range(0, len(clips), self.batch_size)]
        p = np.concatenate(probs).astype(np.float32) if probs else np.zeros((0,), np.float32)
        return JudgeResult(p >= self.threshold, p)


def _vlm_judge(**cfg):
    from robocot_jax.planner.vlm_judge import VLMJudge

    return VLMJudge(**cfg)


JUDGES: dict[str, Callable[..., Judge]] = {"gt": GTJudge, "encoder": EncoderJudge, "vlm": _vlm_judge}


def make_judge(name: str, **cfg: Any) -> Judge:
    """Build a judge by name: "gt", "encoder" (encoder=, params=, threshold=...), "vlm" (see vlm_judge)."""
    if name not in JUDGES:
        raise ValueError(f"unknown judge {name!r}; choose one of {sorted(JUDGES)}")
    try:
        return JUDGES[name](**cfg)
    except TypeError as err:
        raise ValueError(f"judge {name!r}: bad configuration {sorted(cfg)}: {err}") from err
