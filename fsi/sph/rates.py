"""The SPH pair loop: density rate (Eq. 5 and the density diffusion of delta-SPH), acceleration
(Eq. 6-9 and the laminar viscosity) and XSPH (Eq. 10); the terms are in :mod:`fsi.sph.equations`.

Each step the *sources* (owned particles, halo copies from neighbouring ranks and the wall
mirror particles) are counting-sorted by cell into flat float64 arrays; derived per-particle
quantities P/rho^2, c and V = m/rho are computed once there.  The loop is a *gather*: every owned
particle sums over its neighbours (no write conflicts, so numba ``prange`` threads need no
reduction and the result does not depend on the number of threads).  For each of the cell
rows within the support, the candidate particles form one contiguous index range, clipped to
the x-extent of the support disc in that row; the inner loop is branch-free (selects) so that
LLVM vectorises it.  The self pair contributes exactly zero (x_ii = 0, v_ii = 0).

Also here: the verlet scheme's density pass (the same packing), the densities of the wall
mirror images, and the sources in cell order with their neighbour counts (diagnostics).  The
SPH gradient over the same cell list is :mod:`fsi.sph.gradient`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from fsi.sph.equations import (artificial_viscosity_inv, continuity_term, density_diffusion_term,
                               eta_squared, hydrostatic_image_density, pair_acceleration, sound_speed,
                               tait_pressure, xsph_weight)
from fsi.sph.kernel import alpha_d, f_of_q_inv, w_of_q
from fsi.sph.integrate import final_kick_one
from fsi.sph.parallel import fetch_add

PAD = 16         # vector width x unroll of the pair loop (8 doubles x 2 on AVX-512)


@njit(fastmath=True, error_model="numpy", cache=True)
def _row_sums(buf, j0, j1, xi, yi, vxi, vyi, rhoi, pri, ci, si, invh, ad, ad_h2, h, eta2, alpha,
              beta, m, kdiff, gdx, gdy, nu2):
    """Sums of Eq. 5-10, the density diffusion and the laminar viscosity over the contiguous
    source range [j0, j1) for one particle (a separate function so that LLVM sees a plain
    reduction loop and vectorises it).  kdiff = 2 delta h c0, (gdx, gdy) = g/2 for the
    diffusion's hydrostatic part (0 for the Molteni-Colagrossi form), nu2 = 2 nu; svol = V_j of
    fluid sources, 0 of mirror images; ss = rho/c^2 (the rows of buf: x, y, vx, vy, rho, P/rho^2,
    c, V, rho/c^2; one argument rather than nine: each array argument costs the call).  A term
    that is off is passed as None:
    numba compiles a loop without it (the paper's Eq. 5-10 alone run the same loop as before
    the terms existed), since the extra loads and sums cost registers even when multiplied by 0."""
    a_x = 0.0; a_y = 0.0; d_r = 0.0; s_x = 0.0; s_y = 0.0
    # views starting at j0: the loop index is then provably >= 0, so numba emits no
    # negative-index wraparound and LLVM sees unit-stride loads
    px = buf[0, j0:j1]; py = buf[1, j0:j1]; pvx = buf[2, j0:j1]; pvy = buf[3, j0:j1]
    prho = buf[4, j0:j1]; ppr = buf[5, j0:j1]; pc = buf[6, j0:j1]; pvol = buf[7, j0:j1]
    ps = buf[8, j0:j1]
    for j in range(j1 - j0):
        dx = xi - px[j]
        dy = yi - py[j]
        r2 = dx * dx + dy * dy
        q = math.sqrt(r2) * invh
        dvx = vxi - pvx[j]
        dvy = vyi - pvy[j]
        vr = dvx * dx + dvy * dy
        # one division for the three reciprocals 1/max(q,1), 1/(r^2+eta^2), 2/(rho_i+rho_j)
        qm = max(q, 1.0)
        d_mu = r2 + eta2
        rsum = rhoi + prho[j]
        inv = 1.0 / (qm * d_mu * rsum)
        inv_qm = inv * d_mu * rsum
        inv_dmu = inv * qm * rsum
        rb_inv = 2.0 * inv * qm * d_mu
        t = 2.0 - q
        f = f_of_q_inv(q, t, inv_qm, ad_h2)
        wq = w_of_q(q, ad)
        pi = artificial_viscosity_inv(vr, inv_dmu, 0.5 * (ci + pc[j]), rb_inv, h, alpha, beta)
        p_x, p_y = pair_acceleration(m, pri, ppr[j], pi, rb_inv, f, nu2, dx, dy, dvx, dvy)
        a_x += p_x
        a_y += p_y
        if kdiff is None:
            d_r += continuity_term(m, vr, f)
        else:
            d_r += continuity_term(m, vr, f) + kdiff * density_diffusion_term(
                pvol[j], rhoi, prho[j], si, ps[j], gdx * dx + gdy * dy, f)
        wx = xsph_weight(m, rb_inv, wq)
        s_x -= wx * dvx
        s_y -= wx * dvy
    return a_x, a_y, d_r, s_x, s_y


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def _sources(r, j, nb, m, rho0, b, c0, gamma, kdiff):
    """The derived quantities of a source of density r packed beside it: P/rho^2 (Eq. 11) and c
    (0 with b None: the density pass needs neither), V = m/rho of a fluid source (j < nb; 0 of
    a mirror image) and rho/c^2 (the diffusion's hydrostatic slope), both 0 with kdiff None."""
    c = sound_speed(r, rho0, c0, gamma)
    pr = 0.0
    if b is not None:
        pr = tait_pressure(r, rho0, b, gamma) / (r * r)
    if kdiff is None:
        return pr, c, 0.0, 0.0
    return pr, c, (m / r if j < nb else 0.0), r / (c * c)


@njit(fastmath=True, error_model="numpy", cache=True)
def _band_capacity(start, ncx, ncy, nr):
    """Sources in the largest band of 2 nr + 1 cell rows, plus PAD: a row buffer's length."""
    maxband = 0
    for cy in range(ncy):
        r0 = max(cy - nr, 0)
        r1 = min(cy + nr, ncy - 1)
        maxband = max(maxband, start[(r1 + 1) * ncx] - start[r0 * ncx])
    return maxband + PAD


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def _owns_any(order, start, row0, ncx, nreal):
    """Whether cell row row0 / ncx holds an owned particle."""
    for k in range(start[row0], start[row0 + ncx]):
        if order[k] < nreal:
            return True
    return False


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def _pack_band(bt, col, cy, nr, ncx, ncy, sx, sy, svx, svy, srho, order, start, nb, m, rho0, b, c0,
               gamma, kdiff, far):
    """Copy the sources of cell rows cy - nr .. cy + nr into the thread's buffer bt *column by
    column* (rows of bt: x, y, vx, vy, rho, P/rho^2, c, V, rho/c^2; :func:`_sources`), so that
    the sources of any run of columns are one contiguous range; col[ix] is where column ix
    starts (col[ncx] the end).  PAD far-away dummies (zero terms) follow the last source."""
    bx = bt[0]; by = bt[1]; bvx = bt[2]; bvy = bt[3]
    brho = bt[4]; bpr = bt[5]; bc = bt[6]; bvol = bt[7]; bs = bt[8]
    r0 = max(cy - nr, 0)
    r1 = min(cy + nr, ncy - 1)
    L = 0
    for ix in range(ncx):
        col[ix] = L
        for r in range(r0, r1 + 1):
            c = r * ncx + ix
            for k in range(start[c], start[c + 1]):
                j = order[k]
                bx[L] = sx[j]; by[L] = sy[j]; bvx[L] = svx[j]; bvy[L] = svy[j]
                rj = srho[j]
                brho[L] = rj
                bpr[L], bc[L], bvol[L], bs[L] = _sources(rj, j, nb, m, rho0, b, c0, gamma, kdiff)
                L += 1
    col[ncx] = L
    for j in range(L, L + PAD):
        bx[j] = far; by[j] = far; bvx[j] = 0.0; bvy[j] = 0.0
        brho[j] = 1.0; bpr[j] = 0.0; bc[j] = 0.0; bvol[j] = 0.0; bs[j] = 0.0


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def _band_range(col, ix, nc, ncx):
    """The buffer range [lo, hi) of the columns within nc of column ix, hi rounded up to a
    multiple of PAD past lo (the extra sources lie beyond the support, or are dummies)."""
    lo = col[max(ix - nc, 0)]
    hi = col[min(ix + nc, ncx - 1) + 1]
    return lo, lo + ((hi - lo + PAD - 1) // PAD) * PAD


@njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def pair_rows(src, order, start, nreal, nb, cells, model, kdiff, nu2, kick, dt, vh, rhoh, out, nthreads, ctr):
    """The pair loop: rates of the owned particles (Eq. 5-10, density diffusion, laminar
    viscosity: :func:`_row_sums`; kdiff, nu2 None when off) and the final kick.  Sources
    src = (x, y, vx, vy, rho): [0, nb) fluid (owned, halo), [nb, ...) wall mirror images;
    cells: the cell list's grid (:class:`fsi.sph.neighbours.Cells`); model: the model's constants
    (:class:`fsi.sph.constants.Constants`); out = (v, a, rho, drho, p, xs, p_last, rho_last),
    the state the kick writes.

    Cells are csx = h wide and csy = 2h high.  For each cell row (one thread per row) the
    sources of the rows around it are copied once into packed buffers *column by column*, so
    that the sources of the 5 columns around any cell of the row (all that lie within 2h of it)
    are one contiguous range.  Every owned particle of the cell sums over that range, extended
    to a multiple of PAD with the next sources of the buffer (two or more columns away, so
    beyond the support: exact zeros) or far-away dummies: one long, remainder-free vectorised
    loop (_row_sums) per particle.  The sources of cell c are order[start[c]:start[c+1]]
    (a stable counting sort), and the source index of an owned particle is its owned
    index (owned sources first, nreal of them).  P/rho^2, c and V are computed while the row
    buffers are packed.  Rows are taken dynamically by the threads (:mod:`fsi.sph.parallel`);
    each thread packs into its own buffers.

    With ``kick`` = 1 the new rates go straight into the leap-frog's final kick
    (integrate.final_kick_one: v, a, rho, drho, p, xs, p_last, rho_last from vh, rhoh), with 2
    into the verlet scheme's (the same with rhoh None: rho^{n+1} already in rho, the density
    rate of this pass unused: pass kdiff None); with 0 a = rates + g, drho and xs (the XSPH
    sum) are stored (the evaluation at rest of the initial state)."""
    sx, sy, svx, svy, srho = src
    x0, y0, csx, csy, ncx, ncy = cells
    h, m, rho0, b, c0, gamma, alpha, beta, gdx, gdy, gx, gy = model
    v, a, rho, drho, p, xs, p_last, rho_last = out
    invh = 1.0 / h
    ad = alpha_d(h)
    ad_h2 = ad * invh * invh
    eta2 = eta_squared(h)
    nc = int(math.ceil(2.0 * h / csx - 1e-12))      # columns each side (2 for csx = h)
    nr = int(math.ceil(2.0 * h / csy - 1e-12))      # rows each side (1 for csy = 2h)
    far = 1.0e6 * (1.0 + abs(x0) + abs(y0) + ncx * csx + ncy * csy)
    cap = _band_capacity(start, ncx, ncy, nr)
    # per-thread buffers, allocated here: numba would hoist an allocation of loop-invariant
    # size out of the prange body and so share it between the threads
    buf = np.empty((nthreads, 9, cap))
    cols = np.empty((nthreads, ncx + 1), np.int64)
    for t in prange(nthreads):
        bt = buf[t]
        col = cols[t]
        while True:
            cy = fetch_add(ctr, 0, 1)
            if cy >= ncy:
                break
            row0 = cy * ncx
            if not _owns_any(order, start, row0, ncx, nreal):
                continue
            _pack_band(bt, col, cy, nr, ncx, ncy, sx, sy, svx, svy, srho, order, start, nb, m, rho0, b,
                       c0, gamma, kdiff, far)
            for ix in range(ncx):
                c = row0 + ix
                lo, hi = _band_range(col, ix, nc, ncx)
                for k in range(start[c], start[c + 1]):
                    i = order[k]
                    if i >= nreal:
                        continue
                    ri = srho[i]
                    pri, ci, _, si = _sources(ri, i, nb, m, rho0, b, c0, gamma, kdiff)
                    a_x, a_y, d_r, s_x, s_y = _row_sums(bt, lo, hi, sx[i], sy[i], svx[i], svy[i], ri,
                                                        pri, ci, si, invh, ad, ad_h2, h, eta2,
                                                        alpha, beta, m, kdiff, gdx, gdy, nu2)
                    if kick == 1:
                        final_kick_one(i, vh, rhoh, a_x, a_y, d_r, s_x, s_y, gx, gy, dt, rho0, b,
                                       gamma, v, a, rho, drho, p, xs, p_last, rho_last)
                    elif kick == 2:
                        final_kick_one(i, vh, None, a_x, a_y, d_r, s_x, s_y, gx, gy, dt, rho0, b,
                                       gamma, v, a, rho, drho, p, xs, p_last, rho_last)
                    else:
                        a[i, 0] = a_x + gx; a[i, 1] = a_y + gy; drho[i] = d_r
                        xs[i, 0] = s_x; xs[i, 1] = s_y


@njit(fastmath=True, error_model="numpy", cache=True)
def _density_row(buf, j0, j1, xi, yi, vxi, vyi, rhoi, si, invh, ad_h2, m, kdiff, gdx, gdy):
    """The density rate alone (Eq. 5 and the density diffusion) over the source range [j0, j1)
    of one particle (the rows of :func:`_pack_band`): pass 1 of the verlet scheme."""
    d_r = 0.0
    px = buf[0, j0:j1]; py = buf[1, j0:j1]; pvx = buf[2, j0:j1]; pvy = buf[3, j0:j1]
    prho = buf[4, j0:j1]; pvol = buf[7, j0:j1]; ps = buf[8, j0:j1]
    for j in range(j1 - j0):
        dx = xi - px[j]
        dy = yi - py[j]
        q = math.sqrt(dx * dx + dy * dy) * invh
        vr = (vxi - pvx[j]) * dx + (vyi - pvy[j]) * dy
        f = f_of_q_inv(q, 2.0 - q, 1.0 / max(q, 1.0), ad_h2)
        if kdiff is None:
            d_r += continuity_term(m, vr, f)
        else:
            d_r += continuity_term(m, vr, f) + kdiff * density_diffusion_term(
                pvol[j], rhoi, prho[j], si, ps[j], gdx * dx + gdy * dy, f)
    return d_r


@njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def density_rows(src, order, start, nreal, nb, cells, model, kdiff, dt, rho, drho, nthreads, ctr):
    """Pass 1 of the verlet scheme (fsi.sph.integrate): drho[i] = the density rate of owned
    particle i (Eq. 5 + density diffusion, :func:`_density_row`) from the sources as they are
    (x^{n+1}, v^{1/2}, rho^n) and rho[i] = srho[i] + dt drho[i].  The arguments, the row
    packing and band ranges of :func:`pair_rows`, without the pressure (b None)."""
    sx, sy, svx, svy, srho = src
    x0, y0, csx, csy, ncx, ncy = cells
    h, m, rho0, _, c0, gamma, _, _, gdx, gdy, _, _ = model
    invh = 1.0 / h
    ad_h2 = alpha_d(h) * invh * invh
    nc = int(math.ceil(2.0 * h / csx - 1e-12))
    nr = int(math.ceil(2.0 * h / csy - 1e-12))
    far = 1.0e6 * (1.0 + abs(x0) + abs(y0) + ncx * csx + ncy * csy)
    cap = _band_capacity(start, ncx, ncy, nr)
    buf = np.empty((nthreads, 9, cap))
    cols = np.empty((nthreads, ncx + 1), np.int64)
    for t in prange(nthreads):
        bt = buf[t]
        col = cols[t]
        while True:
            cy = fetch_add(ctr, 0, 1)
            if cy >= ncy:
                break
            row0 = cy * ncx
            if not _owns_any(order, start, row0, ncx, nreal):
                continue
            _pack_band(bt, col, cy, nr, ncx, ncy, sx, sy, svx, svy, srho, order, start, nb, m, rho0, None,
                       c0, gamma, kdiff, far)
            for ix in range(ncx):
                c = row0 + ix
                lo, hi = _band_range(col, ix, nc, ncx)
                for k in range(start[c], start[c + 1]):
                    i = order[k]
                    if i >= nreal:
                        continue
                    ri = srho[i]
                    _, _, _, si = _sources(ri, i, nb, m, rho0, None, c0, gamma, kdiff)
                    d_r = _density_row(bt, lo, hi, sx[i], sy[i], svx[i], svy[i], ri, si, invh, ad_h2,
                                       m, kdiff, gdx, gdy)
                    drho[i] = d_r
                    rho[i] = ri + dt * d_r


@njit(fastmath=True, error_model="numpy", cache=True)
def image_densities(srho, nb, nimg, hydrostatic, sx, sy, model):
    """The densities of the wall mirror images from their originals' (the images follow the nb
    base sources in base order, :func:`fsi.sph.pipeline.place`): the original's density
    (a mirror image) or, with ``hydrostatic``, :func:`hydrostatic_images`'s."""
    if hydrostatic:
        hydrostatic_images(sx, sy, srho, nb, nimg, model)
        return
    o = nb
    for i in range(nb):
        ri = srho[i]
        for _ in range(nimg[i]):
            srho[o] = ri
            o += 1


@njit(fastmath=True, error_model="numpy", cache=True)
def hydrostatic_images(sx, sy, srho, nb, nimg, model):
    """Give every wall mirror image the hydrostatic density at its place
    (:func:`fsi.sph.equations.hydrostatic_image_density`).  The images follow the nb base
    sources, those of base source i (nimg[i] of them) together and in base order
    (:func:`fsi.sph.pipeline.place`), which gives each image its original.  model: the model's
    constants (:class:`fsi.sph.constants.Constants`)."""
    rho0, b, gamma, gx, gy = model.rho0, model.b, model.gamma, model.gx, model.gy
    o = nb
    for i in range(nb):
        xi = sx[i]; yi = sy[i]; ri = srho[i]
        for _ in range(nimg[i]):
            srho[o] = hydrostatic_image_density(ri, gx * (sx[o] - xi) + gy * (sy[o] - yi), rho0, b,
                                                gamma)
            o += 1


@njit(fastmath=True, error_model="numpy", cache=True)
def sorted_sources(src, order, nreal, nb, model):
    """The sources in cell order :
    x, y, vx, vy, rho, P/rho^2, c, orig (owned index, -1 halo, -2 mirror) and pos (source ->
    sorted position); for :func:`count_neighbours`."""
    sx, sy, svx, svy, srho = src
    rho0, b, c0, gamma = model.rho0, model.b, model.c0, model.gamma
    n = order.shape[0]
    ox = np.empty(n); oy = np.empty(n); ovx = np.empty(n); ovy = np.empty(n)
    orho = np.empty(n); opr = np.empty(n); oc = np.empty(n)
    orig = np.empty(n, np.int64); pos = np.empty(n, np.int64)
    for k in range(n):
        j = order[k]
        ox[k] = sx[j]; oy[k] = sy[j]; ovx[k] = svx[j]; ovy[k] = svy[j]; orho[k] = srho[j]
        opr[k], oc[k], _, _ = _sources(srho[j], j, nb, 0.0, rho0, b, c0, gamma, None)
        orig[k] = j if j < nreal else (-1 if j < nb else -2)
        pos[j] = k
    return ox, oy, ovx, ovy, orho, opr, oc, orig, pos


@njit(parallel=True, error_model="numpy", cache=True)
def count_neighbours(sx, sy, sorig, start, x0, y0, csx, csy, ncx, ncy, h):
    """Number of sources within 2h of each owned particle, self included (diagnostics)."""
    R2 = 4.0 * h * h
    ny_ = int(math.ceil(2.0 * h / csy)); nx_ = int(math.ceil(2.0 * h / csx))
    n = sx.shape[0]
    out = np.zeros(n, np.int64)
    for k in prange(n):
        if sorig[k] < 0:
            continue
        xi = sx[k]; yi = sy[k]
        cx = int((xi - x0) / csx); cy = int((yi - y0) / csy)
        cnt = 0
        for row in range(max(cy - ny_, 0), min(cy + ny_, ncy - 1) + 1):
            j0 = start[row * ncx + max(cx - nx_, 0)]
            j1 = start[row * ncx + min(cx + nx_, ncx - 1) + 1]
            for j in range(j0, j1):
                if (xi - sx[j]) ** 2 + (yi - sy[j]) ** 2 < R2:
                    cnt += 1
        out[k] = cnt
    return out
