"""The source arrays of the pair loop and the plumbing that fills them, a mixin of
:class:`fsi.sph.solver.FluidSolver`: the flat arrays x, y, vx, vy, rho (owned particles
first, then the halo copies of the other ranks' particles, then the wall mirror images), their
capacity, the halo appended after the owned sources (:mod:`fsi.sph.decomposition`), the wall
images counted per chunk (:mod:`fsi.sph.pipeline`), the migration of particles between the
ranks' slabs, and the owned arrays' cell order (:mod:`fsi.sph.neighbours`).  No physics."""
from __future__ import annotations

import numpy as np

from fsi.sph import neighbours, parallel, pipeline


class SourceArrays:
    """The pair loop's sources, the MPI exchanges and the cell-order sorts (mixed into FluidSolver)."""

    def _perm_cell_order(self, x):
        if x.shape[0] == 0:
            return np.arange(0)
        xs = np.ascontiguousarray(x[:, 0]); ys = np.ascontiguousarray(x[:, 1])
        g = neighbours.Grid(xs.min(), ys.min(), xs.max(), ys.max(), self.csx, self.csy)
        order, _ = neighbours.counting_sort(xs, ys, *g.params())
        return order

    def _resort(self):
        o = self._perm_cell_order(self.x)
        for name in ("x", "v", "a", "rho", "drho", "xs", "p"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[o]))

    def _src_capacity(self, need, keep):
        """Source arrays (x, y, vx, vy, rho; owned first, then halo, then mirrors) of at least
        ``need`` entries, the first ``keep`` preserved; grown by 25 % at a time."""
        if need <= self._cap:
            return
        cap = int(need * 1.25) + 64
        for name, dtype in (("_sx", float), ("_sy", float), ("_svx", float), ("_svy", float),
                            ("_srho", float), ("_swx", float), ("_swy", float), ("_nimg", np.int64)):
            new = np.empty(cap, dtype)
            if keep:
                new[:keep] = getattr(self, name)[:keep]
            setattr(self, name, new)
        self._scell = np.empty(cap, np.int64)
        self._cap = cap

    def _src(self):
        """The source arrays as the kernels take them: (x, y, vx, vy, rho)."""
        return self._sx, self._sy, self._svx, self._svy, self._srho

    def _add_halo(self, n, halo=None):
        """MPI: append the halo copies (x, v*, rho* of other ranks' particles within 2h of this
        slab; exchanged here unless given) after the n owned sources; returns the number of
        base sources."""
        if self.size == 1:
            return n
        if halo is None:
            own = np.column_stack([self._sx[:n], self._sy[:n], self._svx[:n], self._svy[:n], self._srho[:n]])
            halo = self.decomp.halo(own)
        nb = n + halo.shape[0]
        self._src_capacity(nb, n)
        for c, name in enumerate(("_sx", "_sy", "_svx", "_svy", "_srho")):
            getattr(self, name)[n:nb] = halo[:, c]
        return nb

    def _count_mirrors(self, nb):
        nch = parallel.nchunks(nb)
        box = pipeline.fresh_box(nch)
        cnt = np.zeros(nch, np.int64)
        self._src_capacity(nb, nb)
        pipeline.mirror_count(self._sx, self._sy, self._svx, self._svy, self._srho, nb, self.seg, self.adj,
                              2.0 * self.h, self._nimg, box, cnt, parallel.nthreads(), parallel.counter())
        return box, cnt

    def _migrate(self, vh, rhoh, resort: bool):
        """MPI: the particles that left this rank's slab to their new owners (and the slabs
        rebalanced every decomposition.rebalance_every steps); then, on a re-sort step, the
        owned particles in cell order.  Returns the owned (x, v^{1/2}, rho^{1/2})."""
        x = self.x
        n = x.shape[0]
        if self.size > 1:
            cols = np.column_stack([x, vh, rhoh, self._svx[:n], self._svy[:n], self._srho[:n]])
            # (a one-round migration + halo exchange, point-to-point or by two collectives,
            # is slower than these two exchanges)
            cols, _ = self.decomp.migrate(cols)
            if self.decomp.rebalance_every and (self.steps + 1) % self.decomp.rebalance_every == 0:
                if self.decomp.rebalance(cols[:, 0]):
                    cols, _ = self.decomp.migrate(cols)
            n = cols.shape[0]
            x = np.ascontiguousarray(cols[:, 0:2]); vh = np.ascontiguousarray(cols[:, 2:4])
            rhoh = np.ascontiguousarray(cols[:, 4])
            self._src_capacity(n, 0)
            self._sx[:n] = cols[:, 0]; self._sy[:n] = cols[:, 1]
            self._svx[:n] = cols[:, 5]; self._svy[:n] = cols[:, 6]; self._srho[:n] = cols[:, 7]
        if resort:
            o = self._perm_cell_order(x)
            x = np.ascontiguousarray(x[o]); vh = np.ascontiguousarray(vh[o]); rhoh = rhoh[o]
            for name in ("_sx", "_sy", "_svx", "_svy", "_srho"):
                arr = getattr(self, name)
                arr[:n] = arr[:n][o]
        self._vh, self._rhoh = vh, rhoh
        return x, vh, rhoh

    def _owned_arrays(self, n: int) -> None:
        """The state arrays sized for n owned particles (the final kick writes all of them)."""
        if self.v.shape[0] != n:
            self.v = np.empty((n, 2)); self.a = np.empty((n, 2)); self.xs = np.empty((n, 2))
            self.rho = np.empty(n); self.drho = np.empty(n); self.p = np.empty(n)
            self._p_last = np.empty(n); self._rho_last = np.empty(n)
