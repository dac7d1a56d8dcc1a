"""Rigid free-slip walls from polylines: mirror particles and a no-crossing safeguard.

Mirror particles (METHOD.md §1).  Every particle (owned or halo) closer than the kernel support
2h to a wall segment, with the foot of its perpendicular on the segment, gets an image across
the segment's line: position x' = x - 2 d n (d = n.(x - A) the signed distance, n the unit
normal), velocity v' = v - 2 (v.n) n (normal component reversed, tangential kept: free slip),
same density and pressure.  Where a particle has images across two segments that share an end
point (a corner, e.g. the tank's floor and side wall), it also gets the double image (the first
image reflected across the second segment's line): at a right-angled corner that is the point
reflection through the corner, which completes the kernel support there.  At a convex corner
(fluid outside the angle) the feet never lie on both segments, so no double image is formed;
there the kernel support is incomplete in the wedge beyond the corner (a known limitation of
mirror walls).  Walls are taken to have fluid on one side within 2h: a thin wall with fluid
close on both sides would let particles interact through it (the safeguard still forbids
crossing).

Safeguard.  Mirror particles give a repulsion that vanishes as a particle reaches the wall (the
cubic spline gradient is zero at r = 0), so nothing in the equations forbids crossing in one
large or violent step.  After each drift the path x_old -> x_new of every particle is tested
against every wall segment; at the first crossing along the path the end point is reflected
across the segment's line (specular reflection, kept at least ``dmin`` on the fluid side) and
the normal velocity is reversed if it points into the wall; the reflected path is tested again
(corners: up to 4 reflections); if it still crosses, the particle stays at x_old with zero
normal velocity.  So no particle ever ends a step on the other side of a wall.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from fsi.sph.parallel import CHUNK

MAX_HITS = 8        # mirror segments per particle considered (corners need 2)


def segments(walls) -> tuple[np.ndarray, np.ndarray]:
    """Segment table (ns, 9): ax, ay, bx, by, tx, ty, nx, ny, length; and the (ns, ns)
    adjacency (segments sharing an end point, within 1e-12 relative)."""
    rows = []
    for w in walls:
        pts = [tuple(map(float, p)) for p in w.points]
        for (ax, ay), (bx, by) in zip(pts[:-1], pts[1:]):
            L = math.hypot(bx - ax, by - ay)
            tx, ty = (bx - ax) / L, (by - ay) / L
            rows.append((ax, ay, bx, by, tx, ty, ty, -tx, L))
    seg = np.array(rows, dtype=np.float64).reshape(-1, 9)
    ns = seg.shape[0]
    adj = np.zeros((ns, ns), np.bool_)
    scale = max(1.0, float(np.abs(seg[:, :4]).max())) if ns else 1.0
    for i in range(ns):
        for j in range(i + 1, ns):
            ends_i = (seg[i, 0:2], seg[i, 2:4])
            ends_j = (seg[j, 0:2], seg[j, 2:4])
            if any(np.abs(p - q).max() <= 1e-12 * scale for p in ends_i for q in ends_j):
                adj[i, j] = adj[j, i] = True
    return seg, adj


@njit(inline="always", error_model="numpy", cache=True)
def _reflect(x, y, vx, vy, seg, s):
    """Image of (x, y, vx, vy) across the line of segment s (free slip)."""
    nx = seg[s, 6]; ny = seg[s, 7]
    d = nx * (x - seg[s, 0]) + ny * (y - seg[s, 1])
    vn = vx * nx + vy * ny
    return x - 2.0 * d * nx, y - 2.0 * d * ny, vx - 2.0 * vn * nx, vy - 2.0 * vn * ny


@njit(error_model="numpy", cache=True)
def _hits(x, y, seg, R, out):
    """Segments within R of (x, y) with the foot of the perpendicular on the segment."""
    k = 0
    for s in range(seg.shape[0]):
        rx = x - seg[s, 0]; ry = y - seg[s, 1]
        d = rx * seg[s, 6] + ry * seg[s, 7]
        t = rx * seg[s, 4] + ry * seg[s, 5]
        if abs(d) < R and t >= 0.0 and t <= seg[s, 8] and k < MAX_HITS:
            out[k] = s
            k += 1
    return k


@njit(fastmath=True, error_model="numpy", cache=True)
def near_wall_measure(sx, sy, a, b, seg, R, f):
    """f[i - a] for the points i in [a, b): <= 0 where some segment has the point within R of
    its line (|d| <= R, d = n.(x - A)) with the foot on it (0 <= t <= L): min over segments of
    max(|d| - R, -t, t - L).  A float min/max pass, one segment at a time, written as a loop
    over CHUNK-sized views (the shape LLVM vectorises, see fsi.sph.pipeline).  Computed with
    fastmath, so callers flag f <= 1e-9 R: a superset of the exact test of :func:`_hits`,
    which every flagged point then goes through."""
    for i0 in range(a, b, CHUNK):
        i1 = min(b, i0 + CHUNK)
        m = i1 - i0
        px = sx[i0:i1]; py = sy[i0:i1]; fv = f[i0 - a:i1 - a]
        for j in range(m):
            fv[j] = np.inf
        for s in range(seg.shape[0]):
            ax = seg[s, 0]; ay = seg[s, 1]; tx = seg[s, 4]; ty = seg[s, 5]
            nx = seg[s, 6]; ny = seg[s, 7]; L = seg[s, 8]
            for j in range(m):
                rx = px[j] - ax; ry = py[j] - ay
                d = rx * nx + ry * ny
                t = rx * tx + ry * ty
                fv[j] = min(fv[j], max(abs(d) - R, max(-t, t - L)))


@njit(error_model="numpy", cache=True)
def _near_any(bx, by, seg, R):
    """Indices of the particles flagged near a wall by :func:`near_wall_measure`."""
    n = bx.shape[0]
    f = np.empty(n)
    near_wall_measure(bx, by, 0, n, seg, R, f)
    return np.nonzero(f <= 1e-9 * R)[0]


MAX_IMAGES = MAX_HITS + MAX_HITS * (MAX_HITS - 1) // 2     # singles + corner doubles


@njit(error_model="numpy", cache=True)
def write_images(x, y, vx, vy, rho, seg, adj, R, hits, mx, my, mvx, mvy, mrho, o):
    """The mirror particles of one particle (single images across every segment within R with
    the foot on it, then the double image across each adjacent later segment: the order of
    :func:`mirror_particles`), written at o, o+1, ...; returns the next free index."""
    k = _hits(x, y, seg, R, hits)
    for p in range(k):
        x1, y1, u1, w1 = _reflect(x, y, vx, vy, seg, hits[p])
        mx[o] = x1; my[o] = y1; mvx[o] = u1; mvy[o] = w1; mrho[o] = rho
        o += 1
        for q in range(p + 1, k):
            if adj[hits[p], hits[q]]:
                x2, y2, u2, w2 = _reflect(x1, y1, u1, w1, seg, hits[q])
                mx[o] = x2; my[o] = y2; mvx[o] = u2; mvy[o] = w2; mrho[o] = rho
                o += 1
    return o


@njit(error_model="numpy", cache=True)
def mirror_particles(bx, by, bvx, bvy, brho, seg, adj, R):
    """Mirror particles of the base particles (owned and halo) for the wall segments ``seg``:
    single images across every segment within R (= 2h), double images at corners.  Returns
    (x, y, vx, vy, rho) of the mirrors."""
    if seg.shape[0] == 0:
        e = np.empty(0)
        return e, e.copy(), e.copy(), e.copy(), e.copy()
    idx = _near_any(bx, by, seg, R)
    n = idx.shape[0]
    nhit = np.zeros(n, np.int64)
    hits = np.empty((n, MAX_HITS), np.int64)
    m = 0
    for a in range(n):
        i = idx[a]
        k = _hits(bx[i], by[i], seg, R, hits[a])
        nhit[a] = k
        m += k
        for p in range(k):
            for q in range(p + 1, k):
                if adj[hits[a, p], hits[a, q]]:
                    m += 1
    mx = np.empty(m); my = np.empty(m); mvx = np.empty(m); mvy = np.empty(m); mrho = np.empty(m)
    o = 0
    for a in range(n):
        i = idx[a]
        k = nhit[a]
        for p in range(k):
            x1, y1, u1, w1 = _reflect(bx[i], by[i], bvx[i], bvy[i], seg, hits[a, p])
            mx[o] = x1; my[o] = y1; mvx[o] = u1; mvy[o] = w1; mrho[o] = brho[i]
            o += 1
            for q in range(p + 1, k):
                if adj[hits[a, p], hits[a, q]]:
                    x2, y2, u2, w2 = _reflect(x1, y1, u1, w1, seg, hits[a, q])
                    mx[o] = x2; my[o] = y2; mvx[o] = u2; mvy[o] = w2; mrho[o] = brho[i]
                    o += 1
    return mx, my, mvx, mvy, mrho


@njit(error_model="numpy", cache=True)
def _first_crossing(x0, y0, x1, y1, seg):
    """First wall segment crossed by the path (x0, y0) -> (x1, y1): (segment, lambda) or (-1, 2)."""
    best = -1
    lam_best = 2.0
    for s in range(seg.shape[0]):
        ax = seg[s, 0]; ay = seg[s, 1]; nx = seg[s, 6]; ny = seg[s, 7]
        d0 = nx * (x0 - ax) + ny * (y0 - ay)
        d1 = nx * (x1 - ax) + ny * (y1 - ay)
        if d0 == 0.0 or (d0 > 0.0 and d1 > 0.0) or (d0 < 0.0 and d1 < 0.0):
            continue
        lam = d0 / (d0 - d1)
        cx = x0 + lam * (x1 - x0) - ax
        cy = y0 + lam * (y1 - y0) - ay
        t = cx * seg[s, 4] + cy * seg[s, 5]
        tol = 1e-9 * seg[s, 8]
        if t >= -tol and t <= seg[s, 8] + tol and lam < lam_best:
            best = s
            lam_best = lam
    return best, lam_best


@njit(fastmath=True, error_model="numpy", cache=True)
def _maybe_crossing(xold, x, seg):
    """Particles whose drift changes side (or lands on) the line of some segment: a
    vectorisable pre-pass; the exact test runs on these only."""
    n = x.shape[0]
    flag = np.zeros(n, np.bool_)
    for s in range(seg.shape[0]):
        ax = seg[s, 0]; ay = seg[s, 1]; nx = seg[s, 6]; ny = seg[s, 7]
        for i in range(n):
            d0 = nx * (xold[i, 0] - ax) + ny * (xold[i, 1] - ay)
            d1 = nx * (x[i, 0] - ax) + ny * (x[i, 1] - ay)
            flag[i] = flag[i] | (d0 * d1 <= 0.0)
    return np.nonzero(flag)[0]


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def maybe_crossing(x0, y0, x1, y1, seg):
    """Per-particle form of :func:`_maybe_crossing` (the same test, for the parallel kernels)."""
    flag = False
    for s in range(seg.shape[0]):
        ax = seg[s, 0]; ay = seg[s, 1]; nx = seg[s, 6]; ny = seg[s, 7]
        d0 = nx * (x0 - ax) + ny * (y0 - ay)
        d1 = nx * (x1 - ax) + ny * (y1 - ay)
        flag = flag | (d0 * d1 <= 0.0)
    return flag


@njit(error_model="numpy", cache=True)
def safeguard_one(x0, y0, qx, qy, vx, vy, seg, dmin):
    """The safeguard of one particle whose drift (x0, y0) -> (qx, qy) may cross a wall (module
    docstring).  Returns the corrected (qx, qy, vx, vy) and whether it was reflected."""
    px = x0; py = y0
    ok = False
    hit = False
    for it in range(4):
        s, lam = _first_crossing(px, py, qx, qy, seg)
        if s < 0:
            ok = True
            break
        hit = True
        ax = seg[s, 0]; ay = seg[s, 1]; nx = seg[s, 6]; ny = seg[s, 7]
        d0 = nx * (px - ax) + ny * (py - ay)
        side = 1.0 if d0 > 0.0 else -1.0
        # crossing point, nudged dmin back to the fluid side: start of the reflected path
        cx = px + lam * (qx - px); cy = py + lam * (qy - py)
        dc = nx * (cx - ax) + ny * (cy - ay)
        cx += (side * dmin - dc) * nx; cy += (side * dmin - dc) * ny
        # specular reflection of the end point, at least dmin on the fluid side
        d1 = nx * (qx - ax) + ny * (qy - ay)
        dn = -d1
        if side * dn < dmin:
            dn = side * dmin
        qx += (dn - d1) * nx; qy += (dn - d1) * ny
        vn = vx * nx + vy * ny
        if vn * side < 0.0:
            vx -= 2.0 * vn * nx; vy -= 2.0 * vn * ny
        px = cx; py = cy
    if not ok:
        s, lam = _first_crossing(x0, y0, qx, qy, seg)
        if s >= 0:
            qx = x0; qy = y0
            nx = seg[s, 6]; ny = seg[s, 7]
            vn = vx * nx + vy * ny
            vx -= vn * nx; vy -= vn * ny
    return qx, qy, vx, vy, hit


@njit(error_model="numpy", cache=True)
def safeguard(xold, x, v, seg, dmin):
    """Reflect every particle whose drift xold[i] -> x[i] crosses a wall segment (see the
    module docstring); x and v (n, 2) are modified in place.  Returns the number of particles
    reflected."""
    if seg.shape[0] == 0:
        return 0
    nref = 0
    for i in _maybe_crossing(xold, x, seg):
        qx, qy, vx, vy, hit = safeguard_one(xold[i, 0], xold[i, 1], x[i, 0], x[i, 1], v[i, 0], v[i, 1],
                                            seg, dmin)
        if hit:
            nref += 1
        x[i, 0] = qx; x[i, 1] = qy
        v[i, 0] = vx; v[i, 1] = vy
    return nref
