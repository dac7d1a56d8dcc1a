"""Wetted surface of the structure, as the contact sees it (METHOD.md §3).

The structure hands over a ``Surface`` (docs/INTERFACES.md): deformed points, segments
(a Q2 edge is two linear segments through its mid node) oriented so that the outward
normal of segment A→B is (dy, −dx)/l, and the global PETSc DOFs of each point.  Here we
add what detection needs:

* per segment: unit tangent t = (x_B − x_A)/l, outward normal n = (t_y, −t_x), length l;
* per point: the pseudo-normal (normalised sum of the unit normals of the segments that
  meet there).  In 2D it is the bisector of the two normals, which gives the correct
  inside/outside sign for a point whose nearest feature is that vertex (Bærentzen &
  Aanæs 2005, angle-weighted pseudo-normals; with two segments the angle weights are equal);
* a uniform bin grid over the segments' bounding boxes inflated by the search radius, in
  CSR form (``bin_start``, ``bin_items``), so that a particle looks only at the segments of
  its own bin.

Everything here is vectorised numpy; the arrays are rebuilt every step (a few hundred
segments: tens of microseconds).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Wetted:
    points: np.ndarray        # (n,2) deformed coordinates
    segments: np.ndarray      # (m,2) int64, A -> B
    dofs: np.ndarray          # (n,2) int64 global PETSc DOFs (x, y) of each point
    tangents: np.ndarray      # (m,2)
    normals: np.ndarray       # (m,2) outward (dy, -dx)/l
    lengths: np.ndarray       # (m,)
    vertex_normals: np.ndarray  # (n,2) pseudo-normals (zero for points on no segment)


def wetted(surface) -> Wetted:
    """Segment geometry of a ``Surface`` (deformed configuration)."""
    pts = np.ascontiguousarray(surface.points, dtype=np.float64)
    seg = np.ascontiguousarray(surface.segments, dtype=np.int64)
    dofs = np.ascontiguousarray(surface.dofs, dtype=np.int64)
    d = pts[seg[:, 1]] - pts[seg[:, 0]]
    ln = np.sqrt(np.einsum("ij,ij->i", d, d))
    if np.any(ln <= 0.0):
        raise ValueError("wetted surface has a segment of zero length")
    t = d / ln[:, None]
    nrm = np.column_stack((t[:, 1], -t[:, 0]))
    n = len(pts)
    vn = np.column_stack([np.bincount(seg[:, 0], nrm[:, c], n) + np.bincount(seg[:, 1], nrm[:, c], n)
                          for c in (0, 1)])
    vl = np.sqrt(np.einsum("ij,ij->i", vn, vn))
    ok = vl > 1e-12
    vn[ok] /= vl[ok, None]
    return Wetted(pts, seg, dofs, t, nrm, ln, vn)


@dataclass
class SegmentBins:
    """Uniform grid; bin (i, j) lists every segment whose bounding box, inflated by
    ``radius``, overlaps the bin.  A point in bin (i, j) within ``radius`` of a segment
    finds that segment in its own bin's list."""
    origin: np.ndarray        # (2,)
    size: float               # bin edge
    nx: int
    ny: int
    bin_start: np.ndarray     # (nx*ny+1,) int64
    bin_items: np.ndarray     # segment indices


def build_bins(w: Wetted, radius: float, size: float | None = None) -> SegmentBins:
    """Bins of edge ``size`` (default: max(mean segment length, radius)) over the inflated
    bounding box of the surface; vectorised insertion (np.repeat over each segment's bin
    rectangle)."""
    a, b = w.points[w.segments[:, 0]], w.points[w.segments[:, 1]]
    lo = np.minimum(a, b) - radius
    hi = np.maximum(a, b) + radius
    if size is None:
        size = max(float(w.lengths.mean()), radius)
    origin = lo.min(axis=0)
    top = hi.max(axis=0)
    nx = max(1, int(np.ceil((top[0] - origin[0]) / size)))
    ny = max(1, int(np.ceil((top[1] - origin[1]) / size)))
    ij0 = ((lo - origin) / size).astype(np.int64)
    ij1 = np.minimum(((hi - origin) / size).astype(np.int64), [nx - 1, ny - 1])
    i0, j0 = ij0[:, 0], ij0[:, 1]
    i1, j1 = ij1[:, 0], ij1[:, 1]
    ni, nj = i1 - i0 + 1, j1 - j0 + 1
    cnt = ni * nj
    seg_id = np.repeat(np.arange(len(cnt)), cnt)
    k = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)   # local index in the rectangle
    ii = i0[seg_id] + k % ni[seg_id]
    jj = j0[seg_id] + k // ni[seg_id]
    cell = jj * nx + ii
    order = np.argsort(cell, kind="stable")
    items = seg_id[order].astype(np.int64)
    start = np.concatenate(([0], np.cumsum(np.bincount(cell, minlength=nx * ny)))).astype(np.int64)
    return SegmentBins(origin.astype(np.float64), float(size), nx, ny, start, items)


def sample_points(w: Wetted) -> np.ndarray:
    """Points at which the fluid's cell list is queried: the surface points and the
    segment midpoints.  Every point within r of the polyline is within
    r + max(l)/4 of one of these."""
    mid = 0.5 * (w.points[w.segments[:, 0]] + w.points[w.segments[:, 1]])
    used = np.unique(w.segments)
    return np.vstack((w.points[used], mid))
