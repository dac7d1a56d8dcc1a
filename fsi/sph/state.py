"""The fluid's checkpoint record, a mixin of :class:`fsi.sph.solver.FluidSolver`: this rank's
owned arrays, the rates of the last evaluation, the slab cuts, the counters and the moving
walls' clock and work, and their restoration (on the same number of ranks)."""
from __future__ import annotations

import numpy as np


class FluidState:
    """get_state / set_state of the fluid (mixed into FluidSolver)."""

    def get_state(self) -> dict:
        """This rank's state (per rank, symmetric with set_state on the same number of ranks):
        the owned arrays, the rates of the last evaluation, the slab cuts and the counters.
        Resuming from it reproduces the uninterrupted run bit for bit."""
        return {"x": self.x.copy(), "v": self.v.copy(), "a": self.a.copy(), "rho": self.rho.copy(),
                "drho": self.drho.copy(), "xs": self.xs.copy(), "p": self.p.copy(),
                "cuts": self.decomp.cuts.copy(),
                "counters": np.array([self.steps, self.frames_written, self.size], np.int64),
                "walls": np.array([self.t, self.wall_work, self._wall_power])}

    def set_state(self, state: dict) -> None:
        steps, frames_written, size = (int(c) for c in state["counters"])
        if size != self.size:
            raise ValueError(f"fluid state from {size} rank(s) cannot be resumed on {self.size}")
        for k in ("x", "v", "a", "xs"):
            setattr(self, k, np.ascontiguousarray(state[k], dtype=np.float64).reshape(-1, 2))
        for k in ("rho", "drho", "p"):
            setattr(self, k, np.ascontiguousarray(state[k], dtype=np.float64).reshape(-1))
        self.decomp.cuts = np.asarray(state["cuts"], dtype=np.float64).copy()
        self.steps, self.frames_written = steps, frames_written
        if "walls" in state:
            self.t, self.wall_work, self._wall_power = (float(c) for c in state["walls"])
        self._mark()
        # neighbour data for gradient() at the restored positions (the rates are discarded)
        self._place_walls(self.t, self.t)
        self._evaluate(np.empty_like(self.a), np.empty_like(self.drho), np.empty_like(self.xs))
