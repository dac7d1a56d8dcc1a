"""Hyperelastic materials in plane strain, total Lagrangian (UFL expressions).

Everything is written in the reference configuration with the 2x2 in-plane
deformation gradient F = I + Grad u.  Plane strain means F33 = 1 and F13 = F23
= F31 = F32 = 0, so C33 = 1, E33 = 0 and J = det F (2x2): the in-plane
components of the 3D laws below are exact with the 3D Lame constants

    lambda = E nu / ((1 + nu)(1 - 2 nu)),   mu = E / (2 (1 + nu)).

Each law gives the first Piola-Kirchhoff stress P(F) (nominal stress, force per
reference area) that enters the weak form  R(u; w) = int_Omega0 P(F) : Grad w dX
(METHOD.md Sec. 2), and its strain energy density psi(F) with P = dpsi/dF.

References: K.-J. Bathe, *Finite Element Procedures* (1996/2014), Sec. 6.2 and
6.6 (total Lagrangian formulation, St Venant-Kirchhoff as "large displacement /
small strain"); G. A. Holzapfel, *Nonlinear Solid Mechanics* (2000), Sec. 6.5
(compressible neo-Hookean, Eq. 6.148 with the ln J volumetric term) and 6.6.
"""
from __future__ import annotations

import ufl

MATERIALS = ("linear", "saint_venant_kirchhoff", "neo_hookean")


def lame(E: float, nu: float) -> tuple[float, float]:
    """3D Lame constants (lambda, mu); used unchanged in plane strain."""
    return E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), E / (2.0 * (1.0 + nu))


def linear_P(F, lmbda, mu):
    """Linear elasticity (small strain):  eps = sym(F - I),
    sigma = lambda tr(eps) I + 2 mu eps, and P = sigma (no distinction of
    configurations).  Bathe Sec. 4.2.  Not objective: only for small rotations."""
    d = F.ufl_shape[0]
    eps = ufl.sym(F - ufl.Identity(d))
    return lmbda * ufl.tr(eps) * ufl.Identity(d) + 2.0 * mu * eps


def linear_psi(F, lmbda, mu):
    """psi = lambda/2 (tr eps)^2 + mu eps:eps."""
    d = F.ufl_shape[0]
    eps = ufl.sym(F - ufl.Identity(d))
    return 0.5 * lmbda * ufl.tr(eps) ** 2 + mu * ufl.inner(eps, eps)


def saint_venant_kirchhoff_P(F, lmbda, mu):
    """St Venant-Kirchhoff (Bathe Sec. 6.6.1):
        E = (F^T F - I)/2                 Green-Lagrange strain
        S = lambda tr(E) I + 2 mu E       second Piola-Kirchhoff stress
        P = F S                           first Piola-Kirchhoff stress
    Linear isotropic law in (E, S): exact for large rotations, small strains;
    unstable in strong compression (not a concern for bending gates)."""
    d = F.ufl_shape[0]
    I = ufl.Identity(d)
    E = 0.5 * (F.T * F - I)
    S = lmbda * ufl.tr(E) * I + 2.0 * mu * E
    return F * S


def saint_venant_kirchhoff_psi(F, lmbda, mu):
    """psi = lambda/2 (tr E)^2 + mu E:E."""
    d = F.ufl_shape[0]
    E = 0.5 * (F.T * F - ufl.Identity(d))
    return 0.5 * lmbda * ufl.tr(E) ** 2 + mu * ufl.inner(E, E)


def neo_hookean_P(F, lmbda, mu):
    """Compressible neo-Hookean (Holzapfel Eq. 6.148; Bonet & Wood Sec. 6.4.3):
        psi = mu/2 (I_C - 3) - mu ln J + lambda/2 (ln J)^2,   I_C = tr C, J = det F
        P   = mu (F - F^-T) + lambda ln(J) F^-T
    In plane strain I_C = tr C_2x2 + 1 and J = det F_2x2, so the 2x2 formula is
    exact.  Reduces to linear elasticity with (lambda, mu) for small strains."""
    FinvT = ufl.inv(F).T
    J = ufl.det(F)
    return mu * (F - FinvT) + lmbda * ufl.ln(J) * FinvT


def neo_hookean_psi(F, lmbda, mu):
    """psi = mu/2 (tr C + 1 - 3) - mu ln J + lambda/2 (ln J)^2 (plane strain)."""
    J = ufl.det(F)
    IC = ufl.tr(F.T * F) + 1.0
    return 0.5 * mu * (IC - 3.0) - mu * ufl.ln(J) + 0.5 * lmbda * ufl.ln(J) ** 2


_P = {"linear": linear_P, "saint_venant_kirchhoff": saint_venant_kirchhoff_P,
      "neo_hookean": neo_hookean_P}
_PSI = {"linear": linear_psi, "saint_venant_kirchhoff": saint_venant_kirchhoff_psi,
        "neo_hookean": neo_hookean_psi}


def first_piola(name: str, F, lmbda, mu):
    """P(F) of the named material (one of :data:`MATERIALS`)."""
    return _P[name](F, lmbda, mu)


def strain_energy(name: str, F, lmbda, mu):
    """psi(F) of the named material."""
    return _PSI[name](F, lmbda, mu)


def damping_P(name: str, F, Gv, lmbda, mu):
    """First Piola stress of the stiffness-proportional part of Rayleigh damping, per unit b1
    (paper Eq. 13, C = b0 M + b1 K, written as a rate-dependent stress so that it stays
    objective at large rotations):

        E_dot = sym(F^T Grad v)                   rate of the Green-Lagrange strain
        S_d   = lambda tr(E_dot) I + 2 mu E_dot   (the reference elastic tangent on E_dot)
        P_d   = F S_d

    At F = I this is exactly the force K0 v of the linear stiffness at u = 0, so the modal
    damping fit (dynamics.rayleigh_coefficients) holds for small motions; a rigid rotation
    (E_dot = 0) is not damped at any angle.  The constant matrix b1 K0 v instead resists
    rotated bending like stretching: measured on the Antoci gate under a suddenly applied
    1.1 kPa load (tip 37 mm), zeta = 0.5 % with K0 gave a creeping, overdamped response with
    no overshoot at all, where b0 M alone (zeta = 2 %) oscillates as it should.  The same
    viscous stress as Abaqus' stiffness-proportional material damping (beta_R D^el : strain
    rate; Abaqus Analysis User's Guide, "Material damping") and Kelvin-Voigt viscoelasticity
    in the total Lagrangian form (Holzapfel 2000, Sec. 6.9).  For the "linear" material,
    which is only for small rotations anyway, F = I: S_d = sigma(sym Grad v), i.e. K0 v."""
    d = F.ufl_shape[0]
    I = ufl.Identity(d)
    if name == "linear":
        Ed = ufl.sym(Gv)
        return lmbda * ufl.tr(Ed) * I + 2.0 * mu * Ed
    Ed = ufl.sym(F.T * Gv)
    return F * (lmbda * ufl.tr(Ed) * I + 2.0 * mu * Ed)
