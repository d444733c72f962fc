"""Output files of the commands: checked before any work, written atomically, never over another kind.

Every command that writes a file (``eval`` JSON, ``plot``/``terrain`` pictures, ``play``/``depth``
videos) names it by suffix. :func:`check_output` refuses, before the command does any work, a
path whose suffix is not the command's kind, a path that is a folder, a folder that cannot be
created (e.g. under a regular file), and an existing JSON that is not the same command's output;
so no command overwrites a checkpoint, a run's ``metrics.csv`` or ``config.json``.
:func:`atomic_write` then writes through a temporary file in the same folder and renames it, so
an interrupted command leaves the old file or the new one, never half of one.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from vmts.errors import ConfigError

VIDEO_SUFFIXES = (".mp4", ".gif")
"""What ``play`` and ``depth`` write (imageio's ffmpeg and pillow writers)."""


def check_folder(path: str | Path, what: str) -> Path:
    """``path`` as a folder that exists or can be created; raise ``ValueError`` naming it otherwise.

    Nothing is left here (a command that fails later leaves nothing behind); an anonymous probe file,
    removed at once, asks the nearest existing folder whether it takes new files.
    """
    p = Path(path)
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise ConfigError(f"{what} {str(p)!r} cannot be created: {str(probe)!r} is a file, not a folder")
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {str(p)!r} cannot be created: no write permission in {str(probe)!r}")
    if probe.is_dir():  # permissions can say yes where the filesystem says no (root, /proc, read-only mounts)
        try:
            with tempfile.TemporaryFile(dir=probe):
                pass
        except OSError as exc:
            why = f"{str(probe)!r} refuses new files ({exc.strerror})"
            raise ConfigError(f"{what} {str(p)!r} cannot be created: {why}") from exc
    return p


def check_output(path: str | Path, suffixes: tuple[str, ...], what: str, json_keys: tuple[str, ...] = ()) -> Path:
    """Validate an output path before the work that produces it.

    Args:
        path: The file to write.
        suffixes: Allowed suffixes, lower case with the dot (e.g. ``(".mp4", ".gif")``).
        what: The option's name for messages (e.g. ``"--output"``).
        json_keys: For JSON outputs, top-level keys every file this command writes holds: an
            existing file without them is another command's and is refused.

    Raises:
        ConfigError: naming the path and what was expected.
    """
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise ConfigError(f"{what} {str(p)!r} must end in {' or '.join(suffixes)}, got suffix {p.suffix or '(none)'!r}")
    if p.is_dir():
        raise ConfigError(f"{what} {str(p)!r} is a folder; expected a {' or '.join(suffixes)} file")
    check_folder(p.parent, f"the folder of {what}")
    if p.exists() and json_keys:
        try:
            data = json.loads(p.read_text())
            ours = isinstance(data, dict) and all(k in data for k in json_keys)
        except (OSError, UnicodeDecodeError, ValueError, TypeError):
            ours = False
        if not ours:
            raise ConfigError(f"{what} {str(p)!r} exists and is not an output of this command; not overwriting it")
    return p


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Write a file through ``write(tmp)`` on a temporary path of the same suffix, then rename it.

    The folder is created if needed; on any error the temporary file is removed and the old file
    (if any) is left as it was.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.stem}.tmp{p.suffix}")  # same suffix: writers pick the format from it
    try:
        write(tmp)
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)
    return p


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write` of a text file."""
    return atomic_write(path, lambda tmp: tmp.write_text(text))
