"""Encode each depth image once: the camera holds a frame for several policy steps.

The depth camera refreshes every ``update_period_steps`` policy steps (10 Hz against 50 Hz), so
most steps hand over the image of the step before. A depth CNN is the main cost of every policy
that sees depth (the students, PIE), and encoding an image once gives the same numbers as
encoding it at every step that shows it:

- :class:`HeldFrameCache`: rollouts (no gradient) reuse the latent of each env whose image is
  unchanged since the last call;
- :func:`encode_held_frames`: an update encodes each distinct image of a stored window once, and
  every step gets its image's latent; the gradient of a latent is then the sum over the steps
  that saw it, as if each step had been encoded.
"""

from __future__ import annotations

from typing import cast

import torch
from torch import nn


class HeldFrameCache:
    """The last batch's images and latents, reused for the images that did not change (no gradient only).

    The cache is valid while the encoder's parameters are unchanged (their storage and version
    counters: an optimizer step, a state-dict load or a move invalidates it) and the batch has the
    same shape and device. Writes that bypass autograd's version counter (``p.data`` in place, a
    fused optimizer) need :meth:`clear`. With gradients on, every image is encoded (the graph must
    reach the encoder).
    """

    def __init__(self) -> None:
        self._images: torch.Tensor | None = None
        self._latents: torch.Tensor | None = None
        self._versions: tuple[int, ...] = ()

    def __call__(self, encoder: nn.Module, images: torch.Tensor) -> torch.Tensor:
        """[B, F, H, W] images -> [B, D] latents of ``encoder``."""
        if torch.is_grad_enabled():
            return encoder(images)
        versions = tuple(v for p in encoder.parameters() for v in (p.data_ptr(), p._version))
        old = self._images
        if old is None or old.shape != images.shape or old.device != images.device or versions != self._versions:
            latents = encoder(images)
        else:
            changed = (images != old).flatten(1).any(dim=1)
            if bool(changed.all()):
                latents = encoder(images)
            else:
                latents = cast(torch.Tensor, self._latents).clone()  # set with _images, which is set
                if bool(changed.any()):
                    latents[changed] = encoder(images[changed])
        self._images, self._latents, self._versions = images.clone(), latents, versions
        return latents

    def clear(self) -> None:
        """Forget the cached batch."""
        self._images, self._latents, self._versions = None, None, ()


COMPARE_CHUNK_ELEMENTS = 1 << 24
"""Elements compared per pass of :func:`frame_starts`: a flat batch is one pass, a rollout buffer of
thousands of envs goes step by step instead of building a mask the size of the whole buffer."""


def frame_starts(frames: torch.Tensor) -> torch.Tensor:
    """[T, B] True where env b's frame of [T, B, ...] differs from its frame one step earlier (and at t = 0)."""
    starts = torch.ones(frames.shape[:2], dtype=torch.bool, device=frames.device)
    steps = max(1, COMPARE_CHUNK_ELEMENTS // max(frames[0].numel(), 1))  # steps compared per pass
    for t0 in range(1, frames.shape[0], steps):
        t1 = min(t0 + steps, frames.shape[0])
        starts[t0:t1] = (frames[t0:t1] != frames[t0 - 1 : t1 - 1]).flatten(2).any(dim=2)
    return starts


def encode_held_frames(encoder: nn.Module, depth: torch.Tensor) -> torch.Tensor:
    """Encode a window of stored images, each distinct one once: [T, B, F, H, W] -> [T, B, D].

    An env's image at step t counts as new when t = 0 or it differs from its image at t - 1. The
    new images go through ``encoder`` in one batch; every step gets the latent of its env's latest
    new image. A flat batch whose held images sit next to each other is the case B = 1
    (``depth[:, None]``).
    """
    t, b = depth.shape[:2]
    new = frame_starts(depth)
    steps = torch.arange(t, device=depth.device)[:, None].expand(t, b)
    source_step = torch.where(new, steps, torch.zeros_like(steps)).cummax(dim=0).values  # [T, B]
    flat_new = new.flatten().nonzero(as_tuple=False).flatten()  # indices into the [T * B] images
    latents = encoder(depth.flatten(0, 1)[flat_new])  # [U, D]
    row = torch.full((t * b,), -1, dtype=torch.long, device=depth.device)
    row[flat_new] = torch.arange(len(flat_new), device=depth.device)
    source = source_step * b + torch.arange(b, device=depth.device)[None, :]
    return latents[row[source.flatten()]].view(t, b, -1)
