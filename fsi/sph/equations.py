"""Weakly compressible SPH equations (METHOD.md §1; the paper's Eq. 5-11), one small function each.

All are numba functions inlined into the pair loop of :mod:`fsi.sph.rates`.  Notation: pair
i-j, x_ij = x_i - x_j, v_ij = v_i - v_j, grad_i W_ij = F x_ij (see :mod:`fsi.sph.kernel`).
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


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def continuity_term(m, vr, f):
    """Continuity (Eq. 5):  drho_i/dt = sum_j m_j v_ij . grad_i W_ij = sum_j m_j (v_ij . x_ij) F."""
    return m * vr * f


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def xsph_weight(m, rhobar_inv, w):
    """XSPH (Eq. 10, Monaghan 1989):  dx_i/dt = v_i + eps sum_j (m_j / rhobar_ij) (v_j - v_i) W_ij.

    The extracted paper text reads v_i - v_j; Monaghan's XSPH moves a particle towards its
    neighbours' mean velocity, v_j - v_i (METHOD.md).  Returns m_j W_ij / rhobar_ij; the caller
    multiplies by (v_j - v_i) and, at the end, by eps."""
    return m * rhobar_inv * w


def hydrostatic_density(y, top, rho0, c0, gamma, g):
    """Initial density: Tait inverted at P = rho0 |g| (H - y), H the block's top (numpy)."""
    b = rho0 * c0 * c0 / gamma
    p = rho0 * g * (top - y)
    return rho0 * (1.0 + p / b) ** (1.0 / gamma), p


def tait_pressure_np(rho, rho0, c0, gamma):
    """Eq. 11 on numpy arrays."""
    return rho0 * c0 * c0 / gamma * ((rho / rho0) ** gamma - 1.0)


def tait_density_np(p, rho0, c0, gamma):
    """Inverse of Eq. 11 on numpy arrays."""
    return rho0 * (1.0 + p * gamma / (rho0 * c0 * c0)) ** (1.0 / gamma)


__all__ = ["tait_pressure", "tait_density", "sound_speed", "artificial_viscosity", "momentum_term",
           "continuity_term", "xsph_weight", "hydrostatic_density", "tait_pressure_np",
           "tait_density_np", "math"]
