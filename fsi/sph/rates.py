"""The SPH pair loop: density rate (Eq. 5), acceleration (Eq. 6-9) and XSPH (Eq. 10).

Each step the *sources* (owned particles, halo copies from neighbouring ranks and the wall
mirror particles) are counting-sorted by cell into flat float64 arrays; derived per-particle
quantities P/rho^2 and c are computed once there.  The loop is a *gather*: every owned
particle sums over its neighbours (no write conflicts, so numba ``prange`` threads need no
reduction and the result does not depend on the number of threads).  For each of the cell
rows within the support, the candidate particles form one contiguous index range, clipped to
the x-extent of the support disc in that row; the inner loop is branch-free (selects) so that
LLVM vectorises it.  The self pair contributes exactly zero (x_ii = 0, v_ii = 0).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from fsi.sph.equations import (artificial_viscosity, artificial_viscosity_inv, continuity_term, momentum_term,
                               sound_speed, tait_pressure, xsph_weight)
from fsi.sph.kernel import f_of_q, f_of_q_inv, w_of_q
from fsi.sph.neighbours import cell_of


@njit(parallel=True, error_model="numpy", cache=True)
def build_sources(bx, by, bvx, bvy, brho, nreal, mx, my, mvx, mvy, mrho,
                  x0, y0, cs, ncx, ncy, rho0, b, c0, gamma):
    """Counting-sort the base particles (owned first, nreal of them, then halo copies) and the
    mirror particles by cell.  Returns the sorted arrays (x, y, vx, vy, rho, P/rho^2, c, orig)
    and cell_start, and pos (base index -> sorted position); orig[k] is the owned index, -1 for a
    halo particle, -2 for a mirror particle."""
    nb = bx.shape[0]
    nm = mx.shape[0]
    n = nb + nm
    ncells = ncx * ncy
    cell = np.empty(n, np.int64)
    for i in prange(n):
        if i < nb:
            cell[i] = cell_of(bx[i], by[i], x0, y0, cs, ncx, ncy)
        else:
            cell[i] = cell_of(mx[i - nb], my[i - nb], x0, y0, cs, ncx, ncy)
    start = np.zeros(ncells + 1, np.int64)
    for i in range(n):
        start[cell[i] + 1] += 1
    for c in range(ncells):
        start[c + 1] += start[c]
    pos = np.empty(n, np.int64)
    fill = start[:-1].copy()
    for i in range(n):
        c = cell[i]
        pos[i] = fill[c]
        fill[c] += 1
    sx = np.empty(n); sy = np.empty(n); svx = np.empty(n); svy = np.empty(n)
    srho = np.empty(n); spr = np.empty(n); sc = np.empty(n)
    sorig = np.empty(n, np.int64)
    for i in prange(n):
        k = pos[i]
        if i < nb:
            sx[k] = bx[i]; sy[k] = by[i]; svx[k] = bvx[i]; svy[k] = bvy[i]; r = brho[i]
            sorig[k] = i if i < nreal else -1
        else:
            j = i - nb
            sx[k] = mx[j]; sy[k] = my[j]; svx[k] = mvx[j]; svy[k] = mvy[j]; r = mrho[j]
            sorig[k] = -2
        srho[k] = r
        spr[k] = tait_pressure(r, rho0, b, gamma) / (r * r)
        sc[k] = sound_speed(r, rho0, c0, gamma)
    return sx, sy, svx, svy, srho, spr, sc, sorig, start, pos


@njit(fastmath=True, error_model="numpy", cache=True)
def _row_sums(sx, sy, svx, svy, srho, spr, sc, j0, j1, xi, yi, vxi, vyi, rhoi, pri, ci,
              invh, ad, ad_h2, h, eta2, alpha, beta, m):
    """Sums of Eq. 5, 6-9 and 10 over the contiguous source range [j0, j1) for one particle
    (a separate function so that LLVM sees a plain reduction loop and vectorises it)."""
    a_x = 0.0; a_y = 0.0; d_r = 0.0; s_x = 0.0; s_y = 0.0
    # views starting at j0: the loop index is then provably >= 0, so numba emits no
    # negative-index wraparound and LLVM sees unit-stride loads
    px = sx[j0:j1]; py = sy[j0:j1]; pvx = svx[j0:j1]; pvy = svy[j0:j1]
    prho = srho[j0:j1]; ppr = spr[j0:j1]; pc = sc[j0:j1]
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
        cm = momentum_term(m, pri, ppr[j], pi, f)
        a_x += cm * dx
        a_y += cm * dy
        d_r += continuity_term(m, vr, f)
        wx = xsph_weight(m, rb_inv, wq)
        s_x -= wx * dvx
        s_y -= wx * dvy
    return a_x, a_y, d_r, s_x, s_y


@njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def compute_rates(sx, sy, svx, svy, srho, spr, sc, sorig, start, x0, y0, cs, ncx, ncy,
                  h, m, alpha, beta, ax, ay, drho, xsx, xsy):
    """Rates of the owned particles (sorig >= 0), written at their owned index:
    ax, ay = dv/dt without gravity (Eq. 6-9), drho = drho/dt (Eq. 5), xsx, xsy = the XSPH sum
    sum_j m_j/rhobar (v_j - v_i) W_ij (Eq. 10, not yet multiplied by eps)."""
    R = 2.0 * h
    R2 = R * R
    invh = 1.0 / h
    ad = 15.0 / (7.0 * math.pi * h * h)
    ad_h2 = ad * invh * invh
    eta2 = 0.001 * h * h
    nrow = int(math.ceil(R / cs))
    n = sx.shape[0]
    for k in prange(n):
        i = sorig[k]
        if i < 0:
            continue
        xi = sx[k]; yi = sy[k]; vxi = svx[k]; vyi = svy[k]
        rhoi = srho[k]; pri = spr[k]; ci = sc[k]
        cy = int((yi - y0) / cs)
        a_x = 0.0; a_y = 0.0; d_r = 0.0; s_x = 0.0; s_y = 0.0
        for row in range(max(cy - nrow, 0), min(cy + nrow, ncy - 1) + 1):
            ylo = y0 + row * cs
            gap = max(max(ylo - yi, yi - ylo - cs), 0.0)
            if gap >= R:
                continue
            reach = math.sqrt(R2 - gap * gap)
            c0 = max(int((xi - reach - x0) / cs), 0)
            c1 = min(int((xi + reach - x0) / cs), ncx - 1)
            j0 = start[row * ncx + c0]
            j1 = start[row * ncx + c1 + 1]
            b_x, b_y, b_r, t_x, t_y = _row_sums(sx, sy, svx, svy, srho, spr, sc, j0, j1, xi, yi,
                                                vxi, vyi, rhoi, pri, ci, invh, ad, ad_h2, h,
                                                eta2, alpha, beta, m)
            a_x += b_x; a_y += b_y; d_r += b_r; s_x += t_x; s_y += t_y
        ax[i] = a_x; ay[i] = a_y; drho[i] = d_r; xsx[i] = s_x; xsy[i] = s_y


@njit(parallel=True, error_model="numpy", cache=True)
def count_neighbours(sx, sy, sorig, start, x0, y0, cs, ncx, ncy, h):
    """Number of sources within 2h of each owned particle, self included (diagnostics)."""
    R2 = 4.0 * h * h
    nrow = int(math.ceil(2.0 * h / cs))
    n = sx.shape[0]
    out = np.zeros(n, np.int64)
    for k in prange(n):
        if sorig[k] < 0:
            continue
        xi = sx[k]; yi = sy[k]
        cx = int((xi - x0) / cs); cy = int((yi - y0) / cs)
        cnt = 0
        for row in range(max(cy - nrow, 0), min(cy + nrow, ncy - 1) + 1):
            j0 = start[row * ncx + max(cx - nrow, 0)]
            j1 = start[row * ncx + min(cx + nrow, ncx - 1) + 1]
            for j in range(j0, j1):
                if (xi - sx[j]) ** 2 + (yi - sy[j]) ** 2 < R2:
                    cnt += 1
        out[k] = cnt
    return out


@njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def sph_gradient(ks, field, sx, sy, srho, sorig, start, x0, y0, cs, ncx, ncy, h, m):
    """Renormalised SPH gradient at sorted positions ks (Eq. 22), over fluid sources only
    (sorig >= -1):  grad f_i = L_i sum_j V_j (f_j - f_i) grad_i W_ij,
    L_i = [sum_j V_j (x_j - x_i) (x) grad_i W_ij]^-1 (falls back to the plain sum when the
    matrix is singular, e.g. a particle with fewer than two neighbours)."""
    R = 2.0 * h
    invh = 1.0 / h
    ad = 15.0 / (7.0 * math.pi * h * h)
    ad_h2 = ad * invh * invh
    nrow = int(math.ceil(R / cs))
    out = np.zeros((ks.shape[0], 2))
    for a in prange(ks.shape[0]):
        k = ks[a]
        xi = sx[k]; yi = sy[k]; fi = field[k]
        cx = int((xi - x0) / cs); cy = int((yi - y0) / cs)
        gx = 0.0; gy = 0.0
        l00 = 0.0; l01 = 0.0; l10 = 0.0; l11 = 0.0
        for row in range(max(cy - nrow, 0), min(cy + nrow, ncy - 1) + 1):
            j0 = start[row * ncx + max(cx - nrow, 0)]
            j1 = start[row * ncx + min(cx + nrow, ncx - 1) + 1]
            for j in range(j0, j1):
                if sorig[j] < -1:
                    continue
                dx = xi - sx[j]; dy = yi - sy[j]
                f = f_of_q(math.sqrt(dx * dx + dy * dy) * invh, ad_h2)
                vol = m / srho[j]
                c = vol * (field[j] - fi) * f
                gx += c * dx; gy += c * dy
                # sum V_j (x_j - x_i) (x) grad_i W_ij, with x_j - x_i = -(dx, dy)
                l00 -= vol * dx * f * dx; l01 -= vol * dx * f * dy
                l10 -= vol * dy * f * dx; l11 -= vol * dy * f * dy
        det = l00 * l11 - l01 * l10
        if abs(det) > 1e-6 * (l00 * l00 + l11 * l11 + 1e-300):
            # solve (L^-1)^T g = raw:  grad f_k = sum_l B_lk^-1 raw_l  with B_lk = l_lk
            out[a, 0] = (l11 * gx - l10 * gy) / det
            out[a, 1] = (-l01 * gx + l00 * gy) / det
        else:
            out[a, 0] = gx; out[a, 1] = gy
    return out


@njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def shepard(px, py, sx, sy, srho, sval, sorig, start, x0, y0, cs, ncx, ncy, h, m):
    """Shepard sums at points over the *owned* sources: returns (sum V_j f_j W, sum V_j W),
    V_j = m/rho_j, so the interpolant is their ratio (summed over ranks first)."""
    R = 2.0 * h
    invh = 1.0 / h
    ad = 15.0 / (7.0 * math.pi * h * h)
    nrow = int(math.ceil(R / cs))
    num = np.zeros(px.shape[0]); den = np.zeros(px.shape[0])
    for a in prange(px.shape[0]):
        cx = int((px[a] - x0) / cs); cy = int((py[a] - y0) / cs)
        if cx < -nrow or cy < -nrow or cx > ncx + nrow or cy > ncy + nrow:
            continue
        s1 = 0.0; s0 = 0.0
        for row in range(max(cy - nrow, 0), min(cy + nrow, ncy - 1) + 1):
            j0 = start[row * ncx + min(max(cx - nrow, 0), ncx - 1)]
            j1 = start[row * ncx + max(min(cx + nrow, ncx - 1), 0) + 1]
            for j in range(j0, j1):
                if sorig[j] < 0:
                    continue
                dx = px[a] - sx[j]; dy = py[a] - sy[j]
                wv = w_of_q(math.sqrt(dx * dx + dy * dy) * invh, ad) * m / srho[j]
                s1 += wv * sval[j]; s0 += wv
        num[a] = s1; den[a] = s0
    return num, den
