"""The power of the moving walls on the fluid, a numba kernel over the owned particles near a
moving segment and the mirror images of the last rate evaluation (the images and the segment
table of :mod:`fsi.sph.walls`, the cell list of :mod:`fsi.sph.rates`); the pair force is
:func:`fsi.sph.equations.pair_acceleration`.  The fluid solver integrates it over the steps
into its ``wall_work``."""
from __future__ import annotations

import math

from numba import njit

from fsi.sph.equations import (artificial_viscosity, eta_squared, pair_acceleration, sound_speed,
                               tait_pressure)
from fsi.sph.kernel import alpha_d, f_of_q


@njit(fastmath=True, error_model="numpy", cache=True)
def wall_power(src, swx, swy, n, nb, order, start, cells, mseg, model, nu2):
    """Power (W per m of width) the moving walls deliver to the fluid at the last rate evaluation:

        P = sum_i sum_k F_ik . w_k,

    over the n owned sources i and the mirror images k (sources >= nb) of the moving walls
    within 2h of them, F_ik the force of image k on i (m times fsi.sph.equations.pair_acceleration,
    the pair force of the pair loop: pressure, artificial viscosity and, nu2 = 2 nu not None, the
    laminar viscosity, with the positions, velocities and densities of the evaluation) and w_k the wall's velocity where k was reflected (swx, swy).  Through
    the cell list of the evaluation (order, start; cells csx x csy from (x0, y0)).  For a
    translating wall P = F.w with F the wall's whole force on the fluid (the momentum the
    images give the fluid), so a tank translating with its water at rest in it does no work on
    it; for a rotating one each pair's force acts where its image was reflected.  The images'
    forces are central, not normal to the wall: over a segment their tangential parts cancel
    pairwise (particle i with the image of j, j with the image of i), and near a convex corner
    of a wall moving along its face the part that is left does work (the first 10 ms of the
    lifting gate, 4 mm: W = -0.036 J/m against a stored-energy change of -0.012 J/m).  mseg: the
    moving segments, to skip the particles farther than 2h from all of them.  The sources
    src = (x, y, vx, vy, rho), cells and the model's constants as :func:`fsi.sph.rates.pair_rows`
    takes them."""
    if mseg.shape[0] == 0 or n == 0:
        return 0.0
    sx, sy, svx, svy, srho = src
    x0, y0, csx, csy, ncx, ncy = cells
    h, m, rho0, b, c0, gamma, alpha, beta, _, _, _, _ = model
    R = 2.0 * h
    invh = 1.0 / h
    ad_h2 = alpha_d(h) * invh * invh
    eta2 = eta_squared(h)
    nyc = int(math.ceil(R / csy)); nxc = int(math.ceil(R / csx))
    P = 0.0
    for i in range(n):
        xi = sx[i]; yi = sy[i]
        near = False
        for s in range(mseg.shape[0]):
            rx = xi - mseg[s, 0]; ry = yi - mseg[s, 1]
            d = rx * mseg[s, 6] + ry * mseg[s, 7]
            t = rx * mseg[s, 4] + ry * mseg[s, 5]
            near = near | (abs(d) < R and t > -R and t < mseg[s, 8] + R)
        if not near:
            continue
        vxi = svx[i]; vyi = svy[i]; ri = srho[i]
        pri = tait_pressure(ri, rho0, b, gamma) / (ri * ri)
        ci = sound_speed(ri, rho0, c0, gamma)
        cx = int((xi - x0) / csx); cy = int((yi - y0) / csy)
        for row in range(max(cy - nyc, 0), min(cy + nyc, ncy - 1) + 1):
            k0 = start[row * ncx + max(cx - nxc, 0)]
            k1 = start[row * ncx + min(cx + nxc, ncx - 1) + 1]
            for kk in range(k0, k1):
                j = order[kk]
                if j < nb or (swx[j] == 0.0 and swy[j] == 0.0):
                    continue
                dx = xi - sx[j]; dy = yi - sy[j]
                r2 = dx * dx + dy * dy
                if r2 >= R * R:
                    continue
                rj = srho[j]
                prj = tait_pressure(rj, rho0, b, gamma) / (rj * rj)
                cj = sound_speed(rj, rho0, c0, gamma)
                f = f_of_q(math.sqrt(r2) * invh, ad_h2)
                dvx = vxi - svx[j]; dvy = vyi - svy[j]
                vr = dvx * dx + dvy * dy
                rb_inv = 2.0 / (ri + rj)
                pi = artificial_viscosity(vr, r2, 0.5 * (ci + cj), rb_inv, h, eta2, alpha, beta)
                p_x, p_y = pair_acceleration(m, pri, prj, pi, rb_inv, f, nu2, dx, dy, dvx, dvy)
                P += m * (p_x * swx[j] + p_y * swy[j])
    return P
