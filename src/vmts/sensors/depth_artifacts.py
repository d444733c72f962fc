"""What a real D435i adds to a clean ray-cast image: no-return pixels, holes, noise, late frames.

An active-stereo camera returns no depth (a 0) where its two views cannot be matched: at depth
edges (the background is occluded in one view), on dark, shiny or sunlit surfaces (blobs), and at
single pixels that fail the driver's filters. Its error grows with the square of the distance
(stereo depth error ~ z^2 / (focal x baseline); Intel's datasheet: <= 2% RMS at 2 m). Deployed, a
pixel without a return reads as ``far_m`` (``policy.json``), so that is what an invalid pixel shows
here too. A student trained on these learns not to trust one pixel, and that an image with no
return is no obstacle: the blank-stream behaviour on the robot.

All are off by default (every field 0); :data:`D435I` is the set the student recipe trains with.
Each is drawn per frame, from the camera's own random stream.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch

from vmts.errors import ConfigError
from vmts.validation import check_once


@dataclass
class DepthArtifactsCfg:
    """Per-frame artifacts of a real depth camera (all 0 = a clean image)."""

    noise_std_per_m2: float = 0.0
    """Distance-dependent noise: sigma(z) = ``noise_std_m`` + this x z^2 (1/m; 0.01 gives 4 cm more at 2 m)."""
    invalid_pixel_prob: float = 0.0
    """Probability that a single pixel has no return."""
    edge_dropout_prob: float = 0.0
    """Probability that a pixel at a depth edge (a 4-neighbour farther by > ``edge_threshold_m``) has no return."""
    edge_threshold_m: float = 0.1
    """Depth step (m) between neighbours that makes an edge."""
    holes_per_frame: int = 0
    """Most rectangular holes (no return: a dark or shiny patch) per frame; each is there with probability 1/2."""
    hole_size_px: tuple[int, int] = (2, 8)
    """Side range (pixels) of a hole, drawn per hole and axis."""
    dropped_frame_prob: float = 0.0
    """Probability that a due frame never reaches the policy (it keeps the one it had)."""
    blank_frame_prob: float = 0.0
    """Probability that a stretch of frames without a return anywhere (a covered or saturated camera)
    starts at a frame that reaches the policy."""
    blank_frames: tuple[int, int] = (1, 1)
    """Length range (frames, inclusive) of a blank stretch, drawn uniformly per stretch (a frame lasts
    ``update_period_steps`` policy steps: 0.1 s at the defaults)."""

    @property
    def enabled(self) -> bool:
        """Whether any artifact is on."""
        shapes = ("edge_threshold_m", "hole_size_px", "blank_frames")
        return any(getattr(self, f.name) for f in fields(self) if f.name not in shapes)


D435I = DepthArtifactsCfg(
    noise_std_per_m2=0.01,
    invalid_pixel_prob=0.02,
    edge_dropout_prob=0.5,
    edge_threshold_m=0.1,
    holes_per_frame=2,
    hole_size_px=(2, 8),
    dropped_frame_prob=0.05,
    blank_frame_prob=0.005,
    blank_frames=(1, 30),
)
"""The student recipe's artifacts: a D435i indoors, 2% single-pixel dropouts, half of the edge pixels
lost, up to two holes, one frame in 20 late, and blank stretches of 0.1-3 s (one starts at one frame
in 200: about 7% of the frames are blank). The stretches teach the student to walk on its
proprioception while the camera returns nothing; single blank frames would not."""


@check_once
def validate_artifacts(cfg: DepthArtifactsCfg) -> DepthArtifactsCfg:
    """Check the values; raise ``ConfigError`` naming the bad one."""
    for name in ("invalid_pixel_prob", "edge_dropout_prob", "dropped_frame_prob", "blank_frame_prob"):
        v = getattr(cfg, name)
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"depth camera artifacts.{name} must be a probability in [0, 1], got {v!r}")
    if not cfg.noise_std_per_m2 >= 0:
        raise ConfigError(f"depth camera artifacts.noise_std_per_m2 must be >= 0, got {cfg.noise_std_per_m2!r}")
    if not cfg.edge_threshold_m > 0:
        raise ConfigError(f"depth camera artifacts.edge_threshold_m must be > 0, got {cfg.edge_threshold_m!r}")
    if not isinstance(cfg.holes_per_frame, int) or not 0 <= cfg.holes_per_frame <= 16:
        raise ConfigError(
            f"depth camera artifacts.holes_per_frame must be an integer in [0, 16], got {cfg.holes_per_frame!r}"
        )
    for name in ("hole_size_px", "blank_frames"):
        lo, hi = getattr(cfg, name)
        if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi):
            raise ConfigError(
                f"depth camera artifacts.{name} must be integers 1 <= low <= high, got {getattr(cfg, name)!r}"
            )
    return cfg


def edge_pixels(depth_m: torch.Tensor, threshold_m: float) -> torch.Tensor:
    """[K, H, W] pixels on either side of a depth step > ``threshold_m`` between 4-neighbours of [K, H, W] z-depth.

    There the stereo pair's two views disagree (one of them sees past the near surface).
    """
    dx = (depth_m[:, :, 1:] - depth_m[:, :, :-1]).abs() > threshold_m
    dy = (depth_m[:, 1:, :] - depth_m[:, :-1, :]).abs() > threshold_m
    edge = torch.zeros_like(depth_m, dtype=torch.bool)
    edge[:, :, 1:] |= dx
    edge[:, :, :-1] |= dx
    edge[:, 1:, :] |= dy
    edge[:, :-1, :] |= dy
    return edge


def no_return_mask(
    depth_m: torch.Tensor, cfg: DepthArtifactsCfg, generator: torch.Generator, blank: torch.Tensor | None = None
) -> torch.Tensor:
    """[K, H, W] pixels of [K, H, W] clean z-depth frames that get no return this frame.

    ``blank``: [K] bool, the frames of a blank stretch (:class:`BlankStretches`); None draws each
    frame blank on its own with ``blank_frame_prob``.
    """
    k, h, w = depth_m.shape
    dev = depth_m.device

    def rand(*shape: int) -> torch.Tensor:
        return torch.rand(*shape, generator=generator, device=dev)

    mask = torch.zeros(k, h, w, dtype=torch.bool, device=dev)
    if cfg.invalid_pixel_prob > 0:
        mask |= rand(k, h, w) < cfg.invalid_pixel_prob
    if cfg.edge_dropout_prob > 0:
        mask |= edge_pixels(depth_m, cfg.edge_threshold_m) & (rand(k, h, w) < cfg.edge_dropout_prob)
    if cfg.holes_per_frame > 0:
        n, (lo, hi) = cfg.holes_per_frame, cfg.hole_size_px
        present = rand(k, n) < 0.5
        size = lo + (rand(k, n, 2) * (hi - lo + 1)).floor().clamp_(max=hi - lo)  # [K, n, (rows, cols)]
        top = (rand(k, n) * (h - size[..., 0] + 1)).floor()
        left = (rand(k, n) * (w - size[..., 1] + 1)).floor()
        v = torch.arange(h, device=dev).view(1, 1, h, 1)
        u = torch.arange(w, device=dev).view(1, 1, 1, w)
        inside = (
            (v >= top[..., None, None])
            & (v < (top + size[..., 0])[..., None, None])
            & (u >= left[..., None, None])
            & (u < (left + size[..., 1])[..., None, None])
        )  # [K, n, H, W]
        mask |= (inside & present[..., None, None]).any(dim=1)
    if blank is not None:
        mask |= blank[:, None, None]
    elif cfg.blank_frame_prob > 0:
        mask |= (rand(k) < cfg.blank_frame_prob)[:, None, None]
    return mask


class BlankStretches:
    """Which cameras are in a stretch of blank frames: per env, the frames of its stretch still to come.

    Args:
        cfg: The artifacts (``blank_frame_prob``, ``blank_frames``).
        num_envs: Number of cameras.
        device: Device of the counters.
        generator: The camera's random stream (drawn only while ``blank_frame_prob`` > 0).
    """

    def __init__(self, cfg: DepthArtifactsCfg, num_envs: int, device: torch.device, generator: torch.Generator) -> None:
        self.cfg, self.generator = cfg, generator
        self.left = torch.zeros(num_envs, dtype=torch.long, device=device)
        """[N] blank frames still to come in each camera's stretch (0: none under way)."""

    def reset(self, env_ids: torch.Tensor) -> None:
        """End the stretches of some cameras (a reset robot starts with a working camera)."""
        self.left[env_ids] = 0

    def advance(self, env_ids: torch.Tensor) -> torch.Tensor | None:
        """[K] bool: whether the frames now reaching the policy of envs ``env_ids`` are blank (None: never).

        A camera not in a stretch starts one with probability ``blank_frame_prob``, of a length drawn
        from ``blank_frames``; this frame is its first.
        """
        p = self.cfg.blank_frame_prob
        if p == 0:
            return None
        k, dev = len(env_ids), self.left.device
        lo, hi = self.cfg.blank_frames
        left = self.left[env_ids]
        start = (left == 0) & (torch.rand(k, generator=self.generator, device=dev) < p)
        length = lo + (torch.rand(k, generator=self.generator, device=dev) * (hi - lo + 1)).long().clamp_(max=hi - lo)
        left = torch.where(start, length, left)
        self.left[env_ids] = (left - 1).clamp_(min=0)
        return left > 0


def depth_noise_std(depth_m: torch.Tensor, base_std_m: float, cfg: DepthArtifactsCfg) -> torch.Tensor | float:
    """Noise standard deviation (m) per pixel: ``base_std_m`` + ``noise_std_per_m2`` z^2."""
    if cfg.noise_std_per_m2 == 0:
        return base_std_m
    return base_std_m + cfg.noise_std_per_m2 * depth_m.square()
