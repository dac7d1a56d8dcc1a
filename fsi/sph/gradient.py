"""The renormalised SPH gradient (Eq. 22) at a few owned particles, a numba kernel that reads
the sources and the cell list of the last rate evaluation (:mod:`fsi.sph.rates`); the
coupling's Taylor correction of relocated particles uses it through
:class:`fsi.sph.queries.FluidQueries`."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from fsi.sph.equations import tait_pressure
from fsi.sph.kernel import alpha_d, f_of_q


@njit(fastmath=True, error_model="numpy", cache=True)
def sph_gradient(idx, want_p, src, order, start, nb, cells, model):
    """Renormalised SPH gradient at the sources idx (owned particles: source i is owned
    particle i) of f = P = Tait(rho) (want_p) or f = rho (Eq. 22), over the fluid sources only
    (owned and halo, j < nb; mirror images excluded), through the cell list (order, start) of
    the last evaluation, neighbours in cell order:
        grad f_i = L_i sum_j V_j (f_j - f_i) grad_i W_ij,
        L_i = [sum_j V_j (x_j - x_i) (x) grad_i W_ij]^-1
    (falls back to the plain sum when the matrix is singular, e.g. a particle with fewer than
    two neighbours).  Serial: it serves the few particles in the contact layer, and reads the
    unsorted sources by index (no O(N) pass).  src, cells and the model's constants as
    :func:`fsi.sph.rates.pair_rows` takes them."""
    sx, sy, _, _, srho = src
    x0, y0, csx, csy, ncx, ncy = cells
    h, m, rho0, b, _, gamma, _, _, _, _, _, _ = model
    invh = 1.0 / h
    ad_h2 = alpha_d(h) * invh * invh
    ny_ = int(math.ceil(2.0 * h / csy)); nx_ = int(math.ceil(2.0 * h / csx))
    out = np.zeros((idx.shape[0], 2))
    for a in range(idx.shape[0]):
        i = idx[a]
        xi = sx[i]; yi = sy[i]
        fi = tait_pressure(srho[i], rho0, b, gamma) if want_p else srho[i]
        cx = int((xi - x0) / csx); cy = int((yi - y0) / csy)
        gx = 0.0; gy = 0.0
        l00 = 0.0; l01 = 0.0; l10 = 0.0; l11 = 0.0
        for row in range(max(cy - ny_, 0), min(cy + ny_, ncy - 1) + 1):
            k0 = start[row * ncx + max(cx - nx_, 0)]
            k1 = start[row * ncx + min(cx + nx_, ncx - 1) + 1]
            for kk in range(k0, k1):
                j = order[kk]
                if j >= nb:
                    continue
                dx = xi - sx[j]; dy = yi - sy[j]
                f = f_of_q(math.sqrt(dx * dx + dy * dy) * invh, ad_h2)
                vol = m / srho[j]
                fj = tait_pressure(srho[j], rho0, b, gamma) if want_p else srho[j]
                c = vol * (fj - fi) * f
                gx += c * dx; gy += c * dy
                # sum V_j (x_j - x_i) (x) grad_i W_ij, with x_j - x_i = -(dx, dy)
                l00 -= vol * dx * f * dx; l01 -= vol * dx * f * dy
                l10 -= vol * dy * f * dx; l11 -= vol * dy * f * dy
        det = l00 * l11 - l01 * l10
        if abs(det) > 1e-6 * (l00 * l00 + l11 * l11 + 1e-300):
            # raw = B^T g with B_kl = l_kl, so g = B^-T raw
            out[a, 0] = (l11 * gx - l10 * gy) / det
            out[a, 1] = (-l01 * gx + l00 * gy) / det
        else:
            out[a, 0] = gx; out[a, 1] = gy
    return out
