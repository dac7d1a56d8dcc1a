"""Tests of the fluid model beyond the paper's Eq. 5-11 (fsi/sph/equations.py): the density
diffusion of delta-SPH, the laminar viscosity, the hydrostatic wall images, and the default
model (``fluid.scheme = "delta_sph"``) on a tank at rest and a dam break.

Each term is checked against an analytical value or an exact property, each with a tolerance
stated from the measured error.  All runs use one numba thread (the result does not depend on
the thread count).  Convergence studies are in ``python -m fsi.report``, not here.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fsi.case import Wall
from fsi.sph.equations import tait_pressure_np
from fsi.sph.solver import FluidSolver
from support.dam_break import DAM_A, dam_break_front, dam_break_misses
from support.factories import fluid_config, tank

G = 9.81
RHO0 = 1000.0


def fluid(dx, blocks, c0=20.0, scheme="delta_sph", **over):
    """A FluidConfig with the model of ``scheme`` (fsi.case.FLUID_SCHEMES), keys overridden."""
    return fluid_config(dx, blocks, c0, scheme, density=RHO0, **over)


def rates_at(F):
    """Accelerations and density rates of the solver's current x, v, rho (no time step)."""
    a, d, xs = np.empty_like(F.a), np.empty_like(F.drho), np.empty_like(F.xs)
    F._evaluate(a, d, xs)
    return a, d


def interior(F, L, margin):
    return np.all(np.abs(F.x - L / 2) < L / 2 - margin, axis=1)


# ---------------------------------------------------------------- the terms, one at a time
def test_density_diffusion_is_delta_h_c0_laplacian():
    """No gravity, fluid at rest, rho = rho0 + cos(k x) on a 60 x 60 lattice (wavelength 20 dx):
    the continuity term is zero and the diffusion must be delta h c0 lap(rho) =
    -delta h c0 k^2 (rho - rho0) (Molteni & Colagrossi 2009) at particles 3h inside the
    block.  Measured: 0.50 % largest relative error (the kernel's k h = 0.41); tolerance 2 %."""
    dx, L = 0.001, 0.06
    F = FluidSolver(fluid(dx, [((0.0, 0.0), (L, L))], alpha=0.0, laminar_viscosity=0.0), [], (0.0, 0.0),
                    None, threads=1)
    k = 2 * math.pi / (20 * dx)
    F.rho[:] = RHO0 + np.cos(k * F.x[:, 0])
    F.v[:] = 0.0
    _, d = rates_at(F)
    exact = -F.delta * F.h * F.c0 * k * k * (F.rho - RHO0)
    inner = interior(F, L, 3 * F.h)
    err = np.abs(d[inner] - exact[inner]).max() / np.abs(exact[inner]).max()
    assert err < 0.02, err


def test_density_diffusion_conserves_mass():
    """The term moves density between fluid particles only: sum_i V_i D_i = 0 (V_i = m/rho_i),
    i.e. the fluid's mass sum_i V_i rho_i is unchanged, to round-off, also next to walls
    (whose images take no part in it) and with the hydrostatic part.  Fluid at rest with a
    random density (+-1 kg/m^3) in a tank under gravity, so the rates are the term alone.
    Measured: |sum V D| / sum |V D| = 0 (or ~1e-18); tolerance 1e-12."""
    dx = 0.0025
    F = FluidSolver(fluid(dx, [((0.0, 0.0), (0.05, 0.05))]), tank(0.05, 0.1), (0.0, -G), None, threads=1)
    F.rho[:] += np.random.default_rng(1).uniform(-1.0, 1.0, F.rho.shape)
    F.v[:] = 0.0
    _, d = rates_at(F)
    vd = F.mass / F.rho * d
    assert np.abs(vd).sum() > 0.0
    assert abs(vd.sum()) <= 1e-12 * np.abs(vd).sum(), (vd.sum(), np.abs(vd).sum())


def test_fourtakas_form_leaves_the_hydrostatic_state_alone():
    """A 0.1 m column at rest in its hydrostatic initial state: the Molteni-Colagrossi form
    diffuses the hydrostatic density gradient where the kernel is cut (measured: up to 57
    kg/m^3/s at the free surface); the hydrostatic form of Fourtakas et al. (2019) must not
    (measured: at most 0.13, at the floor, from the initial state's rho0 g in place of
    rho g; 0.81 with the first-order rho0/c0^2 of Fourtakas et al.'s own expression).
    Tolerance: 1 % of the Molteni-Colagrossi figure."""
    dx = 0.0025
    out = {}
    for form in ("fourtakas", "molteni"):
        F = FluidSolver(fluid(dx, [((0.0, 0.0), (0.1, 0.1))], diffusion_form=form), tank(0.1, 0.2), (0.0, -G), None,
                        threads=1)
        _, d = rates_at(F)
        out[form] = np.abs(d).max()
    assert out["molteni"] > 10.0, out
    assert out["fourtakas"] < 0.01 * out["molteni"], out


def test_laminar_viscosity_is_nu_laplacian_of_v():
    """No gravity, uniform density, a shear wave v_x = U sin(k y) (wavelength 20 dx), no
    artificial viscosity: the acceleration must be nu lap(v) = -nu k^2 v_x (Lo & Shao 2002)
    at particles 3h inside the block, and zero across.  Measured: 0.41 % largest relative
    error; tolerance 2 %."""
    dx, L, nu = 0.001, 0.06, 1e-3
    F = FluidSolver(fluid(dx, [((0.0, 0.0), (L, L))], alpha=0.0, delta=0.0, laminar_viscosity=nu), [],
                    (0.0, 0.0), None, threads=1)
    k = 2 * math.pi / (20 * dx)
    F.rho[:] = RHO0
    F.v[:, 0] = 0.1 * np.sin(k * F.x[:, 1])
    F.v[:, 1] = 0.0
    a, _ = rates_at(F)
    exact = -nu * k * k * F.v[:, 0]
    inner = interior(F, L, 3 * F.h)
    assert np.abs(a[inner, 0] - exact[inner]).max() < 0.02 * np.abs(exact[inner]).max()
    assert np.abs(a[inner, 1]).max() < 1e-9 * np.abs(exact[inner]).max()


def test_hydrostatic_wall_images_carry_the_hydrostatic_pressure():
    """With fluid.wall_pressure = "hydrostatic" the floor's image of a particle at height y
    sits at -y and carries P + rho g 2y (fsi.sph.equations.hydrostatic_image_density), so a
    column in its initial (hydrostatic) state starts in balance at the floor: the bottom
    row's vertical acceleration, which with same-density images is of order g (the images
    impose dP/dn = 0), must be small.  Measured at 2.5 mm, c0 = 20 m/s, 0.05 m column,
    away from the side walls: bottom row |a_y| at most 0.063 m/s^2 with hydrostatic images
    (as in the rows above) against 5.4 with same-density images; tolerance 0.3 m/s^2."""
    dx = 0.0025
    acc = {}
    for wp in ("hydrostatic", "mirror"):
        F = FluidSolver(fluid(dx, [((0.0, 0.0), (0.05, 0.05))], wall_pressure=wp), tank(0.05, 0.1), (0.0, -G),
                        None, threads=1)
        a, _ = rates_at(F)
        bottom = (F.x[:, 1] < dx) & (F.x[:, 0] > 2 * F.h) & (F.x[:, 0] < 0.05 - 2 * F.h)
        acc[wp] = np.abs(a[bottom, 1]).max()
    assert acc["mirror"] > 2.0, acc
    assert acc["hydrostatic"] < 0.3, acc


def _noisy_box(L, dx, **over):
    """A box of fluid at rest, no gravity, density noise of 0.05 kg/m^3 per particle, rates
    evaluated; and its acoustic energy (kinetic + Tait internal, fsi.energy)."""
    from fsi.energy import tait_specific_energy
    F = FluidSolver(fluid(dx, [((0.0, 0.0), (L, L))], **over), tank(L, L), (0.0, 0.0), None, threads=1)
    F.rho[:] += np.random.default_rng(0).normal(0.0, 0.05, F.rho.shape)
    F.p[:] = tait_pressure_np(F.rho, RHO0, F.c0, F.gamma)
    F._mark()
    F._evaluate(F.a, F.drho, F.xs)

    def energy():
        return F.mass * (0.5 * np.sum(F.v ** 2) + np.sum(tait_specific_energy(F.rho, RHO0, F.c0, F.gamma)))
    return F, energy


def test_density_diffusion_damps_acoustic_noise():
    """A 0.05 m box of fluid at rest, no gravity, density noise of 0.05 kg/m^3 per particle,
    500 steps of the leap-frog at Courant 0.23 (its step on the gate cases): the acoustic energy
    (kinetic + Tait internal) must fall.  The one-evaluation leap-frog is Heun's method for the
    (rho, v) pair (fsi.sph.integrate), which amplifies undamped acoustics (measured without any
    dissipation: E/E0 = 1.44); the default model's density diffusion removes it.  Measured E/E0: 0.0031
    with the default model, 0.71 with its alpha = 0.01 alone (delta = 0), 0.046 with the
    paper's alpha = 1.  Tolerance: below 0.01 (3x), and above 0.3 without the diffusion."""
    out = {}
    for delta in (0.1, 0.0):
        F, energy = _noisy_box(0.05, 0.0025, delta=delta, integrator="leapfrog")
        e0 = energy()
        dt = 0.23 * F.h / F.c0
        for _ in range(500):
            F.step(dt)
        out[delta] = energy() / e0
    assert out[0.1] < 0.01, out
    assert out[0.0] > 0.3, out


def test_verlet_keeps_undamped_acoustic_energy():
    """The noisy box of test_density_diffusion_damps_acoustic_noise with no dissipation at all
    (alpha = beta = delta = nu = 0), fluid.integrator = "verlet", 5000 steps at Courant
    c0 dt/h = 0.46 (the paper's step on the gate cases): Stormer-Verlet with rho advanced by
    the half-step velocity is symplectic for the acoustic pair (fsi.sph.integrate;
    scripts/acoustic_amplification.py: |G| = 1 up to omega dt = 2), so the energy must not
    grow or decay; it oscillates about a level O(theta^2) below the initial one, the
    difference between the energy and the scheme's conserved (shadow) energy at the
    grid-scale modes of the noise.  The leap-frog at this step: x2.9 in 50 steps.
    Measured E/E0 (the same box and step outside the test): 0.9871 ... 0.9907 sampled every 500
    steps over 5000, no trend; 0.983 ... 0.992 every 5 steps over the first 50 (XSPH off); at
    Courant 0.23 the level is 0.997.  Planted bug (verlet's sources carry the kicked rho* =
    rho^n + dt drho^n, as the leap-frog's): NaN before step 100.
    Tolerances: every sample within 2.5 % of E0 (the O(theta^2) level, 1.7 % at worst), the
    drift between the two means below 0.2 %."""
    F, energy = _noisy_box(0.05, 0.0025, alpha=0.0, beta=0.0, delta=0.0, laminar_viscosity=0.0,
                           integrator="verlet")
    e0 = energy()
    dt = 0.46 * F.h / F.c0
    samples = []
    for k in range(5000):
        F.step(dt)
        if k % 25 == 24:
            samples.append(energy() / e0)
    s = np.array(samples)
    first, last = s[:40].mean(), s[-40:].mean()
    assert np.all(np.abs(s - 1.0) < 0.025), (s.min(), s.max())
    assert abs(last / first - 1.0) < 0.002, (first, last)


def test_wall_power_is_the_work_rate_of_the_pair_forces():
    """energy.csv's wall_work integrates fsi.sph.wall_power, which must be the rate of work of the
    forces the pair loop applies through a moving wall's images: for a wall translating at w,
    sum_i m (a_i - a_i^0) . w, a^0 the accelerations of the same state with no wall.  A floor
    moving at w = (0.1, -0.2) m/s under a 30 x 12 block of the default model with a random
    velocity (0.1 m/s) and density (1 kg/m^3) and nu = 1e-3 m^2/s, so that the laminar
    viscosity carries a share of the images' force (every term of the pair force: pressure,
    artificial and laminar viscosity, fsi.sph.equations.pair_acceleration).  Tolerance 1e-10
    relative (round-off: both sums are over the same pair terms, in different orders); it
    passes.  The planted bug (wall_power without the laminar term, as before) was not run in
    this session; the laminar share of the images' force here is not measured either."""
    from fsi.motion import RigidMotion, Table
    w = np.array([0.1, -0.2])
    motion = RigidMotion(translation=Table(np.array([0.0, 10.0]), np.array([[0.0, 0.0], 10.0 * w])))
    dx = 0.0025
    cfg = fluid(dx, [((0.0, 0.0), (30 * dx, 12 * dx))], laminar_viscosity=1e-3)
    floor = Wall([(-0.05, 0.0), (0.15, 0.0)], motion=motion)
    F = FluidSolver(cfg, [floor], (0.0, 0.0), None, threads=1)
    F0 = FluidSolver(cfg, [], (0.0, 0.0), None, threads=1)
    rng = np.random.default_rng(3)
    v = rng.normal(0.0, 0.1, F.v.shape)
    rho = F.rho + rng.uniform(-1.0, 1.0, F.rho.shape)
    for S in (F, F0):
        S.x[:] = F.x; S.v[:] = v; S.rho[:] = rho
    a, a0 = np.empty_like(F.a), np.empty_like(F.a)
    F._evaluate(a, np.empty_like(F.drho), np.empty_like(F.xs))
    F0._evaluate(a0, np.empty_like(F.drho), np.empty_like(F.xs))
    expected = F.mass * float(np.sum((a - a0) @ w))
    power = F._power()
    assert abs(expected) > 1e-3, expected
    assert abs(power - expected) < 1e-10 * abs(expected), (power, expected)


# ---------------------------------------------------------------- the default model in use
@pytest.mark.slow
def test_default_model_keeps_a_tank_at_rest():
    """A 0.05 m column at rest in a tank (2.5 mm, c0 = 20 m/s), the default fluid model,
    0.3 s (9230 steps): it must stay at rest and hydrostatic.  Measured: fastest particle
    4.1e-4 m/s (3.4e-2 with same-density wall images, where the column sinks into the floor;
    sqrt(g H) = 0.70 m/s), each of the bottom three rows' mean pressure within 1.0 % of
    rho g (H - y) (0.991 / 0.991 / 0.990), the free surface within 1.3e-4 dx of its start.
    Tolerances: speed 2e-3 m/s (5x), rows within 2.5 %, surface within 1e-3 dx."""
    dx, W, H = 0.0025, 0.05, 0.05
    F = FluidSolver(fluid(dx, [((0.0, 0.0), (W, H))]), tank(W, 2 * H), (0.0, -G), None, threads=1)
    top0 = F.x[:, 1].max()
    dt = F.stable_dt(0.2)
    for _ in range(int(0.3 / dt)):
        F.step(dt)
    speed = np.hypot(F.v[:, 0], F.v[:, 1]).max()
    assert speed < 2e-3, speed
    for row in range(3):
        y = (row + 0.5) * dx
        sel = np.abs(F.x[:, 1] - y) < 0.3 * dx
        ratio = tait_pressure_np(F.rho[sel], RHO0, F.c0, F.gamma).mean() / (RHO0 * G * (H - y))
        assert sel.sum() == round(W / dx) and abs(ratio - 1.0) < 0.025, (row, sel.sum(), ratio)
    assert abs(F.x[:, 1].max() - top0) < 1e-3 * dx, (F.x[:, 1].max() - top0) / dx


@pytest.mark.slow
def test_default_model_dam_break_surge_front():
    """The dam break of tests/integration/test_sph.py (column a = 0.1 m wide, 2a high, dx = a/40, c0 = 20
    m/s) with the default model: the surge front Z = z/a against T = t sqrt(2g/a) at every
    experimental point with 0 < T <= 3 of Martin & Moyce (1952, two column sizes) and
    Koshizuka & Oka (1996) (validation/dam_break), each compared with the band the three
    experiments span at that T.  The nearly inviscid, free-slip model runs ahead of the
    experiments (whose gate release delays the start and whose floor is not free-slip), and the
    front has converged: measured mean +14.7 % ahead of the single data sets at a/40, +14.0 % at
    a/20; at most 14.1 % above the band's upper edge, nowhere below its lower edge.
    Tolerance: 0.92 x the band's lower edge <= Z_sim <= 1.20 x its upper edge."""
    T, Z = dam_break_front(fluid(DAM_A / 40, [((0.0, 0.0), (DAM_A, 2 * DAM_A))]))
    bad = dam_break_misses(T, Z, 0.92, 1.20)
    assert not bad, "surge front outside the tolerance:\n" + "\n".join(bad)
