"""Weakly compressible SPH equations (METHOD.md §1; the paper's Eq. 5-11), one small function each.

All are numba functions inlined into the pair loop of :mod:`fsi.sph.rates`.  Notation: pair
i-j, x_ij = x_i - x_j, v_ij = v_i - v_j, grad_i W_ij = F x_ij (see :mod:`fsi.sph.kernel`),
V_j = m_j / rho_j, eta^2 = 0.001 h^2.

Beside the paper's scheme (Eq. 5-11), two terms the paper does not have, each off when its
coefficient is zero: the density diffusion of delta-SPH in the continuity equation
(:func:`density_diffusion_term`) and a laminar viscosity in the momentum equation
(:func:`laminar_viscosity_term`).
"""
from __future__ import annotations

import math

from numba import njit


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def powg(r, e):
    """r**e, by multiplications when e is 7 or 3 (the Tait gamma = 7 and its (gamma-1)/2),
    else by exp/log: the pow is the largest cost of the per-particle part of a step."""
    if e == 7.0:
        r2 = r * r
        return r2 * r2 * r2 * r
    if e == 3.0:
        return r * r * r
    return r ** e


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def tait_pressure(rho, rho0, b, gamma):
    """Tait equation of state (Eq. 11):  P = B ((rho/rho0)^gamma - 1),  B = rho0 c0^2 / gamma.

    Negative pressures (tension) are kept, as in the paper; B is passed precomputed."""
    return b * (powg(rho / rho0, gamma) - 1.0)


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def tait_density(p, rho0, b, gamma):
    """Tait law inverted:  rho = rho0 (1 + P/B)^(1/gamma)  (used for the hydrostatic start,
    P = rho0 g (H - y), and to honour a pressure overwritten by the coupling)."""
    return rho0 * (1.0 + p / b) ** (1.0 / gamma)


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def sound_speed(rho, rho0, c0, gamma):
    """Local sound speed of the Tait law:  c = sqrt(dP/drho) = c0 (rho/rho0)^((gamma-1)/2)."""
    return c0 * powg(rho / rho0, 0.5 * (gamma - 1.0))


@njit(inline="always", cache=True)
def eta_squared(h):
    """eta^2 = 0.001 h^2, the regularisation of mu_ij in Eq. 8 (the paper's value)."""
    return 0.001 * h * h


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def artificial_viscosity(vr, r2, cbar, rhobar_inv, h, eta2, alpha, beta):
    """Monaghan artificial viscosity (Eq. 7-9), only for approaching pairs (v_ij . x_ij < 0):

        Pi_ij = (-alpha cbar_ij mu_ij + beta mu_ij^2) / rhobar_ij,
        mu_ij = h v_ij . x_ij / (r_ij^2 + eta^2),   eta^2 = 0.001 h^2 (the paper's value),

    cbar and rhobar the pair means; zero for separating pairs."""
    mu = h * vr / (r2 + eta2)
    pi = (-alpha * cbar * mu + beta * mu * mu) * rhobar_inv
    return pi if vr < 0.0 else 0.0


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def artificial_viscosity_inv(vr, inv_r2eta2, cbar, rhobar_inv, h, alpha, beta):
    """Eq. 7-9 as :func:`artificial_viscosity`, given 1/(r^2 + eta^2) precomputed."""
    mu = h * vr * inv_r2eta2
    pi = (-alpha * cbar * mu + beta * mu * mu) * rhobar_inv
    return pi if vr < 0.0 else 0.0


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def momentum_term(m, pr_i, pr_j, pi_ij, f):
    """Pair factor of the momentum equation (Eq. 6, stress = -P I):

        dv_i/dt = -sum_j m_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i W_ij + g,

    returned as the scalar c with the pair's contribution c * x_ij (pr = P/rho^2)."""
    return -m * (pr_i + pr_j + pi_ij) * f


@njit(fastmath=True, error_model="numpy", cache=True)
def pair_acceleration(m, pr_i, pr_j, pi_ij, rhobar_inv, f, nu2, dx, dy, dvx, dvy):
    """The acceleration of particle i by particle j, every term the fluid feels: pressure and
    artificial viscosity (Eq. 6-9, :func:`momentum_term`) along x_ij and the laminar viscosity
    (:func:`laminar_viscosity_term`, nu2 = 2 nu; None: off) along v_ij.  The pair loop
    (fsi.sph.rates) and the moving walls' power (fsi.sph.wall_power) both call it.

    (A plain njit function, not inlined at the IR level, so that a ``nu2`` of None is pruned in
    this function's own compilation; LLVM inlines it into the callers' loops.)"""
    cm = momentum_term(m, pr_i, pr_j, pi_ij, f)
    if nu2 is None:
        return cm * dx, cm * dy
    lv = nu2 * laminar_viscosity_term(m, rhobar_inv, f)
    return cm * dx + lv * dvx, cm * dy + lv * dvy


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def continuity_term(m, vr, f):
    """Continuity (Eq. 5):  drho_i/dt = sum_j m_j v_ij . grad_i W_ij = sum_j m_j (v_ij . x_ij) F."""
    return m * vr * f


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def density_diffusion_term(vol_j, rho_i, rho_j, s_i, s_j, g_x, f):
    """Pair term of the density diffusion (delta-SPH) added to the continuity equation:

        drho_i/dt += delta h c0 sum_j V_j psi_ij . grad_i W_ij,
        psi_ij = 2 [(rho_i - rho_j) - (rho_i - rho_j)^H] x_ij / r_ij^2,

    so  psi_ij . grad_i W_ij = 2 [(rho_i - rho_j) - (rho_i - rho_j)^H] F  (grad_i W_ij = F x_ij:
    finite at r = 0, where the bracket of the self pair is zero, so no regularisation eta is
    needed).  Returned: V_j [(rho_i - rho_j) - (rho_i - rho_j)^H] F; the caller multiplies by
    2 delta h c0 and sums.  With F < 0 it moves density from the denser particle to the lighter
    one (a discrete delta h c0 lap(rho), Molteni & Colagrossi 2009).

    (rho_i - rho_j)^H is the hydrostatic part of the difference, which the term must leave
    alone (Fourtakas, Dominguez, Vacondio & Rogers 2019, Comput. Fluids 190, 346-361: the
    diffusion of the dynamic density rho^D = rho^T - rho^H, as DualSPHysics' DDT2).  Here it is
    the Tait law's hydrostatic difference by the trapezoidal rule, dP = rho g.dx, drho = dP/c^2:

        (rho_i - rho_j)^H = (s_i + s_j)/2 g . x_ij,   s = rho / c^2,

    given as s_i, s_j and g_x = g . x_ij / 2 (g = 0: the form of Molteni & Colagrossi 2009, CPC
    180, 861, which diffuses a fluid at rest wherever the kernel is cut: free surface, walls,
    the structure).  Fourtakas et al. write rho0 [(1 + rho0 g z_ij / B)^(1/gamma) - 1], exact
    to first order in rho0 |g| z / B only (s = rho0 / c0^2): in a 0.1 m tank at rest at
    c0 = 20 m/s (rho = 1.0024 rho0 at the floor, where s is 1.2 % below rho0 / c0^2) that
    leaves 0.81 kg/m^3/s on the bottom row, against 0.13 with the local s (the rest comes from
    the initial state, P = rho0 g (H - y), whose gradient is rho0 g rather than rho g).  The
    renormalised-gradient form of Antuono et al. (2010, CPC 181, 532; 2012, CPC 183, 2570) is
    not offered: it needs a second pass over the pairs and the gradients of the halo.

    Antisymmetric in i, j (with V_i V_j as weights): sum_i V_i D_i = 0, so the term conserves
    the fluid's mass sum_i V_i rho_i exactly.  vol_j is V_j for fluid sources and 0 for wall
    mirror images: no diffusive flux through a wall (a zero-flux condition; with
    ``fluid.wall_pressure = "mirror"`` an image carries its original's density at the mirrored
    depth, which is not hydrostatic)."""
    return vol_j * ((rho_i - rho_j) - (s_i + s_j) * g_x) * f


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def laminar_viscosity_term(m, rhobar_inv, f):
    """Pair factor of a laminar (physical) viscosity nu [m^2/s] in the momentum equation,
    Lo & Shao (2002, Appl. Ocean Res. 24, 275) / Morris, Fox & Zhu (1997, JCP 136, 214):

        dv_i/dt += sum_j m_j 4 nu / (rho_i + rho_j) x_ij . grad_i W_ij / r_ij^2 v_ij
                 = sum_j 2 nu m_j (2 / (rho_i + rho_j)) F v_ij

    (the usual eta^2 in the denominator is not needed: x_ij . grad_i W_ij / r^2 = F is finite,
    and v_ii = 0).  Returned: m_j (2/(rho_i + rho_j)) F; the caller multiplies by 2 nu and by
    v_ij.  Symmetric in i, j: momentum is conserved pair by pair.  Acts on every pair (also the
    wall images, whose tangential velocity is the original's: the walls stay free-slip)."""
    return m * rhobar_inv * f


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def hydrostatic_image_density(rho, g_dx, rho0, b, gamma):
    """Density of a wall mirror image that carries the hydrostatic pressure at its own place
    (``fluid.wall_pressure = "hydrostatic"``):

        P' = P + rho g . (x' - x),   rho' = Tait^-1(P'),

    x the original's position, x' the image's, g_dx = g . (x' - x): the image of a particle
    above a floor sits 2d deeper and carries that much more pressure, so the wall imposes
    dP/dn = rho g . n (the pressure condition of a wall under gravity) instead of dP/dn = 0,
    which an image of the same density imposes (the paper's mirror, METHOD.md §1).  With
    dP/dn = 0 a column at rest needs its bottom rows compressed by a few per cent to carry
    its weight (rows 1.031 / 0.947 / 1.027 of rho g (H - y) in a 0.05 m tank at 2.5 mm with
    alpha = 0.01), a layer that density diffusion then spreads and the column sinks into.
    The same correction is the hydrostatic term of ghost-particle walls (Marrone et al. 2011,
    CMAME 200, 1526; Adami, Hu & Adams 2012, JCP 231, 7057, Eq. 27)."""
    return tait_density(tait_pressure(rho, rho0, b, gamma) + rho * g_dx, rho0, b, gamma)


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def xsph_weight(m, rhobar_inv, w):
    """XSPH (Eq. 10, Monaghan 1989):  dx_i/dt = v_i + eps sum_j (m_j / rhobar_ij) (v_j - v_i) W_ij.

    The extracted paper text reads v_i - v_j; Monaghan's XSPH moves a particle towards its
    neighbours' mean velocity, v_j - v_i (METHOD.md).  Returns m_j W_ij / rhobar_ij; the caller
    multiplies by (v_j - v_i) and, at the end, by eps."""
    return m * rhobar_inv * w


def tait_b(rho0, c0, gamma):
    """B = rho0 c0^2 / gamma of the Tait law (Eq. 11): the only place it is written."""
    return rho0 * c0 * c0 / gamma


def tait_pressure_np(rho, rho0, c0, gamma):
    """Eq. 11 on numpy arrays."""
    return tait_b(rho0, c0, gamma) * ((rho / rho0) ** gamma - 1.0)


def tait_density_np(p, rho0, c0, gamma):
    """Inverse of Eq. 11 on numpy arrays."""
    return rho0 * (1.0 + p / tait_b(rho0, c0, gamma)) ** (1.0 / gamma)


__all__ = ["tait_pressure", "tait_density", "sound_speed", "artificial_viscosity", "momentum_term",
           "continuity_term", "density_diffusion_term", "laminar_viscosity_term",
           "hydrostatic_image_density", "xsph_weight", "tait_b", "tait_pressure_np",
           "tait_density_np", "eta_squared", "pair_acceleration", "math"]
