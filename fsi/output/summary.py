"""summary.json (the contract's names) and the terminal progress line."""
from __future__ import annotations

import json
import math
import os
import sys
import time


def write_summary(path: str, summary: dict) -> None:
    """Atomic write, so a reader never sees half a file."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if hasattr(v, "item"):
            return clean(v.item())
        return v
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(clean(summary), fh, indent=2, sort_keys=True)
        fh.write("\n")
    os.replace(tmp, path)


class Progress:
    """``t = 0.1234 / 0.4000 s  812 steps/s  ETA 0:00:41`` on a terminal, nothing otherwise."""

    def __init__(self, end_time: float, active: bool, stream=None, every: float = 0.5):
        self.stream = stream or sys.stderr
        self.active = active and self.stream.isatty()
        self.end, self.every = end_time, every
        self.t0 = self.last = time.perf_counter()
        self.steps0 = 0
        self.t_sim0 = None

    def update(self, t: float, steps: int, force: bool = False) -> None:
        if not self.active:
            return
        now = time.perf_counter()
        if not force and now - self.last < self.every:
            return
        if self.t_sim0 is None:
            self.t_sim0, self.steps0, self.t0 = t, steps, now
            self.last = now
            return
        el = max(now - self.t0, 1e-9)
        rate = (steps - self.steps0) / el
        sim_rate = (t - self.t_sim0) / el
        eta = (self.end - t) / sim_rate if sim_rate > 0 else float("inf")
        eta_s = time.strftime("%H:%M:%S", time.gmtime(eta)) if math.isfinite(eta) else "?"
        self.stream.write(f"\r t = {t:.4f} / {self.end:.4f} s  {rate:7.0f} steps/s  ETA {eta_s}  ")
        self.stream.flush()
        self.last = now

    def close(self) -> None:
        if self.active:
            self.stream.write("\n")
            self.stream.flush()
