"""What the fluid reports: the probes of a case (water level, pressure, surge front), its
energy and neighbour diagnostics and its ParaView frames; a mixin of
:class:`fsi.sph.solver.FluidSolver`, reading its state (x, v, rho, p, the last evaluation's
sources) and never changing it.  Every method is collective over the solver's ranks."""
from __future__ import annotations

import math
import os

import numpy as np

from fsi.plumbing import allreduce
from fsi.sph import frames, rates
from fsi.sph.kernel import w_values


class FluidProbes:
    """The fluid's probes, diagnostics and frames (mixed into FluidSolver)."""

    def water_level(self, x0: float) -> float:
        """Free-surface height at x0: the highest particle centre within |x - x0| < h, plus
        dx/2 (the particle's half cell: a column of k particles on a floor at 0 reads k dx).
        NaN where no particle is in that column (dry)."""
        sel = np.abs(self.x[:, 0] - x0) < self.h
        top = float(self.x[sel, 1].max()) if sel.any() else -math.inf
        top = allreduce(self.comm, top, "max")
        return top + 0.5 * self.dx if math.isfinite(top) else math.nan

    def pressure_at(self, point) -> float:
        """Shepard-normalised SPH interpolation of P at a point:
        P(x) = sum_j V_j P_j W(x - x_j) / sum_j V_j W(x - x_j), V_j = m / rho_j, over the fluid
        particles (no mirrors); 0 (gauge, atmosphere) where no particle is within 2h."""
        px, py = float(point[0]), float(point[1])
        d = self.x - np.array([px, py])
        r = np.sqrt(np.einsum("ij,ij->i", d, d))
        sel = r < 2.0 * self.h
        w = w_values(np.ascontiguousarray(r[sel]), self.h)
        vol = self.mass / self.rho[sel]
        num = allreduce(self.comm, float(np.sum(vol * w * self.p[sel])), "sum")
        den = allreduce(self.comm, float(np.sum(vol * w)), "sum")
        return num / den if den > 0.0 else 0.0

    def surge_front(self) -> float:
        """The front of a surge along +x: the largest particle x plus dx/2 (a column of k
        particles from a wall at 0 reads k dx at rest; the dam break's z of Martin & Moyce)."""
        return allreduce(self.comm, float(self.x[:, 0].max()) if self.x.shape[0] else -math.inf, "max") + 0.5 * self.dx

    def probe(self, probe) -> float:
        """"water_level" at probe.point[0], "pressure" at probe.point, "surge_front"
        (collective)."""
        if probe.quantity == "water_level":
            return self.water_level(probe.point[0])
        if probe.quantity == "pressure":
            return self.pressure_at(probe.point)
        if probe.quantity == "surge_front":
            return self.surge_front()
        raise ValueError(f"probe {probe.name}: the fluid has no quantity {probe.quantity!r}")

    # ------------------------------------------------------------------ diagnostics
    def kinetic_energy(self) -> float:
        return allreduce(self.comm, 0.5 * self.mass * float(np.sum(self.v ** 2)), "sum")

    def gather(self, *names):
        """Global arrays (concatenated in rank order) of the named fields, on every rank."""
        out = []
        for nm in names:
            a = getattr(self, nm)
            if self.comm is not None:
                a = np.concatenate(self.comm.allgather(a))
            out.append(a)
        return out

    def mean_neighbours(self) -> float:
        """Mean number of particles (fluid and mirror, self included) within 2h of an owned
        particle, at the last evaluation."""
        S = self._sources()
        cnt = rates.count_neighbours(S[0], S[1], S[7], self._start, *self._grid.params(), self.h)
        tot = allreduce(self.comm, float(cnt.sum()), "sum")
        return tot / self.n_global

    # ------------------------------------------------------------------ output
    def write_frame(self, t: float, outdir: str) -> None:
        """ParaView particle file <outdir>/fluid_<k>.vtu (velocity, pressure, density) and the
        series <outdir>/fluid.pvd (collective; rank 0 writes)."""
        x, v, p, rho = self.x, self.v, self.p, self.rho
        if self.comm is not None:
            parts = self.comm.gather((x, v, p, rho), root=0)
            if self.rank == 0:
                x, v, p, rho = (np.concatenate([q[i] for q in parts]) for i in range(4))
        if self.rank == 0:
            os.makedirs(outdir, exist_ok=True)
            name = f"fluid_{self.frames_written:05d}.vtu"
            frames.write_vtu(os.path.join(outdir, name), x, {"velocity": v, "pressure": p, "density": rho})
            frames.update_pvd(os.path.join(outdir, "fluid.pvd"), float(t), name)
        self.frames_written += 1
