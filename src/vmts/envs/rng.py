"""One seeded random stream per concern of the env.

Each concern (domain randomization, commands, observation noise, camera, curriculum, pushes,
initial states) draws from its own ``torch.Generator``, seeded from the env seed and the concern's
name. Switching a sensor on, calling ``get_observations()`` or changing the policy therefore
never shifts another concern's draws: with the same seed, the physics parameters and commands of
a run with the camera are exactly those of a run without it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields

import torch

STREAMS: tuple[str, ...] = ("physics", "commands", "noise", "camera", "curriculum", "pushes", "init_state")
"""The concerns with a stream of their own."""


def stream_seed(seed: int, name: str) -> int:
    """A 63-bit seed for stream ``name`` of env seed ``seed`` (stable across runs and machines)."""
    digest = hashlib.sha256(f"vmts/{seed}/{name}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


@dataclass
class RngStreams:
    """The env's random streams (see the module docstring)."""

    physics: torch.Generator
    """Domain randomization: payload, COM shift, friction, Kp/Kd factors, delay."""
    commands: torch.Generator
    """Velocity and heading commands."""
    noise: torch.Generator
    """Observation noise (proprioception, height map)."""
    camera: torch.Generator
    """Depth camera randomization and noise."""
    curriculum: torch.Generator
    """Initial terrain levels and the random level of robots that solve the top one."""
    pushes: torch.Generator
    """Random pushes."""
    init_state: torch.Generator
    """Spawn position, yaw, joint angles and velocities."""

    def get_state(self) -> dict[str, torch.Tensor]:
        """{stream: generator state}, for checkpoints."""
        return {f.name: getattr(self, f.name).get_state() for f in fields(self)}

    def set_state(self, state: dict[str, torch.Tensor]) -> None:
        """Restore the streams saved by :meth:`get_state` (streams it lacks keep their state)."""
        for f in fields(self):
            if f.name in state:
                getattr(self, f.name).set_state(state[f.name])

    @classmethod
    def from_seed(cls, seed: int, device: torch.device | str = "cpu") -> RngStreams:
        """All streams of env seed ``seed`` on ``device``."""
        gens = {f.name: torch.Generator(device=device).manual_seed(stream_seed(seed, f.name)) for f in fields(cls)}
        return cls(**gens)
