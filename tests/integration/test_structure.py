"""Structural solver (fsi.structure) against analytical solutions, through its API.

The Antoci gate: 0.079 m x 0.005 m, E = 10 MPa, nu = 0.4, rho = 1100 kg/m^3, clamped at
the top, free at the bottom (lower = (0.1, 0), upper = (0.105, 0.079), tip probe at
(0.1025, 0)).  Plane strain: beam formulas use E' = E/(1 - nu^2), I = h^3/12, A = h
per unit width.  Tolerances are stated in each test.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from fsi.case import CaseError, Geometry, Load, StructureConfig
from fsi.structure.solver import StructureSolver
from support.factories import structure_step

REPO = Path(__file__).resolve().parents[2]
L, H, E, NU, RHO = 0.079, 0.005, 10.0e6, 0.4, 1100.0
LOWER, UPPER = (0.1, 0.0), (0.105, 0.079)
TIP = (0.1025, 0.0)
EP = E / (1.0 - NU ** 2)
EI = EP * H ** 3 / 12.0


def gate(degree=2, cells=(4, 30), material="saint_venant_kirchhoff", loads=(), zeta=0.0,
         integrator="newmark", tol=1e-9, mesh=None, clamped=("top",), E_=E, nu=NU,
         lower=LOWER, upper=UPPER):
    return StructureConfig(material=material, density=RHO, youngs_modulus=E_, poisson_ratio=nu,
                           damping_ratio=zeta, integrator=integrator, wilson_theta=1.4,
                           newton_tol=tol, newton_max_iter=25,
                           geometry=Geometry(lower, upper, cells, degree, tuple(clamped), mesh),
                           loads=list(loads))


def f1_euler_bernoulli() -> float:
    """First bending frequency of a clamped-free beam: 1.8751^2/(2 pi) sqrt(E'I/(rho A L^4))."""
    return 1.8751 ** 2 / (2 * np.pi) * np.sqrt(EI / (RHO * H * L ** 4))


# ----------------------------------------------------------------------------- static
def tip_deflection(degree, cells, material="saint_venant_kirchhoff"):
    P = 1.0e-3                                  # N per unit width: tip deflection 1.3e-6 m
    cfg = gate(degree, cells, material, loads=[Load("bottom", (P / H, 0.0), 0.0)])
    S = StructureSolver(cfg, (0.0, 0.0), MPI.COMM_WORLD, analysis="static")
    S.solve_static(1)
    d = S.probe(TIP, "displacement", "x")
    d_eb = P * L ** 3 / (3.0 * EI)
    return d, d_eb


@pytest.mark.parametrize("cells", [(4, 30), (8, 60)])
def test_static_cantilever_q2_within_1_percent(cells):
    """Q2 tip deflection vs Euler-Bernoulli P L^3/(3 E' I): |error| < 1 %.
    Measured: -0.43 % (30x4), -0.19 % (60x8) (the 2D clamp is slightly stiffer than the
    beam's, shear slightly softer)."""
    d, d_eb = tip_deflection(2, cells)
    err = d / d_eb - 1.0
    print(f"Q2 {cells}: tip {d:.6e} m, Euler-Bernoulli {d_eb:.6e} m, error {100 * err:+.3f} %")
    assert abs(err) < 0.01


@pytest.mark.parametrize("cells, lo, hi", [((4, 30), -0.14, -0.115), ((8, 60), -0.045, -0.030)])
def test_static_cantilever_q1_locks(cells, lo, hi):
    """Q1 (fully integrated bilinear quads) shear-locks in bending: measured -12.8 % at
    30x4 and -3.8 % at 60x8.  Asserted to lie in [lo, hi] (the measured value +-1 %
    of the deflection), so a change of element technology shows up here."""
    d, d_eb = tip_deflection(1, cells)
    err = d / d_eb - 1.0
    print(f"Q1 {cells}: tip {d:.6e} m, Euler-Bernoulli {d_eb:.6e} m, error {100 * err:+.2f} %")
    assert lo < err < hi


def test_materials_agree_for_small_strain():
    """Linear, St Venant-Kirchhoff and neo-Hookean coincide for a tiny load: within 0.05 %
    (relative deflections ~ 1e-5, so the nonlinear terms are ~1e-5 of the response)."""
    d = {m: tip_deflection(2, (4, 30), m)[0] for m in ("linear", "saint_venant_kirchhoff", "neo_hookean")}
    print(d)
    ref = d["linear"]
    for m, v in d.items():
        assert abs(v / ref - 1) < 5e-4, m


def elastica(k: float):
    """Inextensible Euler-Bernoulli cantilever under a dead end load P perpendicular to its
    axis, k = P L^2/(E I) (the elastica; Bisshopp & Drucker 1945, tabulated by Mattiasson
    1981: k = 2 -> v/L = 0.49346, (L - x)/L = 0.16064).  In s/L: theta'' = -k cos theta,
    theta(0) = 0, theta'(1) = 0; x' = cos theta, y' = sin theta.  Returns (v/L, (L-x)/L)."""
    from scipy.integrate import solve_bvp

    def rhs(s, y):
        th, dth, x, v = y
        return np.vstack([dth, -k * np.cos(th), np.cos(th), np.sin(th)])

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2], ya[3]])

    s = np.linspace(0, 1, 101)
    y0 = np.vstack([0.5 * s, 0.5 * np.ones_like(s), s, 0.1 * s])
    sol = solve_bvp(rhs, bc, s, y0, tol=1e-10, max_nodes=100000)
    assert sol.success
    return float(sol.y[3, -1]), float(1.0 - sol.y[2, -1])


def test_large_deflection_newton_quadratic():
    """Dead end load with P L^2/(E' I) = 2 on a 0.1 x 0.005 m cantilever (40x4 Q2, SVK,
    nu = 0.3), 4 load steps.  Tip deflection vs the elastica within 1 % (measured +0.09 %
    in v, +0.15 % in the shortening); Newton converges in every load step and its final
    increments converge quadratically: with e = ||dU|| / ||U||, every pair of successive
    increments once e_k < 1e-4 has e_{k+1} <= 1e3 e_k^2 + 1e-13 (round-off floor; measured
    constants 2-300).  A linear rate of 0.1 would give e_{k+1} = 1e-8 at e_k = 1e-7."""
    Lb, hb, nu = 0.1, 0.005, 0.3
    k = 2.0
    EIb = E / (1 - nu ** 2) * hb ** 3 / 12
    P = k * EIb / Lb ** 2
    cfg = gate(2, (40, 4), loads=[Load("right", (0.0, -P / hb), 0.0)], clamped=("left",),
               nu=nu, lower=(0.0, 0.0), upper=(Lb, hb), tol=1e-10)
    S = StructureSolver(cfg, (0.0, 0.0), MPI.COMM_WORLD, analysis="static")
    info = S.solve_static(4)
    Unorm = np.sqrt(S.comm.allreduce(float(np.dot(S.u.x.array[:S._nown], S.u.x.array[:S._nown]))))
    for st in info["load_steps"]:
        print(f"load {st['load_factor']:.2f}: residuals", " ".join(f"{r:.2e}" for r in st["residuals"]))
        print("            increments", " ".join(f"{r:.2e}" for r in st["increments"]))
        e = np.array(st["increments"]) / Unorm
        pairs = [(a, b) for a, b in zip(e[:-1], e[1:]) if a < 1e-4]
        assert st["newton_iterations"] <= 10 and len(pairs) >= 1, e
        for a, b in pairs:                       # quadratic, down to a round-off floor of 1e-13
            assert b <= 1e3 * a * a + 1e-13, (a, b)
    v = -S.probe((Lb, hb / 2), "displacement", "y") / Lb
    sh = -S.probe((Lb, hb / 2), "displacement", "x") / Lb
    v_ref, sh_ref = elastica(k)
    print(f"v/L {v:.5f} (elastica {v_ref:.5f}), (L-x)/L {sh:.5f} (elastica {sh_ref:.5f})")
    assert abs(v / v_ref - 1) < 0.01
    assert abs(sh / sh_ref - 1) < 0.01


# ----------------------------------------------------------------------------- dynamics
def free_vibration(integrator, zeta, periods=3.25, per_period=40, degree=2):
    """The gate under a sudden tip traction (0.1 N/m along x at the free end, from rest):
    it vibrates about the static deflection x_st, found by a static solve of the same mesh.
    Returns (times, x - x_st, solver)."""
    load = [Load("bottom", (20.0, 0.0), 0.0)]
    St = StructureSolver(gate(degree, loads=load), (0.0, 0.0), MPI.COMM_WORLD, analysis="static")
    St.solve_static(1)
    x_st = St.probe(TIP, "displacement", "x")
    S = StructureSolver(gate(degree, loads=load, zeta=zeta, integrator=integrator),
                        (0.0, 0.0), MPI.COMM_WORLD)
    dt = 1.0 / f1_euler_bernoulli() / per_period
    st = structure_step(S)
    ts, xs = [0.0], [S.probe(TIP, "displacement", "x")]
    for n in range(int(periods * per_period)):
        st.step(dt, (n + 1) * dt)
        ts.append((n + 1) * dt)
        xs.append(S.probe(TIP, "displacement", "x"))
    return np.array(ts), np.array(xs) - x_st, S


def crossings(t, y):
    """Times of the sign changes of y (linear interpolation)."""
    i = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def extrema(t, y):
    """(times, |values|) of the local extrema of |y|, refined by a parabola through 3 samples."""
    out = []
    a = np.abs(y)
    for i in range(1, len(y) - 1):
        if a[i] >= a[i - 1] and a[i] > a[i + 1]:
            y0, y1, y2 = a[i - 1], a[i], a[i + 1]
            den = y0 - 2 * y1 + y2
            p = 0.5 * (y0 - y2) / den if den else 0.0
            out.append((t[i] + p * (t[1] - t[0]), y1 - 0.25 * (y0 - y2) * p))
    return np.array(out)


@pytest.mark.parametrize("integrator", ["newmark", "wilson"])
def test_first_frequency(integrator):
    """First natural frequency from the tip signal (mean spacing of the zero crossings of
    x - x_st over 3 periods, dt = T/40) vs 1.8751^2/(2 pi) sqrt(E'I/(rho A L^4)) = 13.46 Hz:
    within 2 %.  The eigenvalue of (K0, M) too: within 2 %, and the signal within 1 % of
    it.  Measured: eigen +0.16 %; signal -0.05 % (Newmark), -0.24 % (Wilson)."""
    t, y, S = free_vibration(integrator, 0.0)
    zc = crossings(t, y)
    f_sig = 0.5 / np.mean(np.diff(zc))
    f_eb, f_eig = f1_euler_bernoulli(), S.natural_frequencies[0]
    print(f"{integrator}: signal {f_sig:.4f} Hz, eigen {f_eig:.4f} Hz, Euler-Bernoulli {f_eb:.4f} Hz "
          f"({100 * (f_sig / f_eb - 1):+.2f} %, {100 * (f_eig / f_eb - 1):+.2f} %)")
    assert len(zc) >= 6
    assert abs(f_sig / f_eb - 1) < 0.02
    assert abs(f_eig / f_eb - 1) < 0.02
    assert abs(f_sig / f_eig - 1) < 0.01


def test_rayleigh_damping_log_decrement():
    """zeta = 5 %, Newmark (no numerical damping): the decay rate of the tip amplitude
    (least-squares line through ln|extrema| vs t, omega_n = omega_d/sqrt(1 - zeta^2))
    gives zeta within 3 %: measured 0.0494 (-1.2 %; the higher modes excited by the sudden
    load and Newmark's period elongation), so 2.5x the measured error.  A 10 % change of
    either Rayleigh term moves zeta by ~5 % (mass-proportional x 0.9: 0.0451)."""
    zeta = 0.05
    t, y, S = free_vibration("newmark", zeta)
    ex = extrema(t, y)
    slope = np.polyfit(ex[:, 0], np.log(ex[:, 1]), 1)[0]
    f_d = 0.5 / np.mean(np.diff(crossings(t, y)))
    # slope = -zeta omega_n, omega_d = omega_n sqrt(1 - zeta^2)
    r = -slope / (2 * np.pi * f_d)
    z = r / np.sqrt(1 + r * r)
    b0, b1 = S.rayleigh
    w1, w2 = 2 * np.pi * S.natural_frequencies
    print(f"measured zeta {z:.4f} (asked {zeta}); b0 {b0:.4g}, b1 {b1:.4g}; "
          f"zeta(w1) = {b0 / (2 * w1) + b1 * w1 / 2:.4f}, zeta(w2) = {b0 / (2 * w2) + b1 * w2 / 2:.4f}")
    assert len(ex) >= 5
    assert abs(z / zeta - 1) < 0.03
    assert abs(b0 / (2 * w1) + b1 * w1 / 2 - zeta) < 1e-12
    assert abs(b0 / (2 * w2) + b1 * w2 / 2 - zeta) < 1e-12


def _first_peak(zeta, material="saint_venant_kirchhoff", dt=1.0e-4, t_end=0.06):
    """The gate under a 1.1 kPa pressure on its upstream face, ramped over 0.02 s (about a
    quarter period): largest tip deflection up to t_end (the first peak, near 0.045 s)."""
    load = [Load("left", (1100.0, 0.0), 0.02)]
    S = StructureSolver(gate(loads=load, zeta=zeta, material=material), (0.0, 0.0), MPI.COMM_WORLD)
    peak, st = 0.0, structure_step(S)
    for n in range(int(round(t_end / dt))):
        st.step(dt, (n + 1) * dt)
        peak = max(peak, S.probe(TIP, "displacement", "x"))
    return peak


def test_damping_objective_at_large_rotation():
    """Stiffness-proportional damping must not act on the rotation of a strongly bent gate
    (material.damping_P).  Tip 58 mm (the gate turned by ~45 degrees): the first peak with
    zeta = 2 % is within 1-8 % below the undamped one (a linear oscillator with zeta = 2 % loses
    about pi zeta ~ 6 % per half period, less over the rise to the first peak).  The constant
    b1 K0 v failed this: 29.4 mm against 59.0 mm, a creeping overdamped response."""
    p0 = _first_peak(0.0)
    p2 = _first_peak(0.02)
    print(f"first peak: zeta 0 {p0 * 1e3:.2f} mm, zeta 2 % {p2 * 1e3:.2f} mm, ratio {p2 / p0:.4f}")
    assert p0 > 0.05
    assert 0.92 < p2 / p0 < 0.99


def test_newton_modes_agree():
    """The structure's step keeps K's factorisation across iterations and steps (modified
    Newton, TangentPolicy) and gives the trajectory of full Newton (a fresh tangent every
    iteration), dt = 2e-5 s as in a coupled run, 40 steps, zeta = 2 %, gravity: within 1e-8
    of the amplitude; the modified Newton factorises once."""
    from fsi.coupling.newton import TangentPolicy
    load = [Load("bottom", (20.0, 0.0), 0.0)]
    res = {}
    for mode in ("modified", "full"):
        S = StructureSolver(gate(loads=load, zeta=0.02), (0.0, -9.81), MPI.COMM_WORLD)
        st = structure_step(S)
        if mode == "full":
            st.newton.tangent = TangentPolicy(True)
        xs = []
        for n in range(40):
            st.step(2e-5, (n + 1) * 2e-5)
            xs.append(S.probe(TIP, "displacement", "x"))
        res[mode] = (np.array(xs), st.system.calls["factorisations"])
    a, b = res["modified"][0], res["full"][0]
    print("factorisations", {m: r[1] for m, r in res.items()}, "difference",
          np.max(np.abs(a - b)) / np.max(np.abs(b)))
    assert np.max(np.abs(a - b)) <= 1e-8 * np.max(np.abs(b))
    assert res["modified"][1] == 1 and res["full"][1] > 40


# ----------------------------------------------------------------------------- coupling API
def test_step_parts_and_nodal_forces():
    """A loop over begin_step / assemble / (own MUMPS solve) / apply_increment / end_step,
    with the tip traction given as nodal forces through add_nodal_forces instead of a load,
    reproduces the structure's step (support.factories.structure_step: the coupled Newton on
    no contact rows, newton_tol 1e-12) with the traction load: within 1e-9 of the amplitude.  K_eff has unit
    rows on clamped DOFs and r is zero there."""
    from petsc4py import PETSc
    load = [Load("bottom", (20.0, 0.0), 0.0)]
    A = StructureSolver(gate(loads=load, zeta=0.02, integrator="wilson", tol=1e-12), (0.0, -9.81),
                        MPI.COMM_WORLD)
    B = StructureSolver(gate(zeta=0.02, integrator="wilson"), (0.0, -9.81), MPI.COMM_WORLD)
    f_nodal = A._f_loads[0]                              # consistent nodal forces of the traction
    rows = A._rstart + np.arange(A._nown)
    B.a.x.array[:] = A.a.x.array                         # same initial acceleration (load at t = 0)
    ksp = PETSc.KSP().create(B.comm)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    dt = 1e-3
    st = structure_step(A)
    for n in range(10):
        st.step(dt, (n + 1) * dt)
        B.begin_step(dt, (n + 1) * dt)
        for it in range(20):
            K, r = B.assemble()
            B.add_nodal_forces(r, rows, f_nodal)
            if it == 0:
                bc = B._bc_local
                assert np.all(r.array[bc] == 0.0)
                assert all(K.getValue(int(B._rstart + i), int(B._rstart + i)) == 1.0 for i in bc)
            dU = K.createVecRight()
            ksp.setOperators(K)
            ksp.solve(r, dU)
            B.apply_increment(dU)
            if dU.norm() <= 1e-13 * B.u.vector.norm():
                break
        B.end_step()
    for q in ("displacement", "velocity"):
        a, b = A.probe(TIP, q, "x"), B.probe(TIP, q, "x")
        assert abs(a - b) <= 1e-9 * abs(a), (q, a, b)


def test_surface():
    """The wetted surface of the Q2 gate clamped at the top: all boundary nodes but the 7
    interior nodes of the top edge (129 points, 128 segments), normals (dy, -dx)/l pointing
    out of the rectangle, dofs consistent with the probes after a step."""
    S = StructureSolver(gate(loads=[Load("bottom", (20.0, 0.0), 0.0)]), (0.0, 0.0), MPI.COMM_WORLD)
    structure_step(S).step(2e-3, 2e-3)
    s = S.surface()
    assert s.points.shape == (129, 2) and s.segments.shape == (128, 2)
    assert s.fixed.sum() == 2                                # the two top corners
    d = s.points_ref[s.segments[:, 1]] - s.points_ref[s.segments[:, 0]]
    n = np.stack([d[:, 1], -d[:, 0]], 1) / np.linalg.norm(d, axis=1)[:, None]
    mid = 0.5 * (s.points_ref[s.segments[:, 0]] + s.points_ref[s.segments[:, 1]])
    centre = 0.5 * (np.array(LOWER) + np.array(UPPER))
    assert np.all(np.einsum("ij,ij->i", n, mid - centre) > 0)
    assert np.all(np.abs(np.abs(n).sum(axis=1) - 1) < 1e-12)   # axis-aligned edges
    i = int(np.argmin(np.linalg.norm(s.points_ref - TIP, axis=1)))
    assert np.allclose(s.points_ref[i], TIP)
    ux, uy = S.probe(TIP, "displacement", "x"), S.probe(TIP, "displacement", "y")
    assert np.allclose(s.points[i] - s.points_ref[i], [ux, uy], rtol=1e-12, atol=1e-15)
    assert s.dofs[i, 1] == s.dofs[i, 0] + 1


# ----------------------------------------------------------------------------- state, frames
@pytest.mark.parametrize("integrator", ["newmark", "wilson"])
def test_checkpoint_bitwise(integrator):
    """get_state of the structure and of its step's Newton (the tangent policy's counters and
    the factorised tangent) after 6 steps, set_state into a fresh solver and step, 6 more
    steps: bitwise the same probes as the uninterrupted run (modified Newton included)."""
    load = [Load("bottom", (20.0, 0.0), 0.0)]
    cfg = gate(loads=load, zeta=0.02, integrator=integrator)
    A = StructureSolver(cfg, (0.0, -9.81), MPI.COMM_WORLD)
    sa = structure_step(A)
    dt = 1e-3
    for n in range(6):
        sa.step(dt, (n + 1) * dt)
    state = {k: v.copy() for k, v in A.get_state().items()}
    nstate = {k: v.copy() for k, v in sa.get_state().items()}
    ra = []
    for n in range(6, 12):
        sa.step(dt, (n + 1) * dt)
        ra.append((A.probe(TIP, "displacement", "x"), A.probe(TIP, "velocity", "x")))
    B = StructureSolver(cfg, (0.0, -9.81), MPI.COMM_WORLD)
    B.set_state(state)
    sb = structure_step(B)
    sb.set_state(nstate)
    assert B.steps == 6 and abs(B.t - 6 * dt) < 1e-15
    rb = []
    for n in range(6, 12):
        sb.step(dt, (n + 1) * dt)
        rb.append((B.probe(TIP, "displacement", "x"), B.probe(TIP, "velocity", "x")))
    assert ra == rb


def test_write_frame(tmp_path):
    """Two frames, each its own XDMF file read back by meshio: the points are the deformed
    vertices (points - displacement = reference vertices of the 30x4 grid, to 1e-12 m), at
    the frame's time."""
    import meshio
    S = StructureSolver(gate(loads=[Load("bottom", (2000.0, 0.0), 0.0)]), (0.0, 0.0), MPI.COMM_WORLD)
    S.write_frame(0.0, str(tmp_path), 0)
    structure_step(S).step(5e-3, 5e-3)
    S.write_frame(5e-3, str(tmp_path), 1)
    assert sorted(p.name for p in tmp_path.glob("structure_*.xdmf")) == ["structure_00000.xdmf", "structure_00001.xdmf"]
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "structure_00001.xdmf")) as r:
        pts, _ = r.read_points_cells()
        t, point_data, _ = r.read_data(0)
    assert t == 5e-3
    pts, disp = pts[:, :2], point_data["displacement"][:, :2]
    assert np.max(np.abs(disp)) > 1e-4                        # visibly deformed
    ref = pts - disp
    gx = np.linspace(LOWER[0], UPPER[0], 5)
    gy = np.linspace(LOWER[1], UPPER[1], 31)
    assert np.all(np.min(np.abs(ref[:, :1] - gx[None, :]), axis=1) < 1e-12)
    assert np.all(np.min(np.abs(ref[:, 1:] - gy[None, :]), axis=1) < 1e-12)
    ux = S.probe(TIP, "displacement", "x")
    i = int(np.argmin(np.linalg.norm(ref - TIP, axis=1)))
    assert abs(disp[i, 0] - ux) < 1e-12


# ----------------------------------------------------------------------------- mesh files
GEO = """// the Antoci gate, 30 x 4 structured quads{extra}
Point(1) = {{0.1, 0, 0}}; Point(2) = {{0.105, 0, 0}}; Point(3) = {{0.105, 0.079, 0}}; Point(4) = {{0.1, 0.079, 0}};
Line(1) = {{1, 2}}; Line(2) = {{2, 3}}; Line(3) = {{3, 4}}; Line(4) = {{4, 1}};
Curve Loop(1) = {{1, 2, 3, 4}}; Plane Surface(1) = {{1}};
Transfinite Curve{{1, 3}} = 5; Transfinite Curve{{2, 4}} = 31;
Transfinite Surface{{1}}; {recombine}
{groups}
"""


def test_mesh_file_named_groups_and_bounding_box(tmp_path):
    """The repository's meshes/antoci_gate.geo (named physical curves) and the same
    geometry without any physical group (edges by bounding box) give the natural
    frequencies of the built-in rectangle to 1e-9."""
    f_rect = StructureSolver(gate(), (0, 0), MPI.COMM_WORLD).natural_frequencies
    plain = tmp_path / "plain.geo"
    plain.write_text(GEO.format(extra="", recombine="Recombine Surface{1};", groups=""))
    for path in (str(REPO / "meshes" / "antoci_gate.geo"), str(plain)):
        S = StructureSolver(gate(mesh=path), (0, 0), MPI.COMM_WORLD)
        assert np.allclose(S.natural_frequencies, f_rect, rtol=1e-9, atol=0), path
        assert S.surface().points.shape == (129, 2)


def test_eigen_backends_and_free_body():
    """SLEPc and scipy give the same frequencies (1e-9); without clamps the three rigid-body
    modes are skipped: the first elastic frequency of the free-free gate is within 3 % of
    Euler-Bernoulli's 4.7300^2/(2 pi) sqrt(E'I/(rho A L^4)) (measured -1.5 %: shear)."""
    fs = {m: StructureSolver(gate(), (0, 0), MPI.COMM_WORLD, eigen_method=m).natural_frequencies
          for m in ("slepc", "scipy")}
    assert np.allclose(fs["slepc"], fs["scipy"], rtol=1e-9, atol=0)
    f_free = StructureSolver(gate(clamped=()), (0, 0), MPI.COMM_WORLD).natural_frequencies
    f_eb = 4.7300 ** 2 / (2 * np.pi) * np.sqrt(EI / (RHO * H * L ** 4))
    print("free-free", f_free, "Euler-Bernoulli", f_eb)
    assert abs(f_free[0] / f_eb - 1) < 0.03


def test_mesh_file_without_quads_is_rejected(tmp_path):
    """A .geo that meshes into triangles -> CaseError naming structure.geometry.mesh."""
    tri = tmp_path / "tri.geo"
    tri.write_text(GEO.format(extra="", recombine="", groups=""))
    with pytest.raises(CaseError) as err:
        StructureSolver(gate(mesh=str(tri)), (0, 0), MPI.COMM_WORLD)
    assert "structure.geometry.mesh" in str(err.value) and "quadrilaterals" in str(err.value)


# ----------------------------------------------------------------------------- MPI
MPI_SCRIPT = """
import sys, numpy as np
from mpi4py import MPI
from fsi.case import Geometry, Load, StructureConfig
from fsi.coupling.structure_step import StructureStep
from fsi.structure.solver import StructureSolver
out = sys.argv[1]
rows = []
for integ in ("newmark", "wilson"):
    cfg = StructureConfig(material="saint_venant_kirchhoff", density=1100.0, youngs_modulus=10e6,
        poisson_ratio=0.4, damping_ratio=0.02, integrator=integ, wilson_theta=1.4, newton_tol=1e-9,
        newton_max_iter=25, geometry=Geometry((0.1, 0.0), (0.105, 0.079), (4, 30), 2, ("top",), None),
        loads=[Load("bottom", (50.0, 0.0), 0.002), Load("right", (0.0, 5.0), 0.0)])
    S = StructureSolver(cfg, (0.0, -9.81), MPI.COMM_WORLD)
    st = StructureStep(S, S.comm, cfg.newton_tol, cfg.newton_max_iter)
    for n in range(15):
        st.step(1e-3, (n + 1) * 1e-3)
        rows.append([S.probe(p, q, c) for p in ((0.1025, 0.0), (0.1, 0.04), (0.105, 0.07))
                     for q in ("displacement", "velocity") for c in ("x", "y")])
    rows.append(list(S.natural_frequencies) + [0.0] * 10)
St = StructureSolver(cfg, (0.0, -9.81), MPI.COMM_WORLD, analysis="static")
St.solve_static(2)
rows.append([St.probe((0.1025, 0.0), "displacement", c) for c in ("x", "y")] + [0.0] * 10)
s = St.surface()
if MPI.COMM_WORLD.rank == 0:
    np.save(out, np.array(rows))
    np.save(out + ".surf.npy", s.points)
"""


@pytest.mark.mpi
def test_mpi_two_ranks_same_probes(tmp_path):
    """The same script under mpirun -n 1 and -n 2 (Newmark and Wilson, 15 dynamic steps
    with damping, gravity, a ramped and a sudden traction; a static solve): every probe
    series equal to 1e-8 of its largest magnitude; surface points to 1e-12 m."""
    script = tmp_path / "mpi_structure.py"
    script.write_text(textwrap.dedent(MPI_SCRIPT))
    env = dict(os.environ, PYTHONPATH=str(REPO), OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
    res = {}
    for n in (1, 2):
        out = str(tmp_path / f"probes_{n}.npy")
        p = subprocess.run(["mpirun", "-n", str(n), "--oversubscribe", sys.executable, str(script), out],
                           capture_output=True, text=True, env=env, timeout=300)
        assert p.returncode == 0, "\n".join(l for l in (p.stdout + p.stderr).splitlines() if not l.startswith("INFO"))[-3000:]
        res[n] = (np.load(out), np.load(out + ".surf.npy"))
    a, b = res[1][0], res[2][0]
    scale = np.maximum(np.max(np.abs(a), axis=0), 1e-300)
    rel = np.max(np.abs(a - b), axis=0) / scale
    print("max relative difference per probe column:", rel)
    assert np.all(rel <= 1e-8)
    pa, pb = res[1][1], res[2][1]
    assert pa.shape == pb.shape
    # point numbering may differ between partitions: compare as sorted sets
    sa = pa[np.lexsort(pa.T[::-1])]
    sb = pb[np.lexsort(pb.T[::-1])]
    assert np.max(np.abs(sa - sb)) < 1e-12
