"""`RewardConfig`: which reward, with the paper's defaults (RoboCoT eq. 3: W = 30, S = 16, τ = 1 for its
dot-product encoder; cosine encoders get their own τ, see `temperature`)."""

from __future__ import annotations

import dataclasses

METHODS = ("robocot", "roboclip", "clip", "liv", "oracle")
IMAGE_POOLING = ("last", "mean")


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Reward options (all plain config; the ablations are flags).

    method: robocot (eq. 3, windowed NCE) | roboclip (episode video-text similarity at the last step) |
        clip (VLM-RM goal-baseline projection, per frame) | liv (frame-text cosine, per frame) |
        oracle (MetaWorld's dense reward).
    temperature: τ of eq. 3; 0 (default) = the encoder's own (`encoders.base.nce_temperature`: 1 for dot-product
        encoders as in the paper, the learned 1/exp(logit_scale) for cosine encoders such as the embedded
        default, 0.06 for the shipped one).  window, stride: W frames per window, S steps per window (robocot).
    use_failure_prompts: False drops z− (ablation "no failure guidance"): the window reward becomes
        max_+ s(z_v, z+), the best raw positive similarity (eq. 3 with no negatives would be 1 everywhere).
    use_decomposition: False replaces the chain-of-thought positives by the coarse instruction (ablation
        "no CoT").
    image_pooling: how image encoders (num_frames = 1) see a window or an episode: "last" frame, or "mean"
        of the (per-frame normalised, for cosine encoders) embeddings of `pool_frames` resampled frames.
    vlmrm_alpha: VLM-RM's α in P = α ddᵀ/‖d‖² + (1-α) I; α = 0 is the plain cosine-similarity reward.
    encode_chunk: at most this many clips (or frames) per encoder call inside the jitted reward, run in
        sequence with `lax.map` (bounds activation memory for many envs x windows); 0 = all in one call.
    prompt_ensemble: embed each prompt as the mean over its wordings under the captions' synonym groups
        (`rewards.prompts.embed_texts`; CLIP-style prompt ensembling) instead of its one wording.
    """

    method: str = "robocot"
    temperature: float = 0.0
    window: int = 30
    stride: int = 16
    use_failure_prompts: bool = True
    use_decomposition: bool = True
    image_pooling: str = "last"
    pool_frames: int = 8
    vlmrm_alpha: float = 0.0
    encode_chunk: int = 0
    prompt_ensemble: bool = False

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"RewardConfig.method must be one of {METHODS}; got {self.method!r}")
        if not self.temperature >= 0:
            raise ValueError(f"RewardConfig.temperature must be > 0, or 0 for the encoder's default; "
                             f"got {self.temperature}")
        if self.stride < 1 or self.window < self.stride:
            raise ValueError(f"RewardConfig needs 1 <= stride <= window (each window must cover the steps it is "
                             f"given); got window={self.window}, stride={self.stride}")
        if self.image_pooling not in IMAGE_POOLING:
            raise ValueError(f"RewardConfig.image_pooling must be one of {IMAGE_POOLING}; got {self.image_pooling!r}")
        if self.pool_frames < 1:
            raise ValueError(f"RewardConfig.pool_frames must be >= 1; got {self.pool_frames}")
        if self.encode_chunk < 0:
            raise ValueError(f"RewardConfig.encode_chunk must be >= 0 (0 = no chunking); got {self.encode_chunk}")
        if not 0.0 <= self.vlmrm_alpha <= 1.0:
            raise ValueError(f"RewardConfig.vlmrm_alpha must be in [0, 1]; got {self.vlmrm_alpha}")
