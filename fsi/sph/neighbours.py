"""Cell-list neighbour search in numba.

The plane is cut into rectangular cells csx wide and csy high (for the pair loop csx = h,
csy = 2h: a particle's neighbours within the support 2h lie in the 3 cell rows and 5 cell
columns around it).  Particles are counting-sorted by the row-major cell index
c = iy * ncx + ix, so that all particles of one cell row segment [ix0, ix1] are *contiguous*
in the sorted arrays (memory locality; see :mod:`fsi.sph.rates` for the loop built on it).

Nothing here knows any physics.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

MAX_CELLS = 8_000_000      # beyond this the cells are enlarged (runaway particle far away)


class Cells(NamedTuple):
    """A grid as the numba kernels take it: cells csx x csy from (x0, y0), ncx x ncy of them."""
    x0: float
    y0: float
    csx: float
    csy: float
    ncx: int
    ncy: int


class Grid:
    """A uniform grid of csx x csy cells over a bounding box (padded by one cell)."""

    def __init__(self, xmin, ymin, xmax, ymax, csx, csy=None):
        csx = float(csx)
        csy = csx if csy is None else float(csy)
        while True:
            ncx = int(math.floor((xmax - xmin) / csx)) + 3
            ncy = int(math.floor((ymax - ymin) / csy)) + 3
            if ncx * ncy <= MAX_CELLS:
                break
            csx *= 2.0
            csy *= 2.0
        self.csx, self.csy, self.ncx, self.ncy = csx, csy, ncx, ncy
        self.x0, self.y0 = xmin - csx, ymin - csy

    @property
    def ncells(self):
        return self.ncx * self.ncy

    def params(self) -> Cells:
        return Cells(self.x0, self.y0, self.csx, self.csy, self.ncx, self.ncy)


@njit(error_model="numpy", cache=True)
def bbox(x, y, n):
    """Bounding box of the first n points (xmin, ymin, xmax, ymax)."""
    if n == 0:
        return 0.0, 0.0, 0.0, 0.0
    x0, y0, x1, y1 = x[0], y[0], x[0], y[0]
    for i in range(1, n):
        x0 = min(x0, x[i]); x1 = max(x1, x[i])
        y0 = min(y0, y[i]); y1 = max(y1, y[i])
    return x0, y0, x1, y1


@njit(inline="always", error_model="numpy", cache=True)
def cell_of(x, y, x0, y0, csx, csy, ncx, ncy):
    """Row-major cell index of a point (clamped into the grid)."""
    ix = min(max(int((x - x0) / csx), 0), ncx - 1)
    iy = min(max(int((y - y0) / csy), 0), ncy - 1)
    return iy * ncx + ix


@njit(error_model="numpy", cache=True)
def counting_sort(x, y, x0, y0, csx, csy, ncx, ncy):
    """Stable counting sort by cell.  Returns (order, cell_start): sorted position k holds
    particle order[k]; the particles of cell c are at k in [cell_start[c], cell_start[c+1])."""
    n = x.shape[0]
    ncells = ncx * ncy
    cell = np.empty(n, np.int64)
    count = np.zeros(ncells + 1, np.int64)
    for i in range(n):
        c = cell_of(x[i], y[i], x0, y0, csx, csy, ncx, ncy)
        cell[i] = c
        count[c + 1] += 1
    for c in range(ncells):
        count[c + 1] += count[c]
    start = count.copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        c = cell[i]
        order[start[c]] = i
        start[c] += 1
    return order, count


@njit(error_model="numpy", cache=True)
def counting_order(cell, n, ncells):
    """Stable counting sort of the first n precomputed cell indices: (order, cell_start) as
    :func:`counting_sort` returns them."""
    start = np.zeros(ncells + 1, np.int64)
    for i in range(n):
        start[cell[i] + 1] += 1
    for c in range(ncells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, start


@njit(error_model="numpy", cache=True)
def query_near(px, py, radius, sx, sy, nown, x0, y0, csx, csy, ncx, ncy, order, start):
    """Indices i < nown (into sx, sy) of the points within ``radius`` of any point (px, py),
    each once, in increasing order, using the cell list (order, start) of sx, sy (which may
    hold further points beyond nown, e.g. halo and mirror sources, that are skipped)."""
    mark = np.zeros(nown, np.bool_)
    r2 = radius * radius
    rx = int(math.ceil(radius / csx))
    ry = int(math.ceil(radius / csy))
    for a in range(px.shape[0]):
        ix = int(math.floor((px[a] - x0) / csx))
        iy = int(math.floor((py[a] - y0) / csy))
        for jy in range(max(iy - ry, 0), min(iy + ry, ncy - 1) + 1):
            jx0 = max(ix - rx, 0); jx1 = min(ix + rx, ncx - 1)
            if jx1 < jx0:
                continue
            for k in range(start[jy * ncx + jx0], start[jy * ncx + jx1 + 1]):
                i = order[k]
                if i < nown:
                    dx = sx[i] - px[a]
                    dy = sy[i] - py[a]
                    if dx * dx + dy * dy <= r2:
                        mark[i] = True
    return np.flatnonzero(mark)


def near(points, radius, x, cs):
    """neighbours_near for an (n, 2) position array: indices within radius of any point."""
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    n = x.shape[0]
    if n == 0 or points.shape[0] == 0:
        return np.empty(0, np.int64)
    xs = np.ascontiguousarray(x[:, 0])
    ys = np.ascontiguousarray(x[:, 1])
    lo = np.minimum(points.min(axis=0) - radius, [xs.min(), ys.min()])
    hi = np.maximum(points.max(axis=0) + radius, [xs.max(), ys.max()])
    g = Grid(lo[0], lo[1], hi[0], hi[1], max(cs, radius))
    order, start = counting_sort(xs, ys, *g.params())
    return query_near(points[:, 0].copy(), points[:, 1].copy(), float(radius), xs, ys, n,
                      *g.params(), order, start)
