"""``metrics.csv``: one row per iteration, appended and flushed, whose columns may grow.

Some columns appear only after the first iteration (an episode statistic needs an episode to end);
a new column rewrites the file once with the wider header, earlier rows keeping empty cells, so no
value is ever dropped. A resumed run appends to the run folder's existing file.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path


class MetricsCsv:
    """Appends rows of floats to a CSV file, widening its header when new keys appear."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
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
        self._writer.writerow(row)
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
