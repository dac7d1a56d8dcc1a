"""Time integration of (x, v, rho) and the CFL time step.  Two schemes, ``fluid.integrator``:

"leapfrog": kick-drift-kick with one evaluation of the rates per step (METHOD.md §1):

    v^{1/2}   = v^n + dt/2 a^n,            rho^{1/2} = rho^n + dt/2 (drho/dt)^n          (kick)
    x^{n+1}   = x^n + dt (v^{1/2} + eps X^n)                                             (drift)
    v*, rho*  = v^{1/2} + dt/2 a^n, rho^{1/2} + dt/2 (drho/dt)^n                          (predict)
    a^{n+1}, (drho/dt)^{n+1}, X^{n+1}  from  (x^{n+1}, v*, rho*)                          (rates)
    v^{n+1}   = v^{1/2} + dt/2 a^{n+1},    rho^{n+1} = rho^{1/2} + dt/2 (drho/dt)^{n+1}   (kick)
    P^{n+1}   = Tait(rho^{n+1})

X is the XSPH sum of Eq. 10 (without eps).  The velocity-dependent terms (viscosity, XSPH) are
evaluated with the predicted v* (the usual "modified velocity Verlet"); the XSPH displacement of
a drift uses the sum of the previous evaluation (lagged by one step; it is a 5 % smoothing of the
velocity).  Second order.  For the positions under a force that depends on x alone it is the
symplectic velocity Verlet; but rho is kicked like v, and for the acoustic pair (rho, v)
(drho/dt = L v, dv/dt = A rho, L A = -omega^2) the step is Heun's method: the amplification of a
mode is 1 + i theta - theta^2/2, |.|^2 = 1 + theta^4/4, theta = omega dt, so undamped acoustic
noise grows at any step (a 0.05 m box with density noise, no dissipation: energy x1.44 over 500
steps at Courant c0 dt/h = 0.23, x10 over 2000; NaN within 2000 steps at 0.46).  Some
dissipation must damp it: the paper's alpha = 1, or the density diffusion of delta-SPH.

"verlet": Stormer-Verlet with rho a *position* (advanced by the half-step velocity, like x) and v
the momentum, two passes over the pairs per step (the density rate, then the acceleration):

    v^{1/2}   = v^n + dt/2 a^n                                                            (kick)
    x^{n+1}   = x^n + dt (v^{1/2} + eps X^n)                                             (drift)
    rho^{n+1} = rho^n + dt (drho/dt)(x^{n+1}, v^{1/2}, rho^n)                  (pass 1: drift of rho)
    a^{n+1}, X^{n+1}  from  (x^{n+1}, v^{1/2}, rho^{n+1})                     (pass 2: rates)
    v^{n+1}   = v^{1/2} + dt/2 a^{n+1},    P^{n+1} = Tait(rho^{n+1})                     (kick)

For the acoustic pair this is the Stormer-Verlet map (rho, v) -> (rho + dt L v^{1/2}, ...):
its amplification has modulus 1 for theta <= 2 (no growth, no damping), where the leap-frog
grows at any theta (scripts/acoustic_amplification.py prints both, and the symplectic
predictor-corrector of DualSPHysics, which is the explicit midpoint rule on (rho, v): the
leap-frog's 1 + theta^4/4).  The density diffusion is evaluated at rho^n (explicit Euler on it,
stable under the diffusion limit below), the viscosities and XSPH at v^{1/2}.  The state after a
step is (x, v, a, rho, P) at t^{n+1} (drho/dt is pass 1's, at n + 1/2), as for the leap-frog, so
the coupling can overwrite it the same way.

Both: all state (x, v, a, rho, P) is at the same time level after a step, so the coupling can
overwrite it; the next step starts from the overwritten values.

Time step (``stable_dt``), the usual WCSPH limits (Monaghan 1992; Morris et al. 1997):
    acoustic     dt_c = cfl h / (c0 + max |v|)
    viscous      dt_v = 0.125 h^2 / (nu_art + nu),  nu_art = alpha c0 h / 8 (2D equivalent
                 viscosity of Eq. 7-9), nu the laminar viscosity: h / (alpha c0) without nu,
                 never tighter than dt_c for alpha <= 1
    diffusion    dt_d = 0.125 h^2 / (delta h c0) = 0.125 h / (delta c0), the explicit limit
                 of the density diffusion (a diffusivity delta h c0); looser than dt_c for
                 delta < 0.6
    body force   dt_f = 0.25 sqrt(h / max |a|),  a including gravity
    dt = min(dt_c, dt_v, dt_d, dt_f).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from fsi.sph.equations import tait_density, tait_pressure


# The per-particle updates are memory-bound: serial loops beat numba's parallel regions here
# (a region's thread wake-up costs more than the loop at these particle counts).
@njit(fastmath=True, error_model="numpy", cache=True)
def honour_overwrites(p, p_last, rho, rho_last, rho0, b, gamma):
    """Where p was overwritten (by the coupling) but rho was not, set rho = Tait^-1(p)."""
    for i in range(p.shape[0]):
        if p[i] != p_last[i] and rho[i] == rho_last[i]:
            rho[i] = tait_density(p[i], rho0, b, gamma)


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def honour_overwrite_one(i, p, p_last, rho, rho_last, rho0, b, gamma):
    if p[i] != p_last[i] and rho[i] == rho_last[i]:
        rho[i] = tait_density(p[i], rho0, b, gamma)


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def kick_drift_one(i, x, v, a, rho, drho, xs, eps, dt, vh, rhoh):
    """Kick and drift of particle i (module docstring); returns its old position."""
    hdt = 0.5 * dt
    x0 = x[i, 0]; y0 = x[i, 1]
    vh[i, 0] = v[i, 0] + hdt * a[i, 0]
    vh[i, 1] = v[i, 1] + hdt * a[i, 1]
    rhoh[i] = rho[i] + hdt * drho[i]
    x[i, 0] += dt * (vh[i, 0] + eps * xs[i, 0])
    x[i, 1] += dt * (vh[i, 1] + eps * xs[i, 1])
    return x0, y0


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def predict_one(i, vh, rhoh, a, drho, dt):
    """The predicted state of particle i (module docstring): returns (v*_x, v*_y, rho*)."""
    hdt = 0.5 * dt
    return vh[i, 0] + hdt * a[i, 0], vh[i, 1] + hdt * a[i, 1], rhoh[i] + hdt * drho[i]


@njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def final_kick_one(i, vh, rhoh, a_x, a_y, d_r, s_x, s_y, gx, gy, dt, rho0, b, gamma,
                   v, a, rho, drho, p, xs, p_last, rho_last):
    """The final kick of particle i, given its new rates (a_x, a_y without gravity):
    v^{n+1} = v^{1/2} + dt/2 a^{n+1} and P^{n+1} = Tait(rho^{n+1}).  The leap-frog's
    rho^{n+1} = rho^{1/2} + dt/2 d_r; with rhoh None (the verlet scheme) rho^{n+1} is already
    in rho[i] (pass 1) and d_r is not used."""
    hdt = 0.5 * dt
    xs[i, 0] = s_x; xs[i, 1] = s_y
    a[i, 0] = a_x + gx
    a[i, 1] = a_y + gy
    v[i, 0] = vh[i, 0] + hdt * a[i, 0]
    v[i, 1] = vh[i, 1] + hdt * a[i, 1]
    if rhoh is not None:
        drho[i] = d_r
        rho[i] = rhoh[i] + hdt * d_r
    p[i] = tait_pressure(rho[i], rho0, b, gamma)
    p_last[i] = p[i]
    rho_last[i] = rho[i]


INTEGRATORS = ("leapfrog", "verlet")      # fluid.integrator (the case's run.cfl default: fsi.case)
# the Courant number of stable_dt above which a step is warned of (in the run, and a given run.dt
# at the start): the leap-frog's Monaghan bound; the verlet's largest that held on every case of
# cases/ at 4 mm (scripts/courant_sweep.py; README, Numerical methods)
WARN_CFL = {"leapfrog": 0.5, "verlet": 0.6}


def stable_dt_parts(h, c0, alpha, vmax, amax, cfl, nu=0.0, delta=0.0):
    """The limits of the module docstring; returns dict(acoustic, viscous, diffusion, body_force)."""
    parts = {"acoustic": cfl * h / (c0 + vmax)}
    nu_all = alpha * c0 * h / 8.0 + nu
    parts["viscous"] = 0.125 * h * h / nu_all if nu_all > 0 else math.inf
    parts["diffusion"] = 0.125 * h / (delta * c0) if delta > 0 else math.inf
    parts["body_force"] = 0.25 * math.sqrt(h / amax) if amax > 0 else math.inf
    return parts


def max_norm(v: np.ndarray) -> float:
    """Largest row norm of an (n, 2) array (0 for none)."""
    if v.shape[0] == 0:
        return 0.0
    return float(np.sqrt(np.max(v[:, 0] ** 2 + v[:, 1] ** 2)))
