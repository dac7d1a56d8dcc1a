"""Rigid free-slip walls from polylines, fixed or moving: mirror particles and a no-crossing safeguard.

Mirror particles (METHOD.md §1).  Every particle (owned or halo) closer than the kernel support
2h to a wall segment, with the foot of its perpendicular on the segment, gets an image across
the segment's line: position x' = x - 2 d n (d = n.(x - A) the signed distance, n the unit
normal), velocity v' = v - 2 ((v - w).n) n with w the wall's velocity at the foot (the normal
velocity relative to the wall reversed, tangential kept: a free-slip wall that moves; w = 0 for
a fixed wall), same density and pressure.  Where a particle has images across two segments that
share an end point (a corner, e.g. the tank's floor and side wall), it also gets the double
image (the first image reflected across the second segment's line): at a right-angled corner
that is the point reflection through the corner, which completes the kernel support there.  At
a convex corner (fluid outside the angle) the feet never lie on both segments, so no double
image is formed; there the kernel support is incomplete in the wedge beyond the corner (a known
limitation of mirror walls).  Walls are taken to have fluid on one side within 2h: a thin wall
with fluid close on both sides would let particles interact through it (the safeguard still
forbids crossing).

Moving walls (fsi.motion): the segment table holds each segment at the end of the current
step (t + dt), its velocity there (that of end A and the angular velocity) and its position at
the start of the step (t).  Corners (double images) join segments of one wall, or of two fixed
walls: two walls in different motions part, so their common end point is no corner.

Safeguard.  Mirror particles give a repulsion that vanishes as a particle reaches the wall (the
cubic spline gradient is zero at r = 0), so nothing in the equations forbids crossing in one
large or violent step.  After each drift the path x_old -> x_new of every particle is tested
against every wall segment *in the segment's frame*: x_old relative to the segment at t, x_new
relative to it at t + dt (d0 = n(t).(x_old - A(t)), d1 = n(t+dt).(x_new - A(t+dt)), and likewise
the coordinates along it), which for a fixed wall is the plain path.  At the first crossing
along the path the end point is reflected across the segment's line (specular reflection, kept
at least ``dmin`` on the fluid side) and the normal velocity relative to the wall is reversed if
it points into the wall; the reflected path is tested again (corners: up to 4 reflections), from
the crossing point at the time it was reached (a moving segment's frame is interpolated linearly
within the step; after a moving segment, from its line at t + dt); if it still crosses, the
particle stays where x_old is carried by the crossed segment (x_old itself for a fixed wall)
with the wall's normal velocity.  So no particle ever ends a step on the other side of a wall,
fixed or moving.

The convex-corner limitation weighs more on a moving body: near a corner the images across one
face reach the fluid at the other face with the first face's reflected velocities.  A block
submerged in still water and lifted along its side faces at 0.05 m/s (2 cm wide, 5 mm spacing)
pulls the water above its top face apart (density 965) and blows up after 0.65 s.  Walls that
meet the water with concave corners (a tank, a paddle, a piston sliding on the floor) do not
have it; the lifting gate of cases/lifting_gate.toml has it at its foot for the ~0.07 s the
water runs under it before the gate is out.

The moving walls' power on the fluid (through these images) is :mod:`fsi.sph.wall_power`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from fsi.sph.parallel import CHUNK

MAX_HITS = 8        # mirror segments per particle considered (corners need 2)

# Columns of the segment table (one row per segment), at the end of the step unless "old".
AX, AY, BX, BY, TX, TY, NX, NY, LEN = range(9)
VAX, VAY, OMEGA = 9, 10, 11              # velocity of end A, angular velocity (rad/s)
OAX, OAY, OTX, OTY = 12, 13, 14, 15      # end A and tangent at the start of the step
MOVES = 16                               # 1.0 for a segment of a moving wall
NCOL = 17


def _segment_row(a, b, moves: bool) -> list[float]:
    (ax, ay), (bx, by) = a, b
    L = math.hypot(bx - ax, by - ay)
    tx, ty = (bx - ax) / L, (by - ay) / L
    return [ax, ay, bx, by, tx, ty, ty, -tx, L, 0.0, 0.0, 0.0, ax, ay, tx, ty, 1.0 if moves else 0.0]


def segments(walls) -> tuple[np.ndarray, np.ndarray]:
    """Segment table (ns, NCOL) of the walls as drawn (the columns above: velocity 0, the
    step's start equal to its end, MOVES set for the walls with a motion) and the (ns, ns)
    adjacency: segments sharing an end point (within 1e-12 relative) of one wall or of two
    fixed walls."""
    rows, owner, moving = [], [], []
    for k, w in enumerate(walls):
        pts = [tuple(map(float, p)) for p in w.points]
        moves = getattr(w, "motion", None) is not None
        for a, b in zip(pts[:-1], pts[1:]):
            rows.append(_segment_row(a, b, moves))
            owner.append(k)
            moving.append(moves)
    seg = np.array(rows, dtype=np.float64).reshape(-1, NCOL)
    ns = seg.shape[0]
    adj = np.zeros((ns, ns), np.bool_)
    scale = max(1.0, float(np.abs(seg[:, :4]).max())) if ns else 1.0
    for i in range(ns):
        for j in range(i + 1, ns):
            if owner[i] != owner[j] and (moving[i] or moving[j]):
                continue
            ends_i = (seg[i, 0:2], seg[i, 2:4])
            ends_j = (seg[j, 0:2], seg[j, 2:4])
            if any(np.abs(p - q).max() <= 1e-12 * scale for p in ends_i for q in ends_j):
                adj[i, j] = adj[j, i] = True
    return seg, adj


class MovingWalls:
    """The segments of the walls that have a motion (fsi.motion.RigidMotion), placed in the
    segment table at a time step's start and end (plumbing between the motions and the table:
    numpy, a few segments)."""

    def __init__(self, walls):
        self.items = []                  # (rows of the table, drawn end points A, B, motion)
        r = 0
        for w in walls:
            nseg = len(w.points) - 1
            m = getattr(w, "motion", None)
            if m is not None:
                pts = np.asarray(w.points, dtype=float)
                self.items.append((np.arange(r, r + nseg), pts[:-1], pts[1:], m))
            r += nseg

    def __bool__(self):
        return bool(self.items)

    def place(self, seg: np.ndarray, t_old: float, t_new: float) -> None:
        """Rows of the moving segments: position and velocity at t_new, position at t_old."""
        for rows, A0, B0, m in self.items:
            A, B = m.position(A0, t_new), m.position(B0, t_new)
            d = B - A
            L = np.hypot(d[:, 0], d[:, 1])
            t = d / L[:, None]
            seg[rows, AX] = A[:, 0]; seg[rows, AY] = A[:, 1]
            seg[rows, BX] = B[:, 0]; seg[rows, BY] = B[:, 1]
            seg[rows, TX] = t[:, 0]; seg[rows, TY] = t[:, 1]
            seg[rows, NX] = t[:, 1]; seg[rows, NY] = -t[:, 0]
            seg[rows, LEN] = L
            vA = m.velocity(A, t_new)
            seg[rows, VAX] = vA[:, 0]; seg[rows, VAY] = vA[:, 1]
            seg[rows, OMEGA] = m.state(t_new)[3]
            Ao, Bo = m.position(A0, t_old), m.position(B0, t_old)
            do = Bo - Ao
            to = do / np.hypot(do[:, 0], do[:, 1])[:, None]
            seg[rows, OAX] = Ao[:, 0]; seg[rows, OAY] = Ao[:, 1]
            seg[rows, OTX] = to[:, 0]; seg[rows, OTY] = to[:, 1]


@njit(inline="always", error_model="numpy", cache=True)
def wall_velocity(x, y, seg, s):
    """Velocity of segment s's wall at the point (x, y) of its line: v_A + omega e_z x (x - A)."""
    om = seg[s, OMEGA]
    return seg[s, VAX] - om * (y - seg[s, AY]), seg[s, VAY] + om * (x - seg[s, AX])


@njit(inline="always", error_model="numpy", cache=True)
def _reflect(x, y, vx, vy, seg, s):
    """Image of (x, y, vx, vy) across the line of segment s: a free-slip wall moving with the
    velocity w at the foot of the perpendicular (the normal velocity relative to it reversed).
    Returns the image's x, y, vx, vy and w (for wall_power)."""
    nx = seg[s, 6]; ny = seg[s, 7]
    d = nx * (x - seg[s, 0]) + ny * (y - seg[s, 1])
    wx, wy = wall_velocity(x - d * nx, y - d * ny, seg, s)
    vn = (vx - wx) * nx + (vy - wy) * ny
    return x - 2.0 * d * nx, y - 2.0 * d * ny, vx - 2.0 * vn * nx, vy - 2.0 * vn * ny, wx, wy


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


MAX_IMAGES = MAX_HITS + MAX_HITS * (MAX_HITS - 1) // 2     # singles + corner doubles


@njit(error_model="numpy", cache=True)
def write_images(x, y, vx, vy, rho, seg, adj, R, hits, mx, my, mvx, mvy, mrho, mwx, mwy, o):
    """The mirror particles of one particle (single images across every segment within R with
    the foot on it, then the double image across each adjacent later segment), written at o,
    o+1, ...; returns the next free index.  mwx, mwy:
    the wall's velocity where each image was reflected (0 at fixed walls; for wall_power)."""
    k = _hits(x, y, seg, R, hits)
    for p in range(k):
        x1, y1, u1, w1, a1, b1 = _reflect(x, y, vx, vy, seg, hits[p])
        mx[o] = x1; my[o] = y1; mvx[o] = u1; mvy[o] = w1; mrho[o] = rho; mwx[o] = a1; mwy[o] = b1
        o += 1
        for q in range(p + 1, k):
            if adj[hits[p], hits[q]]:
                x2, y2, u2, w2, a2, b2 = _reflect(x1, y1, u1, w1, seg, hits[q])
                mx[o] = x2; my[o] = y2; mvx[o] = u2; mvy[o] = w2; mrho[o] = rho
                mwx[o] = a2; mwy[o] = b2
                o += 1
    return o


@njit(inline="always", error_model="numpy", cache=True)
def _frame(seg, s, tau):
    """End A and unit tangent of segment s at the fraction tau of the step (0: its start, 1: its
    end; linear in between, for a moving segment; a fixed one is the same at every tau)."""
    if seg[s, MOVES] == 0.0 or tau <= 0.0:
        return seg[s, OAX], seg[s, OAY], seg[s, OTX], seg[s, OTY]
    if tau >= 1.0:
        return seg[s, 0], seg[s, 1], seg[s, 4], seg[s, 5]
    ax = seg[s, OAX] + tau * (seg[s, 0] - seg[s, OAX])
    ay = seg[s, OAY] + tau * (seg[s, 1] - seg[s, OAY])
    tx = seg[s, OTX] + tau * (seg[s, 4] - seg[s, OTX])
    ty = seg[s, OTY] + tau * (seg[s, 5] - seg[s, OTY])
    r = math.sqrt(tx * tx + ty * ty)
    return ax, ay, tx / r, ty / r


@njit(error_model="numpy", cache=True)
def _first_crossing(x0, y0, x1, y1, seg, tau):
    """First wall segment crossed by the path (x0, y0) -> (x1, y1) that starts at the fraction
    tau of the step and ends at its end, taken in each segment's frame (module docstring: the
    start relative to the segment at tau, the end relative to it at the step's end; the plain
    path for a fixed segment): (segment, lambda) or (-1, 2)."""
    best = -1
    lam_best = 2.0
    for s in range(seg.shape[0]):
        ax = seg[s, 0]; ay = seg[s, 1]; nx = seg[s, 6]; ny = seg[s, 7]
        oax, oay, otx, oty = _frame(seg, s, tau)
        d0 = oty * (x0 - oax) - otx * (y0 - oay)
        d1 = nx * (x1 - ax) + ny * (y1 - ay)
        if d0 == 0.0 or (d0 > 0.0 and d1 > 0.0) or (d0 < 0.0 and d1 < 0.0):
            continue
        lam = d0 / (d0 - d1)
        if seg[s, MOVES] != 0.0:
            t0 = otx * (x0 - oax) + oty * (y0 - oay)
            t = t0 + lam * (seg[s, 4] * (x1 - ax) + seg[s, 5] * (y1 - ay) - t0)
        else:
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
    """Particles whose drift changes side (or lands on) the line of some segment, in the
    segment's frame: a vectorisable pre-pass; the exact test runs on these only."""
    n = x.shape[0]
    flag = np.zeros(n, np.bool_)
    for s in range(seg.shape[0]):
        ax = seg[s, 0]; ay = seg[s, 1]; nx = seg[s, 6]; ny = seg[s, 7]
        oax = seg[s, OAX]; oay = seg[s, OAY]; onx = seg[s, OTY]; ony = -seg[s, OTX]
        for i in range(n):
            d0 = onx * (xold[i, 0] - oax) + ony * (xold[i, 1] - oay)
            d1 = nx * (x[i, 0] - ax) + ny * (x[i, 1] - ay)
            flag[i] = flag[i] | (d0 * d1 <= 0.0)
    return np.nonzero(flag)[0]


@njit(error_model="numpy", cache=True)
def safeguard_one(x0, y0, qx, qy, vx, vy, seg, dmin):
    """The safeguard of one particle whose drift (x0, y0) -> (qx, qy) may cross a wall (module
    docstring).  Returns the corrected (qx, qy, vx, vy) and whether it was reflected."""
    px = x0; py = y0
    ok = False
    hit = False
    tau = 0.0                # the fraction of the step at which the path (px, py) -> (qx, qy) starts
    for it in range(4):
        s, lam = _first_crossing(px, py, qx, qy, seg, tau)
        if s < 0:
            ok = True
            break
        hit = True
        ax = seg[s, 0]; ay = seg[s, 1]; nx = seg[s, 6]; ny = seg[s, 7]
        if seg[s, MOVES] != 0.0:
            # the crossing point in the segment's frame, placed on its line at the step's end
            oax, oay, otx, oty = _frame(seg, s, tau)
            d0 = oty * (px - oax) - otx * (py - oay)
            t0 = otx * (px - oax) + oty * (py - oay)
            tc = t0 + lam * (seg[s, 4] * (qx - ax) + seg[s, 5] * (qy - ay) - t0)
            side = 1.0 if d0 > 0.0 else -1.0
            cx = ax + tc * seg[s, 4] + side * dmin * nx
            cy = ay + tc * seg[s, 5] + side * dmin * ny
            tau = 1.0
        else:
            d0 = nx * (px - ax) + ny * (py - ay)
            side = 1.0 if d0 > 0.0 else -1.0
            # crossing point, nudged dmin back to the fluid side: start of the reflected path
            cx = px + lam * (qx - px); cy = py + lam * (qy - py)
            dc = nx * (cx - ax) + ny * (cy - ay)
            cx += (side * dmin - dc) * nx; cy += (side * dmin - dc) * ny
            tau += lam * (1.0 - tau)
        # specular reflection of the end point, at least dmin on the fluid side
        d1 = nx * (qx - ax) + ny * (qy - ay)
        dn = -d1
        if side * dn < dmin:
            dn = side * dmin
        qx += (dn - d1) * nx; qy += (dn - d1) * ny
        wx, wy = wall_velocity(cx, cy, seg, s)
        vn = (vx - wx) * nx + (vy - wy) * ny
        if vn * side < 0.0:
            vx -= 2.0 * vn * nx; vy -= 2.0 * vn * ny
        px = cx; py = cy
    if not ok:
        s, lam = _first_crossing(x0, y0, qx, qy, seg, 0.0)
        if s >= 0:
            # x_old carried by the segment (its coordinates in the segment's frame kept)
            oax, oay, otx, oty = _frame(seg, s, 0.0)
            d0 = oty * (x0 - oax) - otx * (y0 - oay)
            t0 = otx * (x0 - oax) + oty * (y0 - oay)
            nx = seg[s, 6]; ny = seg[s, 7]
            if seg[s, MOVES] != 0.0:
                qx = seg[s, 0] + t0 * seg[s, 4] + d0 * nx
                qy = seg[s, 1] + t0 * seg[s, 5] + d0 * ny
            else:
                qx = x0; qy = y0
            wx, wy = wall_velocity(qx - d0 * nx, qy - d0 * ny, seg, s)
            vn = (vx - wx) * nx + (vy - wy) * ny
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
