"""Coupling (fsi/coupling) against stand-ins of the structure and the fluid
(tests/support/fakes.py): geometry, Eq. 15 limits, momentum, penetration, active set,
Newton, nest vs condensed, friction, Taylor correction, 2 ranks."""
from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from mpi4py import MPI

sys.path.insert(0, os.path.dirname(__file__))
from support.fakes import (DT, DX, M_P, Cfg, FakeFluid, FakeStructure, membrane, particle_block,  # noqa: E402
                           rectangle, rigid_plate)

from fsi.coupling import ssosd  # noqa: E402
from fsi.coupling.contact import detect  # noqa: E402
from fsi.coupling.coupler import Coupler  # noqa: E402
from fsi.coupling.surface import build_bins, wetted  # noqa: E402
from fsi.penetration import max_depth  # noqa: E402

COMM = MPI.COMM_SELF


# ---------------------------------------------------------------- geometry
def _brute_phi(pts, seg, x):
    """Signed distance to a closed CCW polygon: min distance, sign by point-in-polygon."""
    from matplotlib.path import Path
    a, b = pts[seg[:, 0]], pts[seg[:, 1]]
    d = b - a
    t = np.clip(np.einsum("kij,ij->ki", x[:, None, :] - a[None], d) / np.einsum("ij,ij->i", d, d), 0, 1)
    c = a[None] + t[..., None] * d[None]
    dist = np.sqrt(((x[:, None, :] - c) ** 2).sum(-1)).min(axis=1)
    inside = Path(pts[seg[:, 0]]).contains_points(x)
    return np.where(inside, -dist, dist)


@pytest.mark.parametrize("shape", ["rectangle", "L"])
def test_signed_distance_matches_brute_force(shape):
    """φ from the binned numba kernel equals the brute-force signed distance (1e-12 m)
    at random points around convex and concave corners."""
    if shape == "rectangle":
        pts, seg = rectangle(0.0, 0.1, 0.0, 0.02, 7)
    else:  # L shape, CCW, with a concave corner at (0.03, 0.03)
        pts = np.array([(0, 0), (0.1, 0), (0.1, 0.03), (0.03, 0.03), (0.03, 0.08), (0, 0.08)], float)
        seg = np.array([(i, (i + 1) % 6) for i in range(6)])
    class Sf: pass
    sf = Sf(); sf.points, sf.segments, sf.dofs = pts, seg, np.zeros((len(pts), 2), int)
    w = wetted(sf)
    depth = 0.01
    bins = build_bins(w, depth)
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.015, 0.115, size=(4000, 2))
    c = detect(x, np.arange(len(x)), w, bins, depth)
    ref = _brute_phi(pts, seg, x)
    np.testing.assert_allclose(c.phi, ref[c.idx], atol=1e-12)
    # every point with φ < depth within reach (|φ| < depth) is found
    assert set(np.flatnonzero(np.abs(ref) < depth * 0.999)) <= set(c.idx)
    # contact point and normal reproduce the particle: x = x_C + φ n
    np.testing.assert_allclose(c.xc + c.phi[:, None] * c.n, x[c.idx], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(c.n, axis=1), 1.0, atol=1e-12)
    assert np.all((c.xi >= 0) & (c.xi <= 1))


# ---------------------------------------------------------------- Eq. 15 and Eq. 21
def test_bins_numba_equal_numpy():
    """The numba bin builder lists the same segments per bin, in the same order, as the
    vectorised numpy reference, for two radii on a closed L-shaped polygon."""
    from fsi.coupling.surface import build_bins, build_bins_numpy, wetted
    pts = np.array([[0, 0], [0.01, 0], [0.01, 0.003], [0.004, 0.003], [0.004, 0.02], [0, 0.02]], float)
    seg = np.array([(i, (i + 1) % 6) for i in range(6)])
    from support.fakes import Surface
    w = wetted(Surface(pts, pts, seg, np.zeros((6, 2), np.int64)))
    for r in (5e-4, 3e-3):
        a, b = build_bins(w, r, 1e-3), build_bins_numpy(w, r, 1e-3)
        assert (a.nx, a.ny) == (b.nx, b.ny)
        np.testing.assert_array_equal(a.bin_start, b.bin_start)
        np.testing.assert_array_equal(a.bin_items, b.bin_items)


def test_relative_mismatch():
    """|ΔP_f + I_s| / max(|ΔP_f|, |I_s|, floor): 0.1 for a 10 % mismatch, 0 when balanced or
    when nothing was exchanged, the floor taking over for round-off-sized exchanges."""
    from fsi.coupling.update import relative_mismatch
    assert math.isclose(relative_mismatch(np.array([1.0, 0.0]), np.array([-0.9, 0.0])), 0.1, rel_tol=1e-12)
    assert relative_mismatch(np.array([0.3, -0.4]), np.array([-0.3, 0.4])) == 0.0
    assert relative_mismatch(np.zeros(2), np.zeros(2)) == 0.0
    assert math.isclose(relative_mismatch(np.array([1e-3, 0.0]), np.array([-0.9e-3, 0.0])), 0.1, rel_tol=1e-12)
    assert math.isclose(relative_mismatch(np.array([1e-20, 0.0]), np.zeros(2), floor=1e-16), 1e-4, rel_tol=1e-12)


def test_relocate_moves_exactly_the_relocated_particles():
    """update.relocate on three particles, relocations in every direction (both components
    negative included) and one zero: x += Δu, v += 2Δu/Δt, Eq. 22 on p and ρ with the exact
    gradients, the others untouched; the stored acceleration is left alone by default; it
    returns the momentum gained Σ m Δv (2 components), zeros(2) when nothing moves."""
    from fsi.coupling.update import relocate
    x = np.array([[0.01, 0.02], [0.03, 0.04], [0.05, 0.06], [0.07, 0.08]])
    F = FakeFluid(COMM, x, np.zeros((4, 2)), M_P, grad_p=(3.0, -9810.0), grad_rho=(0.5, -1.0))
    p0, rho0, a0 = F.p.copy(), F.rho.copy(), F.a.copy()
    idx = np.array([0, 1, 2])
    dup = np.array([[-1e-5, -2e-5], [0.0, 0.0], [3e-5, -1e-5]])
    got = relocate(F, idx, dup, DT)
    moved = [0, 2]
    np.testing.assert_array_equal(F.x[moved], x[moved] + dup[[0, 2]])
    np.testing.assert_array_equal(F.x[[1, 3]], x[[1, 3]])
    np.testing.assert_allclose(F.v[moved], 2 * dup[[0, 2]] / DT, rtol=1e-15)
    np.testing.assert_array_equal(F.v[[1, 3]], 0.0)
    np.testing.assert_allclose(F.p[moved], p0[moved] + dup[[0, 2]] @ [3.0, -9810.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(F.rho[moved], rho0[moved] + dup[[0, 2]] @ [0.5, -1.0], rtol=0, atol=1e-13)
    assert F.p[1] == p0[1] and F.rho[1] == rho0[1]
    np.testing.assert_array_equal(F.a, a0)
    assert got.shape == (2,)
    np.testing.assert_allclose(got, M_P * 2 * dup[[0, 2]].sum(axis=0) / DT, rtol=1e-14)
    none = relocate(F, np.array([1]), np.zeros((1, 2)), DT)
    assert none.shape == (2,) and np.all(none == 0.0)
    assert relocate(F, np.zeros(0, np.int64), np.zeros((0, 2)), DT).shape == (2,)


@pytest.mark.slow
def test_contact_acceleration_when_asked():
    """set_acceleration: the relocated particles' stored acceleration gains the contact's
    2 Δu/Δt² (A16; off by default), to round-off; the others' is untouched."""
    S = rigid_plate(COMM, mass=0.05)
    x = particle_block(0.03, 0.05, 0.0002, 0.003, DX)
    F = FakeFluid(COMM, x, np.tile([0.3, -1.0], (len(x), 1)), M_P)
    F.a[:] = [0.5, -2.0]
    C = Coupler(Cfg(layer_depth=5e-4), S, F, COMM, DT, set_acceleration=True)
    for i in range(30):
        F.step(DT)
        x0, a0 = F.x.copy(), F.a.copy()
        C.step(DT, (i + 1) * DT)
        np.testing.assert_allclose(F.a - a0, 2.0 * (F.x - x0) / DT ** 2, rtol=1e-9, atol=1e-9)
    assert np.any(F.a != [0.5, -2.0]) and np.any(np.all(F.a == [0.5, -2.0], axis=1))


def test_relocation_limits():
    d = 1e-3
    small = np.array([1e-9, 1e-7, 1e-5]) * d
    np.testing.assert_allclose(ssosd.relocation(small, d), small ** 2 / (2 * d), rtol=1e-4)
    deep = np.array([40.0, 60.0]) * d          # d·exp(−40) < 1e-17 m
    np.testing.assert_allclose(ssosd.relocation(deep, d), deep - d, rtol=1e-12)   # back to the true surface
    x = np.linspace(0, 10, 1001) * d
    nd = ssosd.relocation(x, d)
    assert np.all(nd >= 0) and np.all(nd[1:] < x[1:]) and np.all(np.diff(nd) > 0)
    np.testing.assert_allclose(nd, x - d + d * np.exp(-x / d), atol=1e-18)
    assert ssosd.relocation(np.array([-1e-3]), d)[0] == 0.0


def test_relocation_to_round_off():
    """Eq. 15 against 40-digit arithmetic (mpmath) for overlaps from 1e-9 |d| to 30 |d|:
    relative error below 1e-10 (derived: the 4-term series below x = 1e-3 truncates at
    x³/60 ≤ 1.7e-11; above it x + expm1(−x) loses 2e-16/x to cancellation ≤ 2e-13)."""
    import mpmath
    mpmath.mp.dps = 40
    d = 1e-3
    xs = np.concatenate((np.logspace(-9, -3.0001, 60), np.logspace(-2.9999, 1.5, 60)))
    ref = np.array([float(d * (mpmath.mpf(x) + mpmath.expm1(-mpmath.mpf(x)))) for x in xs])
    got = ssosd.relocation(xs * d, d)
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=0)


def test_layer_depth_default_and_warning():
    vmax, dt = 2.0, 2e-5
    lo, hi = ssosd.depth_limits(vmax, dt)
    assert math.isclose(lo, 2e-4) and math.isclose(hi, 2e-3)       # METHOD.md: 0.2–2 mm for Antoci
    d = ssosd.default_depth(vmax, dt)
    assert lo < d < hi
    assert math.isclose(d, math.sqrt(5 * 50) * vmax * dt, rel_tol=1e-15)
    # Eq. 21 with a shifting-vector scale a_d = 2: every bound / a_d
    lo2, hi2 = ssosd.depth_limits(vmax, dt, a_d=2.0)
    assert math.isclose(lo2, lo / 2, rel_tol=1e-15) and math.isclose(hi2, hi / 2, rel_tol=1e-15)
    assert math.isclose(ssosd.default_depth(vmax, dt, a_d=2.0), d / 2, rel_tol=1e-15)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ssosd.check_depth(d, vmax, dt)
    with pytest.warns(UserWarning, match="outside the limits"):
        assert not ssosd.check_depth(0.1 * lo, vmax, dt)
    with pytest.warns(UserWarning, match="outside the limits"):
        assert not ssosd.check_depth(2 * hi, vmax, dt)


# ---------------------------------------------------------------- momentum and penetration
def _depth(F, S):
    """Deepest particle inside the stand-in's closed surface polygon (fsi.penetration: every
    particle, nothing from the coupler)."""
    surf = S.surface()
    return max_depth(F.x, surf.points, surf.segments)


@pytest.mark.parametrize("method", ["condensed", "nest", "woodbury"])
def test_block_thrown_at_free_plate_conserves_momentum(method):
    """Gravity off; a 20×8 block at (0.3, −1) m/s hits a free rigid plate (implicit Euler:
    momentum change = Δt × end-of-step force).  Total momentum conserved every step to
    1e-10 relative, momentum_imbalance < 1e-10, nothing inside the true surface."""
    S = rigid_plate(COMM, mass=0.05)
    x = particle_block(0.03, 0.05, 0.0002, 0.008, DX)
    F = FakeFluid(COMM, x, np.tile([0.3, -1.0], (len(x), 1)), M_P)
    C = Coupler(Cfg(layer_depth=5e-4), S, F, COMM, DT, method=method)
    P0 = F.momentum() + S.momentum()
    worst = pen = imb = 0.0
    contacts = 0
    for i in range(250):
        F.step(DT)
        st = C.step(DT, (i + 1) * DT)
        P = F.momentum() + S.momentum()
        worst = max(worst, np.abs(P - P0).max() / np.abs(P0).max())
        assert st.imbalance < 1e-10, st.imbalance     # every step (NaN fails)
        pen, imb = max(pen, _depth(F, S)), max(imb, st.imbalance)
        contacts = max(contacts, st.contacts)
    assert contacts >= 20                                  # the impact did happen
    assert S.v[1] < -0.1                                   # and pushed the plate
    assert worst < 1e-10, worst
    assert imb < 1e-10, imb
    assert pen == 0.0


def test_newmark_spring_plate_momentum_exchange_and_no_penetration():
    """Plate on a spring, Newmark: per step, fluid momentum gain = −impulse given to the
    structure (1e-10) and no particle inside the true surface; particles at 2 m/s."""
    S = rigid_plate(COMM, mass=0.2, k=5e3, integrator="newmark")
    x = particle_block(0.02, 0.08, 0.0003, 0.006, DX)
    F = FakeFluid(COMM, x, np.tile([0.0, -2.0], (len(x), 1)), M_P)
    C = Coupler(Cfg(layer_depth=None), S, F, COMM, DT, v_max=2.0)
    assert 5 * 2.0 * DT <= C.layer_depth <= 50 * 2.0 * DT
    pen = imb = 0.0
    for i in range(200):
        F.step(DT)
        st = C.step(DT, (i + 1) * DT)
        assert st.imbalance < 1e-10, st.imbalance     # every step (NaN fails)
        pen, imb = max(pen, _depth(F, S)), max(imb, st.imbalance)
    assert imb < 1e-10 and pen == 0.0


def test_deep_particle_returns_to_true_surface_against_heavy_wall():
    """A particle 5|d| inside an (almost) immovable plate ends at φ = φ0 + newΔ(|d| − φ0)
    = |d| exp(−6) ≈ 0 (Eq. 15 deep limit) and one at φ0 = 0.9|d| barely moves (≈ Δ²/2|d|)."""
    d = 5e-4
    S = rigid_plate(COMM, mass=1e12)
    x = np.array([[0.03, -5 * d], [0.06, 0.9 * d]])
    F = FakeFluid(COMM, x, np.zeros((2, 2)), M_P)
    C = Coupler(Cfg(layer_depth=d), S, F, COMM, DT)
    C.step(DT, DT)
    phi0 = np.array([-5 * d, 0.9 * d])
    expect = phi0 + ssosd.relocation(d - phi0, d)
    np.testing.assert_allclose(F.x[:, 1], expect, rtol=0, atol=1e-12 * d)
    assert 0.0 < F.x[0, 1] < 3e-3 * d
    assert math.isclose(F.x[1, 1] - 0.9 * d, (0.1 * d) ** 2 / (2 * d), rel_tol=0.05)
    # v = 2Δu/Δt (A13 on the relocation), a untouched
    np.testing.assert_allclose(F.v[:, 1], 2 * (F.x[:, 1] - phi0) / DT, rtol=1e-12)


# ---------------------------------------------------------------- active set
def test_active_set_releases_pulling_contacts():
    """Three particles at rest in the layer of a light free plate: the middle one, at the
    true surface (newΔ = |d|/e), pushes the plate away further than the small relocations
    the outer two need (φ = 0.9|d|), so holding those would need a pulling force: they are
    released (λ = 0, state untouched) while the middle one is pushed (λ > 0)."""
    d = 5e-4
    x = np.array([[0.02, 0.9 * d], [0.05, 0.0], [0.08, 0.9 * d]])

    def run(max_as):
        S = rigid_plate(COMM, mass=M_P)
        F = FakeFluid(COMM, x, np.zeros((3, 2)), M_P)
        C = Coupler(Cfg(layer_depth=d, max_active_set_iter=max_as), S, F, COMM, DT)
        st = C.step(DT, DT)
        return F, S, st
    F, S, st = run(20)
    assert st.passes >= 2
    np.testing.assert_array_equal(F.x[[0, 2]], x[[0, 2]])
    np.testing.assert_array_equal(F.v[[0, 2]], 0.0)
    assert F.v[1, 1] > 0 and S.v[1] < 0                 # pushed: λ > 0 on the middle one
    np.testing.assert_allclose(F.momentum() + S.momentum(), 0.0, rtol=0, atol=1e-12 * M_P * F.v[1, 1])
    # the released particles are not violated: their gap to the plate that moved away,
    # −Δu_y (the plate starts at rest: its predictor is the reference), exceeds the target
    over = 0.1 * d
    target = over - d + d * math.exp(-over / d)
    assert -S.u[1] > target
    assert st.unsettled == 0
    # one pass only (no active set): the outer two are held at their target by a pulling
    # force (λ < 0): they are dragged toward the plate, and the step counts as unconverged
    F1, _, st1 = run(1)
    assert np.all(F1.v[[0, 2], 1] < 0)
    assert st1.unsettled == 1


# ---------------------------------------------------------------- Newton, nest vs condensed
def _membrane(comm, k3=0.0, n=24, L=0.1):
    """A string of n+1 nodes along y = 0 (ends pinned by stiff ground springs), tension
    springs between neighbours, and a cubic ground spring: its top is the wetted surface
    (a thin closed polygon sharing the node DOFs)."""
    return membrane(comm, k3=k3, n=n, L=L)     # tests/support/fakes.py


class RecordingMembrane(FakeStructure):
    """The membrane, keeping its state at the predictor (surface points where the coupler
    detects, the residual without contact) and its surface points at the end of each step:
    the structure's own state, not the coupler's."""

    def begin_step(self, dt, t_new):
        super().begin_step(dt, t_new)
        self.pred_points = self.surface().points.copy()
        self.r0 = float(np.linalg.norm(self.residual(self.u)))

    def end_step(self):
        super().end_step()
        self.end_points = self.surface().points.copy()


def _nearest(pts, seg, x):
    """Brute force: nearest segment, ξ ∈ [0, 1], outward normal (dy, −dx)/l and signed
    distance φ = n·(x − x_C) of points x in front of segment interiors."""
    a, b = pts[seg[:, 0]], pts[seg[:, 1]]
    d = b - a
    t = np.clip(np.einsum("kij,ij->ki", x[:, None, :] - a[None], d) / np.einsum("ij,ij->i", d, d), 0, 1)
    c = a[None] + t[..., None] * d[None]
    k = np.sqrt(((x[:, None, :] - c) ** 2).sum(-1)).argmin(axis=1)
    xi = t[np.arange(len(x)), k]
    n = np.column_stack((d[k, 1], -d[k, 0])) / np.linalg.norm(d[k], axis=1)[:, None]
    return k, xi, n, np.einsum("ij,ij->i", n, x - c[np.arange(len(x)), k])


def _run_membrane(method, k3, steps=40, comm=COMM, x=None, v=None):
    """The membrane hit by a block of particles.  Per step, from the states only: the
    relative structural residual with the contact forces, ‖r(u) + Σ N f_p‖ / max(r0, ‖Σ N f_p‖,
    1e-3 max r0) (the coupler's force scale), where f_p = m_p Δv_p/Δt is the force each
    particle received (its velocity change over the coupler's step), shared by the nodes of
    its nearest segment of the predicted surface as (1 − ξ, ξ), and r0 the predictor's
    residual.  Returns (S, F, iterations, contacts, residuals, x at the start)."""
    base = _membrane(comm, k3=k3)
    S = RecordingMembrane(comm, base.M, base.K0, base.X, base.seg, base.pdofs, k3=k3, integrator="newmark")
    if x is None:
        x = particle_block(0.02, 0.08, 0.0002, 0.004, DX / 2)
        v = np.tile([0.1, -1.5], (len(x), 1))
    F = FakeFluid(comm, x, v, M_P, grad_p=(0.0, -9810.0), grad_rho=(0.0, -1.0))
    C = Coupler(Cfg(layer_depth=4e-4), S, F, comm, DT, method=method)
    x_start = F.x.copy()
    its, contacts, res = [], [], []
    r0max = 0.0
    for i in range(steps):
        F.step(DT)
        x0, v0 = F.x.copy(), F.v.copy()
        st = C.step(DT, (i + 1) * DT)
        its.append(st.iterations)
        r0max = max(r0max, S.r0)
        k, xi, _, _ = _nearest(S.pred_points, S.seg, x0)
        fp = M_P * (F.v - v0) / DT
        fc = np.zeros(S.N)
        got = np.flatnonzero(np.abs(F.v - v0).max(axis=1) > 0)
        contacts.append(len(got))
        for j in got:
            a, b = S.seg[k[j]]
            fc[S.pdofs[a]] += (1 - xi[j]) * fp[j]
            fc[S.pdofs[b]] += xi[j] * fp[j]
        if len(got):
            scale = max(S.r0, float(np.linalg.norm(fc)), 1e-3 * r0max)
            res.append(float(np.linalg.norm(S.residual(S.u) + fc)) / scale)
    return S, F, its, np.array(contacts), np.array(res), x_start


def test_nest_and_condensed_agree_and_newton_converges():
    """Nonlinear (cubic ground spring) membrane hit by particles: the MatNest/AIJ solve and
    the condensed solve give the same state: structure displacement to 2e-13 and particle
    displacements to 5e-12 of the largest structure displacement (measured 1.8e-14 and
    6.5e-13: round-off of two factorisations, ~10x).  Newton converges: the final residual
    with the contact forces, computed here from the states, is below 1e-8 of the force scale
    at every step with contacts (the coupler's criterion; measured at most 9.8e-9) in 2 to 8
    iterations (measured 4)."""
    S1, F1, it1, c1, res1, x0 = _run_membrane("condensed", k3=2e18)
    S2, F2, it2, c2, res2, _ = _run_membrane("nest", k3=2e18)
    assert c1.max() > 10
    scale = np.abs(S1.u).max()
    assert scale > 1e-6
    np.testing.assert_allclose(S2.u, S1.u, rtol=0, atol=2e-13 * scale)
    np.testing.assert_allclose(F2.x - x0, F1.x - x0, rtol=0, atol=5e-12 * scale)
    assert 2 <= max(it1) <= 8, it1                         # nonlinear: more than one iteration
    for res in (res1, res2):
        assert len(res) > 10 and res.max() <= 1e-8, res.max()


def test_woodbury_agrees_with_condensed():
    """The serial Woodbury system (K factorised only when refreshed; modified Newton on the
    nonlinear membrane, contact springs exact) converges to the state of the condensed
    full-Newton solve: both stop at the residual criterion (1e-8 of the force scale, checked
    from the states at every step: measured at most 9.7e-9), so they agree to that
    tolerance's effect, measured 8.2e-8 (structure) and 3.9e-7 (particle displacements) of
    the largest structure displacement; asserted at 5e-7 and 2e-6 (about 5x; the refresh
    policy is timed, so the iterates vary from run to run).  It never needs the iteration
    cap (measured at most 8 of 25)."""
    S1, F1, it1, c1, res1, x0 = _run_membrane("condensed", k3=2e18)
    S2, F2, it2, c2, res2, _ = _run_membrane("woodbury", k3=2e18)
    scale = np.abs(S1.u).max()
    assert c2.max() > 10 and scale > 1e-6
    np.testing.assert_allclose(S2.u, S1.u, rtol=0, atol=5e-7 * scale)
    np.testing.assert_allclose(F2.x - x0, F1.x - x0, rtol=0, atol=2e-6 * scale)
    assert len(res2) > 10 and res2.max() <= 1e-8, res2.max()
    assert max(it2) < 25, it2


def test_linear_structure_needs_one_newton_iteration():
    _, _, its, contacts, res, _ = _run_membrane("condensed", k3=0.0, steps=20)
    assert max(its) == 1 and contacts.max() > 0 and res.max() <= 1e-8


def test_constraint_met_exactly():
    """After each step every relocated particle sits at its SSOSD target relative to the
    structure: n·(Δx_p − Δx_C) = newΔ = Δ − |d| + |d| exp(−Δ/|d|), Δ = |d| − φ (Eq. 15), with
    φ, n, ξ of the particle against the predicted surface (the detection's configuration),
    x_C = (1 − ξ) x_A + ξ x_B moving with the structure to its end-of-step points; all of it
    computed here by brute force from the particles' and the structure's states (round-off:
    1e-12 |d|).  A particle of the layer that was not moved is not violated: its gap
    −n·Δx_C is at least its target (−1e-9 |d|, the active set's tolerance)."""
    d = 4e-4
    base = _membrane(COMM, k3=2e18)
    S = RecordingMembrane(COMM, base.M, base.K0, base.X, base.seg, base.pdofs, k3=2e18, integrator="newmark")
    x = particle_block(0.02, 0.08, 0.0002, 0.004, DX / 2)
    F = FakeFluid(COMM, x, np.tile([0.1, -1.5], (len(x), 1)), M_P, grad_p=(0.0, -9810.0), grad_rho=(0.0, -1.0))
    C = Coupler(Cfg(layer_depth=d), S, F, COMM, DT, method="condensed")
    checked = released = 0
    for i in range(30):
        F.step(DT)
        x0 = F.x.copy()
        C.step(DT, (i + 1) * DT)
        k, xi, n, phi = _nearest(S.pred_points, S.seg, x0)
        layer = (phi < d) & (xi > 0) & (xi < 1)
        moved = np.abs(F.x - x0).max(axis=1) > 0
        assert not np.any(moved & ~layer)
        dA = S.end_points[S.seg[k, 0]] - S.pred_points[S.seg[k, 0]]
        dB = S.end_points[S.seg[k, 1]] - S.pred_points[S.seg[k, 1]]
        dC = (1 - xi)[:, None] * dA + xi[:, None] * dB
        gap = np.einsum("ij,ij->i", n, (F.x - x0) - dC)
        over = d - phi
        target = over - d + d * np.exp(-over / d)
        np.testing.assert_allclose(gap[moved], target[moved], rtol=0, atol=1e-12 * d)
        rel = layer & ~moved
        assert np.all(gap[rel] >= target[rel] - 1e-9 * d)
        checked += moved.sum()
        released += rel.sum()
    assert checked > 100, checked


class TaitFluid(FakeFluid):
    """A stand-in fluid on the Tait curve (exposes c0, rho0, gamma as the real one does):
    ρ linear in x, p = B((ρ/ρ0)^γ − 1), B = ρ0 c0²/γ (Eq. 11); exact gradients."""
    c0, gamma = 20.0, 7.0

    def tait(self, rho):
        return self.rho0 * self.c0 ** 2 / self.gamma * ((rho / self.rho0) ** self.gamma - 1.0)

    def step(self, dt):
        super().step(dt)
        self.p = self.tait(self.rho)

    def gradient(self, idx, field):
        if field == "rho":
            return np.tile(self.gr, (len(idx), 1))
        dpdrho = self.c0 ** 2 * (self.rho[idx] / self.rho0) ** (self.gamma - 1.0)
        return dpdrho[:, None] * self.gr


@pytest.mark.parametrize("eos", [False, True])
def test_taylor_correction_of_pressure_and_density(eos):
    """Eq. 22 with exact fields, read from the particles right after each step with
    relocations (δ = their displacement by the coupler): ρ of every particle equals the
    linear field at its new position (round-off, 1e-12 kg/m³).  p: without an equation of
    state (fields p, ρ linear: gradients (0, −9810) Pa/m, (0, −1) kg/m⁴) p equals its field
    at the new position (1e-9 Pa); on the Tait curve (∇ρ = (0, −50) kg/m⁴, p = P(ρ), the
    update's δ·∇p = P'(ρ) δ·∇ρ) p is P(ρ(x_new)) to the Taylor remainder ½ max P'' (δ·∇ρ)²
    (derived bound, 1.01× plus 1e-9 Pa of round-off); a 10 % error in P' is 30× that."""
    S = _membrane(COMM)
    x = particle_block(0.02, 0.08, 0.0002, 0.004, DX / 2)
    v = np.tile([0.1, -1.5], (len(x), 1))
    if eos:
        F = TaitFluid(COMM, x, v, M_P, grad_rho=(0.0, -50.0))
        F.step(0.0)
    else:
        F = FakeFluid(COMM, x, v, M_P, grad_p=(0.0, -9810.0), grad_rho=(0.0, -1.0))
    C = Coupler(Cfg(layer_depth=4e-4), S, F, COMM, DT)
    checked = 0
    worst = 0.0
    for i in range(15):
        F.step(DT)
        x0 = F.x.copy()
        C.step(DT, (i + 1) * DT)
        delta = F.x - x0
        moved = np.abs(delta).max(axis=1) > 0
        if moved.sum() < 3:
            continue
        checked += 1
        rho_field = F.rho0 + F.x @ F.gr
        np.testing.assert_allclose(F.rho, rho_field, rtol=0, atol=1e-12)
        if eos:
            drho = delta[moved] @ F.gr
            rmax = np.maximum(F.rho[moved], F.rho[moved] - drho)
            p2 = F.c0 ** 2 * (F.gamma - 1.0) / F.rho0 * (rmax / F.rho0) ** (F.gamma - 2.0)
            bound = 1.01 * 0.5 * p2 * drho ** 2 + 1e-9
            err = np.abs(F.p[moved] - F.tait(rho_field[moved]))
            assert np.all(err <= bound), (err.max(), bound.max())
            lin = F.c0 ** 2 * np.abs(drho)          # the first-order term, for scale
            worst = max(worst, float((lin / bound).max()))
        else:
            np.testing.assert_allclose(F.p, 1000.0 - 9810.0 * F.x[:, 1], rtol=0, atol=1e-9)
    assert checked >= 3
    if eos:
        assert worst > 300               # a 10 % error of the first-order term exceeds the bound 30x


def test_friction_coulomb_impulse_ratio_and_momentum():
    """Uniform tangential friction μ_f = 0.3 on particles sliding at 2 m/s on a heavy free
    plate: the tangential momentum the fluid loses is μ_f × the normal momentum it gains
    (Coulomb, no capping while sliding) to 1e-9; total momentum conserved to 1e-10;
    without friction the tangential velocity is untouched (slip)."""
    res = {}
    for mu_f in (0.0, 0.3):
        S = rigid_plate(COMM, mass=5.0)
        x = particle_block(0.01, 0.04, 0.0002, 0.002, DX)
        v = np.tile([2.0, -1.0], (len(x), 1))
        F = FakeFluid(COMM, x, v, M_P)
        C = Coupler(Cfg(layer_depth=5e-4, friction=mu_f), S, F, COMM, DT)
        P0, Pf0 = F.momentum() + S.momentum(), F.momentum()
        worst, cmax = 0.0, 0
        for i in range(30):
            F.step(DT)
            st = C.step(DT, (i + 1) * DT)
            cmax = max(cmax, st.contacts)
            worst = max(worst, np.abs(F.momentum() + S.momentum() - P0).max() / np.abs(P0).max())
        res[mu_f] = (F.momentum() - Pf0, worst, cmax, F.v.copy())
    dP0, w0, c0, v0 = res[0.0]
    dP, w, c, v = res[0.3]
    assert c0 > 10 and c > 10 and w0 < 1e-10 and w < 1e-10
    np.testing.assert_allclose(v0[:, 0], 2.0, rtol=1e-14)
    assert dP[1] > 0 and np.all(v[:, 0] > 0.0)
    np.testing.assert_allclose(-dP[0], 0.3 * dP[1], rtol=1e-9)


def test_friction_cap_never_reverses_the_slip():
    """μ_f = 2 on particles that slide slowly (0.05 m/s) while they hit a heavy plate at
    1 m/s (a plate of 1e6 kg: it takes no measurable tangential speed, 1e-9 m/s, so the
    slip is the particles' own): Coulomb's μ_f λ Δt exceeds the tangential momentum m|v_t|, so the cap
    μ_eff = m|v_t|/(λΔt) applies: no tangential velocity ever reverses (≥ −1e-12 m/s at every
    step); at the end each particle is either stopped (|v_t| < 1e-8) or not yet touched
    (0.05 m/s), at least 20 stopped; momentum conserved to 1e-10."""
    S = rigid_plate(COMM, mass=1e6)
    x = particle_block(0.01, 0.04, 0.0002, 0.002, DX)
    F = FakeFluid(COMM, x, np.tile([0.05, -1.0], (len(x), 1)), M_P)
    C = Coupler(Cfg(layer_depth=5e-4, friction=2.0), S, F, COMM, DT)
    P0 = F.momentum() + S.momentum()
    worst = 0.0
    for i in range(30):
        F.step(DT)
        C.step(DT, (i + 1) * DT)
        worst = max(worst, np.abs(F.momentum() + S.momentum() - P0).max() / np.abs(P0).max())
        assert F.v[:, 0].min() >= -1e-12, F.v[:, 0].min()
    stopped = np.abs(F.v[:, 0]) < 1e-8                  # at the plate's 1.5e-9 m/s
    untouched = np.abs(F.v[:, 0] - 0.05) < 1e-12        # not yet in contact
    assert np.all(stopped | untouched) and stopped.sum() >= 20, F.v[:, 0]
    assert worst < 1e-10


# ---------------------------------------------------------------- cost: particles near the structure
def test_detection_cost_follows_particles_near_structure():
    """Only the particles returned by the cell-list query near the surface are examined:
    a big block far from the plate adds nothing to the candidates."""
    S = rigid_plate(COMM, mass=0.05)
    near = particle_block(0.03, 0.05, 0.0002, 0.003, DX)
    far = particle_block(0.0, 0.1, 0.05, 0.09, DX)
    F = FakeFluid(COMM, np.vstack((near, far)), np.zeros((len(near) + len(far), 2)), M_P)
    C = Coupler(Cfg(layer_depth=5e-4), S, F, COMM, DT)
    C.step(DT, DT)
    assert F.queried <= len(near)


# ---------------------------------------------------------------- MPI
@pytest.mark.mpi
@pytest.mark.parametrize("method, ranks", [pytest.param("condensed", 2, marks=pytest.mark.slow), ("nest", 2),
                                           pytest.param("condensed", 3, marks=pytest.mark.slow)])
def test_ranks_match_one_rank(tmp_path, method, ranks):
    """Particles split between 2 or 3 ranks into slabs of x (all touch the membrane):
    structure displacement and particle positions equal the 1-rank run to 1e-10 of the
    largest structure displacement, velocities to 1e-8 of the largest speed (the contact set
    is gathered in rank order, so the sums differ by round-off only); momentum balanced."""
    script = os.path.join(os.path.dirname(os.path.dirname(__file__)), "support", "coupling_mpi_script.py")
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    out1, out2 = tmp_path / "r1.npz", tmp_path / "r2.npz"
    p = subprocess.run([sys.executable, script, str(out1), method], env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    p = subprocess.run(["mpirun", "-n", str(ranks), "--oversubscribe", sys.executable, script, str(out2), method],
                       env=env, capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr
    a, b = np.load(out1), np.load(out2)
    scale = np.abs(a["u"]).max()
    assert a["contacts"] > 10
    np.testing.assert_allclose(b["u"], a["u"], rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(b["x"], a["x"], rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(b["v"], a["v"], rtol=0, atol=1e-8 * np.abs(a["v"]).max())
    assert b["imbalance"] < 1e-10 and b["penetration"] == 0.0 and b["depth"] == 0.0


def test_uncoupled_scenes_import_no_coupling():
    """fsi.simulation (the time loop) imports the coupling only when it builds a Coupler."""
    code = ("import sys, fsi.simulation, fsi.case; "
            "bad = [m for m in sys.modules if m.startswith('fsi.coupling.')]; "
            "assert not bad, bad")
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr


def test_open_end_of_wetted_polyline_is_outside():
    """An open wetted polyline (the gate's right face x = 0.005 going up to a clamped top
    corner at y = 0.08, then the unwetted clamp): a particle above the corner, beyond the
    end of the face, is outside (φ = +distance to the corner); one beside the face, inside
    the solid, is inside (φ = −depth); one in front of it is outside."""
    from fsi.coupling.contact import detect
    from fsi.coupling.surface import build_bins, wetted
    from support.fakes import Surface
    ys = np.linspace(0.0, 0.08, 9)
    pts = np.column_stack((np.full(9, 0.005), ys))
    seg = np.column_stack((np.arange(8), np.arange(1, 9)))       # upward: normal (dy, −dx)/l = +x
    w = wetted(Surface(pts, pts, seg, np.zeros((9, 2), np.int64)))
    assert w.open_end[0] and w.open_end[8] and not w.open_end[1:8].any()
    x = np.array([[0.0045, 0.0805], [0.0045, 0.05], [0.0055, 0.05], [0.0045, 0.0755]])
    c = detect(x, np.arange(4), w, build_bins(w, 2e-3), depth=2e-3)
    phi = dict(zip(c.idx, c.phi))
    assert phi[0] == pytest.approx(np.hypot(5e-4, 5e-4), rel=1e-12)
    assert phi[1] == pytest.approx(-5e-4, rel=1e-12)
    assert phi[2] == pytest.approx(5e-4, rel=1e-12)
    assert phi[3] == pytest.approx(-5e-4, rel=1e-12)      # inside, in front of the end segment
