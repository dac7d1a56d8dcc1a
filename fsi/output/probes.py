"""probes.csv: header ``time,<probe names in file order>``, one row per ``output_every``.

Values are written with 17 significant digits so that a resumed run can be
compared bit for bit with an uninterrupted one.  Only rank 0 writes.
"""
from __future__ import annotations

import os
import time


class ProbeWriter:
    def __init__(self, path: str, names: list[str], active: bool = True, resume_bytes: int | None = None):
        self.path, self.names, self.active = path, list(names), active
        self.fh = None
        self._last_flush = time.monotonic()
        if not active:
            return
        if resume_bytes is not None and os.path.exists(path):
            # a resumed run: drop the rows written after the checkpoint
            with open(path, "r+b") as fh:
                fh.truncate(resume_bytes)
            self.fh = open(path, "a", buffering=1 << 16)
        else:
            self.fh = open(path, "w", buffering=1 << 16)
            self.fh.write(",".join(["time"] + self.names) + "\n")
            self.fh.flush()

    def write(self, t: float, values: list[float]) -> None:
        if self.fh is not None:
            self.fh.write(",".join(f"{v:.17g}" for v in [t, *values]) + "\n")
            now = time.monotonic()
            if now - self._last_flush > 1.0:      # let users follow a run (tail -f), cheaply
                self.fh.flush()
                self._last_flush = now

    def flush(self) -> int:
        """Flush to disk; return the file size (the resume point)."""
        if self.fh is None:
            return 0
        self.fh.flush()
        os.fsync(self.fh.fileno())
        return self.fh.tell()

    def close(self) -> None:
        if self.fh is not None:
            self.fh.flush()
            self.fh.close()
            self.fh = None


def read_probes(path: str):
    """Read a probes.csv into (names, 2-D array with time in column 0)."""
    import numpy as np
    with open(path) as fh:
        names = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return names, data
