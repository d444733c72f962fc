"""``metrics.csv``: one row per iteration, appended and flushed, whose columns may grow.

Some columns appear only after the first iteration (an episode statistic needs an episode to end);
a new column rewrites the file once with the wider header, earlier rows keeping empty cells, so no
value is ever dropped. A resumed run appends to the run folder's existing file.

Cells hold 7 significant digits (float32's precision, which every logged statistic has at most).
A finished run's file can be gzipped to ``metrics.csv.gz`` (``vmts slim``, about 6x smaller):
:func:`open_metrics` reads either, and a run resumed in that folder unzips it and goes on.
"""

from __future__ import annotations

import csv
import gzip
import os
import shutil
from pathlib import Path
from typing import IO

from vmts.errors import ConfigError

GZ_SUFFIX = ".gz"


def cell(value: float | None) -> str:
    """A value as it is written: integers plainly, others with 7 significant digits ('' for None)."""
    if value is None:
        return ""
    v = float(value)
    if v.is_integer() and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.7g}"


def metrics_file(run_dir: str | Path) -> Path | None:
    """The run folder's ``metrics.csv``, else its ``metrics.csv.gz``, else ``None``."""
    plain = Path(run_dir) / "metrics.csv"
    zipped = plain.with_name(plain.name + GZ_SUFFIX)
    return plain if plain.is_file() else zipped if zipped.is_file() else None


def open_metrics(path: str | Path) -> IO[str]:
    """Open a ``metrics.csv`` or ``metrics.csv.gz`` for reading as text."""
    path = Path(path)
    if path.name.endswith(GZ_SUFFIX):
        return gzip.open(path, "rt", newline="")
    return open(path, newline="")


def compress_metrics(path: str | Path) -> tuple[int, int]:
    """Gzip a finished run's ``metrics.csv`` into ``metrics.csv.gz`` (the plain file removed).

    Returns:
        (bytes before, bytes after).

    Raises:
        ConfigError: ``path`` is not an existing file named ``metrics.csv``.
    """
    path = Path(path)
    if path.name != "metrics.csv" or not path.is_file():
        raise ConfigError(f"{str(path)!r} is not an existing metrics.csv")
    out = path.with_name(path.name + GZ_SUFFIX)
    tmp = out.with_name(out.name + ".tmp")
    with open(path, "rb") as src, open(tmp, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as dst:
        shutil.copyfileobj(src, dst)  # mtime 0: the same file gives the same bytes
    os.replace(tmp, out)
    before = path.stat().st_size
    path.unlink()
    return before, out.stat().st_size


class MetricsCsv:
    """Appends rows of floats to a CSV file, widening its header when new keys appear."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        zipped = self.path.with_name(self.path.name + GZ_SUFFIX)
        if not self.path.exists() and zipped.is_file():  # a compressed run, resumed: unzip and go on
            with gzip.open(zipped, "rb") as src, open(self.path, "wb") as dst:
                shutil.copyfileobj(src, dst)
            zipped.unlink()
        self.fields: list[str] = []
        if self.path.is_file() and self.path.stat().st_size > 0:
            with open(self.path, newline="") as f:
                self.fields = next(csv.reader(f), [])
        self._file = open(self.path, "a", newline="")  # noqa: SIM115
        self._writer = csv.DictWriter(self._file, fieldnames=self.fields, extrasaction="ignore")

    def truncate_after(self, iteration: int) -> float:
        """Drop rows of iterations after ``iteration`` (written after the checkpoint a run resumes from).

        Returns:
            The ``wall_s`` of the last row kept (0 without rows), so a resumed run's wall time goes on.
        """
        if not self.fields:
            return 0.0
        self._file.close()
        with open(self.path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if float(r.get("iteration") or 0) <= iteration]
        self._rewrite(self.fields, rows)
        wall = rows[-1].get("wall_s") if rows else None
        return float(wall) if wall else 0.0

    def write(self, row: dict[str, float]) -> None:
        """Append one row (and flush)."""
        new = [k for k in row if k not in self.fields]
        if new:
            self._widen(self.fields + new)
        self._writer.writerow({k: cell(v) for k, v in row.items()})
        self._file.flush()

    def _widen(self, fields: list[str]) -> None:
        self._file.close()
        rows = []
        if self.path.is_file() and self.path.stat().st_size > 0:
            with open(self.path, newline="") as f:
                rows = list(csv.DictReader(f))
        self._rewrite(fields, rows)

    def _rewrite(self, fields: list[str], rows: list[dict]) -> None:
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        os.replace(tmp, self.path)
        self.fields = fields
        self._file = open(self.path, "a", newline="")  # noqa: SIM115
        self._writer = csv.DictWriter(self._file, fieldnames=fields, extrasaction="ignore")

    def close(self) -> None:
        """Flush and close the file."""
        self._file.close()
