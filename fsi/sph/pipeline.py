"""Threaded kernels of one step, before the pair loop (plumbing: no physics of their own).

The per-particle physics (kick, drift, predict: :mod:`fsi.sph.integrate`; wall safeguard and
mirror images: :mod:`fsi.sph.walls`) is applied in as few parallel regions as possible (each
region costs a wake-up of the worker threads, 20-100 us on this shared machine), with the
dynamic chunk scheduling of :mod:`fsi.sph.parallel`:

1. ``advance``  (per owned particle) overwrite check, kick, drift, safeguard, predict; writes the
   predicted state into the *source* arrays sx, sy, svx, svy, srho [0, n); optionally also
   counts each particle's mirror images and the bounding box of particles and images per chunk.
   (``mirror_count`` does the counting alone: MPI, re-sort steps and evaluations at rest.)
2. ``place``  (per base particle: owned + halo) writes the mirror images after the base
   particles, at per-chunk offsets (so in the same order as a serial pass), and the cell of
   every source.
3. a serial counting sort of the cells (:func:`fsi.sph.neighbours.counting_order`), then the pair
   loop (:func:`fsi.sph.rates.pair_rows`), which also applies the final kick.

Every output is per particle, or per fixed chunk reduced in chunk order: bitwise independent of
the number of threads.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from fsi.sph.integrate import honour_overwrite_one, kick_drift_one, predict_one
from fsi.sph.neighbours import cell_of
from fsi.sph.parallel import CHUNK, fetch_add
from fsi.sph.walls import MAX_HITS, MAX_IMAGES, maybe_crossing, near_wall, safeguard_one, write_images


@njit(error_model="numpy", cache=True)
def _image_box(x, y, vx, vy, rho, seg, adj, R, hits, tx, ty, tvx, tvy, trho, box, c):
    """Number of mirror images of a particle near a wall; extends the bounding box box[c]."""
    k = write_images(x, y, vx, vy, rho, seg, adj, R, hits, tx, ty, tvx, tvy, trho, 0)
    for j in range(k):
        box[c, 0] = min(box[c, 0], tx[j]); box[c, 1] = min(box[c, 1], ty[j])
        box[c, 2] = max(box[c, 2], tx[j]); box[c, 3] = max(box[c, 3], ty[j])
    return k


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def _images_of(i, sx, sy, svx, svy, srho, seg, adj, R, hits, tx, ty, tvx, tvy, trho, nimg, box, c):
    """Count the images of source i (into nimg[i]) and extend the chunk bounding box box[c]."""
    x = sx[i]; y = sy[i]
    box[c, 0] = min(box[c, 0], x); box[c, 1] = min(box[c, 1], y)
    box[c, 2] = max(box[c, 2], x); box[c, 3] = max(box[c, 3], y)
    k = 0
    if near_wall(x, y, seg, R):
        k = _image_box(x, y, svx[i], svy[i], srho[i], seg, adj, R, hits, tx, ty, tvx, tvy, trho, box, c)
    nimg[i] = k
    return k


@njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def advance(x, v, a, rho, drho, xs, p, p_last, rho_last, honour, rho0, b, gamma, eps, dt, seg, dmin,
            vh, rhoh, sx, sy, svx, svy, srho, count, adj, R, nimg, box, cnt, nthreads, ctr):
    """Step 1 (module docstring) for the n owned particles; x, vh modified/written in place.
    With ``count``: nimg[i] (images per particle), box[c] (bbox of chunk c's particles and
    images, must come in as +inf/-inf) and cnt[c] (images of chunk c)."""
    n = x.shape[0]
    nch = (n + CHUNK - 1) // CHUNK
    nseg = seg.shape[0]
    hbuf = np.empty((nthreads, MAX_HITS), np.int64)      # per-thread scratch (see rates.pair_rows)
    tbuf = np.empty((nthreads, 5, MAX_IMAGES))
    for t in prange(nthreads):
        hits = hbuf[t]
        tx = tbuf[t, 0]; ty = tbuf[t, 1]; tvx = tbuf[t, 2]; tvy = tbuf[t, 3]; trho = tbuf[t, 4]
        while True:
            c = fetch_add(ctr, 0, 1)
            if c >= nch:
                break
            m = 0
            for i in range(c * CHUNK, min(n, (c + 1) * CHUNK)):
                if honour:
                    honour_overwrite_one(i, p, p_last, rho, rho_last, rho0, b, gamma)
                x0, y0 = kick_drift_one(i, x, v, a, rho, drho, xs, eps, dt, vh, rhoh)
                if nseg > 0 and maybe_crossing(x0, y0, x[i, 0], x[i, 1], seg):
                    qx, qy, ux, uy, hit = safeguard_one(x0, y0, x[i, 0], x[i, 1], vh[i, 0], vh[i, 1],
                                                        seg, dmin)
                    x[i, 0] = qx; x[i, 1] = qy; vh[i, 0] = ux; vh[i, 1] = uy
                wx, wy, rs = predict_one(i, vh, rhoh, a, drho, dt)
                sx[i] = x[i, 0]; sy[i] = x[i, 1]; svx[i] = wx; svy[i] = wy; srho[i] = rs
                if count:
                    m += _images_of(i, sx, sy, svx, svy, srho, seg, adj, R, hits, tx, ty, tvx, tvy,
                                    trho, nimg, box, c)
            if count:
                cnt[c] = m


@njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def mirror_count(sx, sy, svx, svy, srho, nb, seg, adj, R, nimg, box, cnt, nthreads, ctr):
    """The counting part of :func:`advance` alone, over the nb base sources."""
    nch = (nb + CHUNK - 1) // CHUNK
    hbuf = np.empty((nthreads, MAX_HITS), np.int64)      # per-thread scratch (see rates.pair_rows)
    tbuf = np.empty((nthreads, 5, MAX_IMAGES))
    for t in prange(nthreads):
        hits = hbuf[t]
        tx = tbuf[t, 0]; ty = tbuf[t, 1]; tvx = tbuf[t, 2]; tvy = tbuf[t, 3]; trho = tbuf[t, 4]
        while True:
            c = fetch_add(ctr, 0, 1)
            if c >= nch:
                break
            m = 0
            for i in range(c * CHUNK, min(nb, (c + 1) * CHUNK)):
                m += _images_of(i, sx, sy, svx, svy, srho, seg, adj, R, hits, tx, ty, tvx, tvy,
                                trho, nimg, box, c)
            cnt[c] = m


@njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def place(sx, sy, svx, svy, srho, nb, nimg, moff, seg, adj, R, x0, y0, csx, csy, ncx, ncy, scell,
          nthreads, ctr):
    """Step 2: the images of chunk c's base sources at moff[c], moff[c] + 1, ... (after the nb
    base sources, in the serial order), and the cell of every base source and image."""
    nch = (nb + CHUNK - 1) // CHUNK
    hbuf = np.empty((nthreads, MAX_HITS), np.int64)
    for t in prange(nthreads):
        hits = hbuf[t]
        while True:
            c = fetch_add(ctr, 0, 1)
            if c >= nch:
                break
            o = moff[c]
            for i in range(c * CHUNK, min(nb, (c + 1) * CHUNK)):
                scell[i] = cell_of(sx[i], sy[i], x0, y0, csx, csy, ncx, ncy)
                if nimg[i] > 0:
                    o1 = write_images(sx[i], sy[i], svx[i], svy[i], srho[i], seg, adj, R, hits,
                                      sx, sy, svx, svy, srho, o)
                    for j in range(o, o1):
                        scell[j] = cell_of(sx[j], sy[j], x0, y0, csx, csy, ncx, ncy)
                    o = o1


def reduce_box(box):
    """(xmin, ymin, xmax, ymax) over the chunk boxes (exact: min/max)."""
    if box.shape[0] == 0:
        return math.inf, math.inf, -math.inf, -math.inf
    return (float(box[:, 0].min()), float(box[:, 1].min()), float(box[:, 2].max()),
            float(box[:, 3].max()))


def fresh_box(nch):
    box = np.empty((nch, 4))
    box[:, :2] = np.inf
    box[:, 2:] = -np.inf
    return box
