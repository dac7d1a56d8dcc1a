"""What the coupling asks of the fluid between steps, a mixin of
:class:`fsi.sph.solver.FluidSolver`: the owned particles near a set of points and the SPH
gradients of the Taylor correction (Eq. 22), both through the cell list of the last rate
evaluation.  Local to each rank, no communication."""
from __future__ import annotations

import numpy as np

from fsi.sph import neighbours
from fsi.sph.gradient import sph_gradient


class FluidQueries:
    """Neighbour search and gradients at owned particles (mixed into FluidSolver)."""

    def neighbours_near(self, points, radius) -> np.ndarray:
        """Local (owned) particle indices within ``radius`` of any of ``points`` (k, 2), sorted,
        each once (local, no communication).  Uses the cell list of the last rate evaluation
        when the particles are still where it saw them (the coupling asks right after a step),
        else builds one on the current positions."""
        n = self.x.shape[0]
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
        if n == 0 or pts.shape[0] == 0:
            return np.empty(0, np.int64)
        if self._positions_evaluated():
            return neighbours.query_near(pts[:, 0].copy(), pts[:, 1].copy(), float(radius), self._sx,
                                         self._sy, n, *self._grid.params(), self._order, self._start)
        return neighbours.near(pts, float(radius), self.x, 2.0 * self.h)

    def _positions_evaluated(self) -> bool:
        """Whether the owned particles are where the last rate evaluation saw them."""
        n = self.x.shape[0]
        return (getattr(self, "_nreal", -1) == n and np.array_equal(self._sx[:n], self.x[:, 0])
                and np.array_equal(self._sy[:n], self.x[:, 1]))

    def gradient(self, idx, field: str) -> np.ndarray:
        """SPH gradient (k, 2) of ``field`` ("p" or "rho") at owned particles ``idx`` (Eq. 22),
        in the renormalised difference form (Randles & Libersky 1996; Bonet & Lok 1999)

            grad f_i = L_i sum_j V_j (f_j - f_i) grad_i W_ij,
            L_i = [sum_j V_j (x_j - x_i) (x) grad_i W_ij]^-1,   V_j = m / rho_j,

        over the fluid neighbours (owned and halo, no mirror particles), which is exact for a
        linear field even where the support is cut by a free surface, a wall or the structure
        (where relocated particles sit); the plain sum would be about halved there, and mirror
        particles, carrying the pressure of their originals, would make P even about a wall.
        Uses the neighbour data of the last rate evaluation (positions at the end of the last
        step, before any relocation; its predicted rho*, P*).  Local, no communication."""
        if field not in ("p", "rho"):
            raise ValueError(f"gradient field {field!r}: expected 'p' or 'rho'")
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        if idx.size == 0:
            return np.zeros((0, 2))
        return sph_gradient(idx, field == "p", self._src(), self._order, self._start, self._nb,
                            self._grid.params(), self.consts)

    def taylor_gradients(self, idx) -> tuple[np.ndarray, np.ndarray]:
        """(∇ρ, ∇p) at owned particles ``idx`` for the Taylor correction of a relocation
        (Eq. 22): the SPH gradient of ρ (``gradient``) and ∇p = P'(ρ) ∇ρ through the Tait law
        (a barotropic fluid), P'(ρ) = c(ρ)² = c0² (ρ/ρ0)^(γ−1) (equations.sound_speed squared):
        one SPH gradient instead of two, and the corrected (ρ, p) stay on the Tait curve to
        first order."""
        idx = np.asarray(idx, dtype=np.int64).reshape(-1)
        gr = self.gradient(idx, "rho")
        dpdrho = self.c0 ** 2 * (self.rho[idx] / self.rho0) ** (self.gamma - 1.0)
        return gr, dpdrho[:, None] * gr
