"""vmts: vision-assisted teacher-student locomotion for point-foot bipeds (VMTS), on MuJoCo."""

import os

# Offscreen rendering (videos) needs a headless GL platform; EGL works with Mesa and NVIDIA.
# Set before anything imports mujoco; a user's own MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
