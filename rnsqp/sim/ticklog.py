"""The tick log a run writes as it goes: one row per logged tick, columns by signal name.

:class:`MemoryLog` keeps the rows in memory; :class:`DiskLog` (the loop's default) streams them to one raw
file per signal and maps them back, so a run's memory stays flat whatever its length. Both turn the rows
into ``{name: array (rows, *shape)}``: a signal that appears late is back-filled with NaN (False for
flags), one missing on a row gets NaN, one whose shape changes raises naming it. Units are the signals'.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DiskLog", "MemoryLog"]


def _blank(shape: tuple[int, ...], dtype) -> np.ndarray:
    """What stands where a signal was not logged: NaN, or False for a flag."""
    return np.zeros(shape, dtype=bool) if dtype == bool else np.full(shape, np.nan)


class MemoryLog:
    """Column store: each key a list of rows; keys that appear late are back-filled with NaN."""

    def __init__(self):
        self.cols: dict[str, list] = {}
        self.n = 0

    def add(self, row: dict[str, Any]) -> None:
        for k, v in row.items():
            v = np.array(v, dtype=bool if isinstance(v, (bool, np.bool_)) else float)
            col = self.cols.get(k)
            if col is None:
                col = self.cols[k] = [_blank(v.shape, v.dtype)] * self.n
            col.append(v)
        self.n += 1
        for k, col in self.cols.items():
            if len(col) < self.n:  # missing on this row
                col.append(_blank(col[-1].shape, col[-1].dtype))

    def arrays(self) -> dict[str, np.ndarray]:
        out = {}
        for k, col in self.cols.items():
            try:
                out[k] = np.stack(col) if col else np.zeros(0)
            except ValueError as exc:
                raise ValueError(f"logged signal {k!r} changes shape between ticks") from exc
        return out


class DiskLog:
    """The tick log streamed to disk: rows are gathered in a :class:`MemoryLog` of ``chunk`` rows, then each
    column is appended to its own raw file, so the process holds at most one chunk whatever the run's
    length. :meth:`arrays` returns copy-on-write memory maps of the files (read lazily by the OS, never
    written back); the files are unlinked as soon as they are mapped, so nothing is left on disk.
    Same semantics as :class:`MemoryLog`: a key that appears late is back-filled with NaN (False for flags),
    a key missing on a row gets NaN, a key whose shape changes raises naming it.
    """

    def __init__(self, chunk: int = 256, directory: str | Path | None = None):
        self.chunk = chunk
        self.dir = Path(tempfile.mkdtemp(prefix="rnsqp-log-", dir=directory))
        self.buf = MemoryLog()
        self.n = 0  # rows on disk
        self.cols: dict[str, tuple[Any, tuple[int, ...], np.dtype]] = {}  # key -> (file, row shape, dtype)

    def add(self, row: dict[str, Any]) -> None:
        self.buf.add(row)
        if self.buf.n >= self.chunk:
            self._flush()

    def _flush(self) -> None:
        rows = self.buf.n
        if not rows:
            return
        block = self.buf.arrays()
        for k, a in block.items():
            entry = self.cols.get(k)
            if entry is None:
                f = open(self.dir / f"{len(self.cols)}.bin", "wb")
                entry = self.cols[k] = (f, a.shape[1:], a.dtype)
                if self.n:  # a key first seen after earlier chunks: back-fill them on disk
                    f.write(_blank((self.n, *a.shape[1:]), a.dtype).tobytes())
            f, shape, dtype = entry
            if a.shape[1:] != shape:
                raise ValueError(f"logged signal {k!r} changes shape between ticks")
            f.write(np.ascontiguousarray(a, dtype=dtype).tobytes())
        for k, (f, shape, dtype) in self.cols.items():
            if k not in block:  # a key absent for a whole chunk
                f.write(_blank((rows, *shape), dtype).tobytes())
        self.n += rows
        self.buf = MemoryLog()

    def arrays(self) -> dict[str, np.ndarray]:
        self._flush()
        out: dict[str, np.ndarray] = {}
        for k, (f, shape, dtype) in self.cols.items():
            f.close()
            if self.n and int(np.prod(shape, dtype=int)) > 0:
                out[k] = np.memmap(f.name, dtype=dtype, mode="c", shape=(self.n, *shape))
            else:  # mmap cannot map an empty file
                out[k] = np.zeros((self.n, *shape), dtype=dtype)
            Path(f.name).unlink()  # the mapping keeps the data; the disk space goes when it is released
        self.dir.rmdir()
        return out
