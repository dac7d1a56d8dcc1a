"""MPI domain decomposition of the particles: vertical slabs in x.

Rank r owns the particles with cut[r] <= x < cut[r+1] (cut[0] = -inf, cut[size] = +inf).
Each evaluation of the rates needs the *halo*: copies of the particles of other ranks within
the kernel support 2h of the slab (times a small safety factor).  Mirror particles are built
locally from owned + halo particles: the mirror of a particle j across a line is farther from
any particle i on the same side than j itself, so no other mirrors are needed.  Particles that
drift out of their slab migrate to the owner.  The cuts are moved every ``rebalance_every``
steps to the particle-count quantiles in x (a global histogram), when the imbalance exceeds 5 %.

Pure plumbing (mpi4py, numpy); no physics.  With one rank every call is a no-op.
"""
from __future__ import annotations

import numpy as np

from fsi.plumbing import allreduce


class Slabs:
    def __init__(self, comm, halo_width: float, rebalance_every: int = 50):
        self.comm = comm
        self.size = 1 if comm is None else comm.Get_size()
        self.rank = 0 if comm is None else comm.Get_rank()
        self.halo_width = float(halo_width)
        self.rebalance_every = rebalance_every
        self.cuts = np.array([-np.inf, np.inf])
        if self.size > 1:
            self.cuts = np.concatenate([[-np.inf], np.zeros(self.size - 1), [np.inf]])

    # ------------------------------------------------------------------ balance
    def set_cuts_from(self, xg: np.ndarray) -> None:
        """Cuts at the count quantiles of the x coordinates xg (all particles, same on all ranks)."""
        if self.size == 1:
            return
        xs = np.sort(xg)
        n = xs.size
        inner = []
        for r in range(1, self.size):
            k = min(max(int(round(r * n / self.size)), 1), n - 1)
            inner.append(0.5 * (xs[k - 1] + xs[k]))
        self.cuts = np.concatenate([[-np.inf], inner, [np.inf]])

    def rebalance(self, x: np.ndarray, nbins_per_rank: int = 512) -> bool:
        """Move the cuts to the count quantiles of a global histogram of x; collective.
        Returns True if the cuts changed."""
        if self.size == 1:
            return False
        comm = self.comm
        n_loc = np.array([x.shape[0]], np.int64)
        counts = np.empty(self.size, np.int64)
        comm.Allgather(n_loc, counts)
        if counts.max() <= 1.05 * counts.mean():
            return False
        lo = allreduce(comm, float(x.min()) if x.size else np.inf, "min")
        hi = allreduce(comm, float(x.max()) if x.size else -np.inf, "max")
        nb = nbins_per_rank * self.size
        hist = np.histogram(x, bins=nb, range=(lo, hi + 1e-12 * max(1.0, abs(hi))))[0].astype(np.int64)
        tot = np.empty_like(hist)
        comm.Allreduce(hist, tot)
        cum = np.cumsum(tot)
        edges = np.linspace(lo, hi + 1e-12 * max(1.0, abs(hi)), nb + 1)
        N = cum[-1]
        inner = [edges[min(int(np.searchsorted(cum, r * N / self.size)) + 1, nb)] for r in range(1, self.size)]
        self.cuts = np.concatenate([[-np.inf], inner, [np.inf]])
        return True

    # ------------------------------------------------------------------ exchange
    def _alltoallv(self, send: np.ndarray, dest: np.ndarray, ncols: int) -> np.ndarray:
        """Send rows of ``send`` (k, ncols) to ranks ``dest`` (k,); return the received rows."""
        from mpi4py import MPI
        order = np.argsort(dest, kind="stable")
        buf = np.ascontiguousarray(send[order], dtype=np.float64)
        scount = np.bincount(dest, minlength=self.size).astype(np.int64) * ncols
        rcount = np.empty(self.size, np.int64)
        self.comm.Alltoall(scount, rcount)
        sdispl = np.concatenate([[0], np.cumsum(scount)[:-1]])
        rdispl = np.concatenate([[0], np.cumsum(rcount)[:-1]])
        recv = np.empty(int(rcount.sum()), np.float64)
        self.comm.Alltoallv([buf, (scount, sdispl), MPI.DOUBLE], [recv, (rcount, rdispl), MPI.DOUBLE])
        return recv.reshape(-1, ncols)

    def owner(self, x: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.cuts, x, side="right") - 1

    def migrate(self, cols: np.ndarray) -> tuple[np.ndarray, bool]:
        """cols: (n, k) per-particle data with x in column 0.  Returns the rows this rank owns
        afterwards (kept rows first, in their order, then the arrivals) and whether any moved."""
        if self.size == 1:
            return cols, False
        own = self.owner(cols[:, 0])
        leave = own != self.rank
        nleave = allreduce(self.comm, int(leave.sum()), "sum")
        if nleave == 0:
            return cols, False
        recv = self._alltoallv(cols[leave], own[leave], cols.shape[1])
        return np.concatenate([cols[~leave], recv]), True

    def halo(self, cols: np.ndarray) -> np.ndarray:
        """Copies of this rank's particles within halo_width of other ranks' slabs, sent there;
        returns the halo received (rows of cols' layout, x in column 0)."""
        if self.size == 1:
            return cols[:0]
        x = cols[:, 0]
        w = self.halo_width
        rows, dest = [], []
        for r in range(self.size):
            if r == self.rank:
                continue
            sel = np.nonzero((x >= self.cuts[r] - w) & (x < self.cuts[r + 1] + w))[0]
            rows.append(sel)
            dest.append(np.full(sel.size, r, np.int64))
        sel = np.concatenate(rows)
        return self._alltoallv(cols[sel], np.concatenate(dest), cols.shape[1])
