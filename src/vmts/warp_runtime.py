"""Starting NVIDIA Warp once, quietly, for the depth camera and the MuJoCo Warp backend alike."""

from __future__ import annotations

import os
import sys
import tempfile

import warp as wp


def init_warp() -> None:
    """Initialize Warp quietly.

    Warp's banner and module-load lines (its info level) are turned off, and the "no CUDA driver"
    warning its native library writes to the process's stderr on every CPU-only machine is
    filtered out (``resolve_device`` warns where CUDA is asked for and missing); warnings and
    anything else it writes are passed on.
    """
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with tempfile.TemporaryFile() as captured:
            os.dup2(captured.fileno(), 2)
            try:
                wp.init()
            finally:
                os.dup2(saved, 2)
            captured.seek(0)
            text = captured.read().decode(errors="replace")
    finally:
        os.close(saved)
    rest = [ln for ln in text.splitlines() if ln.strip() and "Could not find or load the NVIDIA CUDA driver" not in ln]
    if rest:
        print("\n".join(rest), file=sys.stderr)
