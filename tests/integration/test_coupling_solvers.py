"""Coupling integration tests against the real solvers (fsi.sph + fsi.structure through
fsi.simulation.Simulation / ``python -m fsi.run``), issue 3, and the coupled-system paths
against each other (issue 13).

* impact of a fluid block on a clamped plate and on a free plate (gravity off): momentum;
* water at rest on a clamped–clamped plate: deflection vs Euler–Bernoulli (plane strain);
* Antoci gate at 4 mm spacing (and a gate one spacing thick): max_penetration = 0;
* 1 rank vs 2 ranks.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from conftest import CASES, run_fsi
from support.fakes import Cfg, FakeFluid, membrane, particle_block
from support.scenes import IMPACT, simulation

pytest.importorskip("dolfinx")
from fsi import case as fcase  # noqa: E402
from fsi.hydrostatics import gate_load as hydrostatic_gate_load  # noqa: E402


def _structure_momentum(S):
    """∫ρ v dX = Σ over x (y) DOFs of (M v), M the consistent mass (DOFs blocked x, y)."""
    v = S.M.createVecRight()
    n = v.getLocalSize()
    v.setArray(S.v.x.array[:n])
    mv = S.M.createVecLeft()
    S.M.mult(v, mv)
    a = mv.getArray(readonly=True)
    return np.array([a[0::2].sum(), a[1::2].sum()])


def _throw(sim, velocity=(0.2, -1.0)):
    sim.fluid.v[:, 0], sim.fluid.v[:, 1] = velocity


@pytest.mark.parametrize("clamped", ["clamped", "free"])
def test_block_thrown_at_plate_momentum_balance(tmp_path, clamped):
    """A 10 × 6 mm block (60 particles at 1 mm) thrown at (0.2, −1) m/s onto a plate
    0.04 × 0.004 m (8 × 2 Q2, E = 2 MPa), gravity and damping off, no walls.

    Measured (SPH forces are pairwise, so only the contact changes the fluid's momentum):
    ΔP_f(t) = Σ m_p v_p(t) − Σ m_p v_p(0) over all particles, from the fluid's arrays, and
    I_s(t) = Σ_steps of the impulse the contact gives the structure (the step report, Δt × the
    contact nodal forces summed over x / y DOFs, including the share a clamped node passes
    to its support).  Balance: |ΔP_f + I_s| ≤ 1e-10 max|I_s| at every step.

    Free plate (no clamp): the total momentum is conserved.  Newmark (γ = 1/2) integrates
    the structure's momentum with the trapezoidal rule of the contact force, the fluid gets
    each step's impulse at once, so P_f + P_s + I_last/2 = P(0) exactly (I_last the last
    step's impulse); checked to 1e-10 of the block's momentum at every step, and the plate
    gained momentum.  Both: max_penetration = 0 at every step, and contact happened."""
    clamp = '["left", "right"]' if clamped == "clamped" else "[]"
    sim = simulation(tmp_path, IMPACT.format(clamped=clamp))
    F, S, C = sim.fluid, sim.structure, sim.coupler
    _throw(sim)
    m = np.broadcast_to(F.m, (len(F.x),))
    P0f = (m[:, None] * F.v).sum(0)
    P0 = P0f + _structure_momentum(S)
    scale = np.abs(P0).max()
    I_s = np.zeros(2)
    worst_bal = worst_tot = 0.0
    cmax = 0
    while sim.t < sim.case.run.end_time - 1e-12:
        sim.step()
        st = C.report
        assert st.penetration == 0.0
        imp = np.asarray(st.impulse)
        I_s += imp
        dPf = (m[:, None] * F.v).sum(0) - P0f
        worst_bal = max(worst_bal, np.abs(dPf + I_s).max())
        if clamped == "free":
            Pt = (m[:, None] * F.v).sum(0) + _structure_momentum(S) + 0.5 * imp
            worst_tot = max(worst_tot, np.abs(Pt - P0).max() / scale)
        cmax = max(cmax, st.contacts)
    assert cmax >= 10 and np.abs(I_s[1]) > 0.05 * scale     # a real impact
    assert worst_bal <= 1e-10 * np.abs(I_s).max(), worst_bal / np.abs(I_s).max()
    if clamped == "free":
        assert worst_tot < 1e-10, worst_tot
        assert _structure_momentum(S)[1] < -0.05 * scale
    assert sim.boundary_penetration == 0.0


PLATE = """
[run]
end_time = 0.06
dt = 2.5e-5
output_every = 0.001
[gravity]
g = [0.0, -9.81]
[fluid]
density = 1000.0
sound_speed = 10.0
spacing = 0.001
smoothing_ratio = 1.3
viscosity = { alpha = 0.5, beta = 0.0 }
xsph = 0.05
[[fluid.block]]
lower = [0.0, 0.0]
upper = [0.04, 0.01]
[[wall]]
points = [[0.0, 0.03], [0.0, 0.0]]
[[wall]]
points = [[0.04, 0.0], [0.04, 0.03]]
[structure]
material = "saint_venant_kirchhoff"
density = 1000.0
youngs_modulus = 1.45e8
poisson_ratio = 0.4
damping_ratio = 0.9
[structure.geometry]
lower = [0.0, -0.001]
upper = [0.04, 0.0]
cells = [20, 2]
degree = 2
clamped = ["left", "right"]
[coupling]
[[probe]]
name = "mid"
quantity = "displacement"
point = [0.02, -0.0005]
component = "y"
"""


def test_water_on_clamped_plate_deflection(tmp_path):
    """Water 10 mm deep (1 mm spacing, 400 particles) at rest between two free-slip walls on
    a plate L = 0.04 m, h = 1 mm (L/h = 40: shear adds ~0.8 % to the bending deflection),
    clamped at both ends, E = 145 MPa, ν = 0.4, ρ_s = 1000 kg/m³, ζ = 0.9 (Rayleigh).
    Reference: clamped–clamped Euler–Bernoulli beam under the water's weight plus its own,
    w = q L⁴ / (384 E' I), q = g (ρ H + ρ_s h), E' = E/(1 − ν²), I = h³/12 (w/h = 0.05:
    geometrically linear).  Measured: mid-span mid-plane deflection averaged over
    t ∈ [0.042, 0.06] s, 1.5 periods of the wet first mode (≈ 12 ms; Rayleigh damping acts on
    the plate's mass only, so the water-loaded mode decays slowly: its remaining swing there,
    max − min, must be below 5 % of w); the mean within 5 % of w (measured: −2.0 %)."""
    text = PLATE
    path = tmp_path / "plate.toml"
    path.write_text(text)
    out = tmp_path / "out"
    res = run_fsi([path, "--out", out], timeout=300)
    assert res.returncode == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["max_penetration"] == 0.0
    d = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1)
    late = d[d[:, 0] >= 0.042 - 1e-9, 1]
    c = fcase.load(str(path), [])
    st = c.structure
    L = st.geometry.upper[0] - st.geometry.lower[0]
    h = st.geometry.upper[1] - st.geometry.lower[1]
    H = c.fluid.blocks[0].upper[1] - c.fluid.blocks[0].lower[1]
    g = 9.81
    q = g * (c.fluid.density * H + st.density * h)
    E1 = st.youngs_modulus / (1.0 - st.poisson_ratio ** 2)
    w = q * L ** 4 / (384.0 * E1 * h ** 3 / 12.0)
    assert np.ptp(late) < 0.05 * w, np.ptp(late) / w
    err = abs(-late.mean() - w) / w
    assert err < 0.05, (late.mean(), w, err)


def _run_gate(out, sets):
    """``python -m fsi.run cases/antoci_gate.toml --out out --set ...``; returns out."""
    args = [CASES / "antoci_gate.toml", "--out", out]
    for s_ in sets:
        args += ["--set", s_]
    res = run_fsi(args, timeout=600)
    assert res.returncode == 0, res.stderr
    return out


def _antoci(tmp_path, name, extra, nprocs=1):
    out = tmp_path / name
    sets = ["fluid.spacing=0.004", "structure.geometry.cells=[2,15]", "run.dt=2e-5",
            "run.output_every=0.002"] + extra
    args = [CASES / "antoci_gate_gap.toml", "--out", out]
    for s_ in sets:
        args += ["--set", s_]
    res = run_fsi(args, nprocs=nprocs, timeout=600)
    assert res.returncode == 0, res.stderr
    return out, json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("gate", ["5mm", "one_spacing"])
@pytest.mark.slow
def test_antoci_coarse_no_penetration(tmp_path, gate):
    """Antoci gate (2 mm gap) at 4 mm spacing to t = 0.12 s (the gate bends ~40 mm), and
    the same with a gate one particle spacing (4 mm) thick: no particle ever inside the
    true deformed surface (max_penetration = 0, checked after every step), the run
    finishes, and the gate did bend (tip x > 20 mm)."""
    extra = ["run.end_time=0.12"]
    if gate == "one_spacing":
        extra += ["structure.geometry.upper=[0.104, 0.081]", "structure.geometry.cells=[1,15]"]
    out, s = _antoci(tmp_path, gate, extra)
    assert s["status"] == "ok", s.get("error")
    assert s["max_penetration"] == 0.0
    d = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1)
    assert d[:, 1].max() > 0.02


@pytest.mark.slow
def test_rigid_gate_carries_the_hydrostatic_load(tmp_path):
    """The Antoci column (no gap) at rest against the gate made stiff (E = 1 GPa) at 4 mm:
    the fluid_force and fluid_moment probes averaged over 0.1–0.2 s are the hydrostatic force
    ρg(HL − L²/2) and its moment about the clamp ρg(HL²/2 − L³/6) for the measured upstream
    level H, L = 0.079 m, within 3 %, and the lever arm M/F within 2 % (measured 0.989, 0.996,
    1.007; the kernel truncated at the gate).  The load starts at once: the first column,
    laid out half a spacing from the gate, rests on it (Coupler.rest_fluid_on_surface), so
    the load is non-zero from the first output (1 ms) and peaks below 1.8 × the hydrostatic
    one (measured 1.50).  Without the resting the column first falls into the gap: no load
    for 11 ms, then 2.75 ×, and 0.971 / 0.980 over 0.1–0.2 s."""
    out = _run_gate(tmp_path / "rigid", ["fluid.spacing=0.004", "run.dt=4e-5", "structure.geometry.cells=[1,8]",
                                         "structure.youngs_modulus=1e9", "run.end_time=0.2"])
    a = np.genfromtxt(out / "probes.csv", delimiter=",", names=True)
    t, F, M, H = a["time"], a["load_x"], a["load_moment"], a["water_level"]
    w = t > 0.1
    Fh, Mh = hydrostatic_gate_load(float(H[w].mean()))
    Fm, Mm = F[w].mean(), M[w].mean()
    Fh0 = hydrostatic_gate_load(float(H[0]))[0]
    first = t[np.argmax(F > 0.01 * Fh0)]
    peak = F[t < 0.04].max() / Fh0
    print(f"stiff gate at 4 mm: F/Fh {Fm / Fh:.4f}, M/Mh {Mm / Mh:.4f}, lever {Mm / Fm / (Mh / Fh):.4f}, "
          f"first load at {first * 1e3:.1f} ms, peak {peak:.2f}")
    assert abs(Fm / Fh - 1) < 0.03 and abs(Mm / Mh - 1) < 0.03
    assert abs(Mm / Fm / (Mh / Fh) - 1) < 0.02
    assert first <= 0.0011 and peak < 1.8
    assert np.abs(a["tip_x"]).max() < 2.5e-3        # stiff: 0.8 mm at most (the 10 MPa gate: 40 mm)


@pytest.fixture(scope="module")
def antoci_one_rank(tmp_path_factory):
    """The one-rank reference run of test_antoci_one_rank_vs_two, run once for its partitions."""
    return _antoci(tmp_path_factory.mktemp("antoci"), "one", ["run.end_time=0.03"], 1)


@pytest.mark.slow
@pytest.mark.parametrize("partition", ["replicated", "distributed"])
def test_antoci_one_rank_vs_two(tmp_path, partition, antoci_one_rank):
    """The Antoci gate at 4 mm to t = 0.03 s on 1 rank (Woodbury system) and 2 ranks
    (particles of both ranks touch the gate), the structure replicated on each rank (the
    same Woodbury system on both, contacts gathered) or distributed (condensed system,
    MUMPS): tip x and y agree within 1e-8 of the tip x excursion (measured 2e-11 distributed:
    round-off of the SPH sums and the two Newton variants, both converged to 1e-8 of the
    force scale), max_penetration = 0 on both."""
    o1, s1 = antoci_one_rank
    o2, s2 = _antoci(tmp_path, "two", ["run.end_time=0.03", "run.checkpoint_every=500",
                                       f"coupling.structure_partition=\"{partition}\""], 2)
    assert s2["ranks"] == 2 and s1["status"] == s2["status"] == "ok"
    assert s1["max_penetration"] == 0.0 and s2["max_penetration"] == 0.0
    d1 = np.loadtxt(o1 / "probes.csv", delimiter=",", skiprows=1)
    d2 = np.loadtxt(o2 / "probes.csv", delimiter=",", skiprows=1)
    assert d1.shape == d2.shape
    scale = np.abs(d1[:, 1]).max()
    assert scale > 2e-3
    diff = np.abs(d1[:, 1:3] - d2[:, 1:3]).max()
    print(f"{partition}: max tip difference 1 vs 2 ranks {diff / scale:.2e} of the excursion")
    assert diff < 1e-8 * scale, diff / scale
    # the load on the gate (the contacts of both ranks): the same to 1e-6 of its largest value
    lo = np.abs(d1[:, 4:6] - d2[:, 4:6]).max(axis=0) / np.abs(d1[:, 4:6]).max(axis=0)
    print(f"{partition}: load x / moment difference {lo[0]:.2e} / {lo[1]:.2e} of their largest")
    assert np.abs(d1[:, 4]).max() > 10.0 and np.all(lo < 1e-6), lo
    if partition == "replicated":
        # the two copies of the structure stay bitwise the same (checkpoint at step 1500)
        c0, c1 = (np.load(o2 / "checkpoint" / f"rank000{r}.npz") for r in (0, 1))
        keys = [k for k in c0.files if k.startswith("structure/")]
        assert keys
        for k in keys:
            assert np.array_equal(c0[k], c1[k]), k
        assert s2["momentum_imbalance"] < 1e-11


# ---------------------------------------------------------------- the coupled-system paths
def _one_system(friction: bool, release: bool):
    """A membrane stand-in (nonlinear ground springs) with particles in its contact layer at
    the state of a real step: the coupler's detection gives the rows, the structure its K and
    r at the predictor.  Returns (S, rows, K, r, the active Rows)."""
    from fsi.coupling import friction as fr
    from fsi.coupling.coupler import Coupler
    from fsi.coupling.system import Rows
    comm = MPI.COMM_SELF
    S = membrane(comm, k3=2e18)
    x = particle_block(0.02, 0.08, -0.0001, 0.0004, 2.5e-4)
    F = FakeFluid(comm, x, np.tile([0.1, -1.0], (len(x), 1)), 1000.0 * 2.5e-4 ** 2)
    dt = 2e-5
    C = Coupler(Cfg(layer_depth=4e-4), S, F, comm, dt, v_max=2.0, method="nest")
    S.begin_step(dt, dt)
    surf = S.surface()
    rows = C._detect(surf, dt).rows
    K, r = S.assemble()
    rng = np.random.default_rng(1)
    act = np.flatnonzero(rng.random(len(rows)) > (0.3 if release else -1.0))
    w = rows.n
    if friction:
        w = fr.direction(rows.n, rows.t, np.full(len(rows), 0.3), rng.normal(size=len(rows)))
    ws = rows.force_coefficients(w)
    uacc = 1e-6 * rng.normal(size=(len(rows), 2))            # as in a later Newton iteration
    UaccD = 1e-6 * rng.normal(size=(len(rows), 4))
    r_p = -rows.mu[:, None] * uacc
    r_l = -rows.target + np.einsum("ij,ij->i", rows.n, uacc) - np.einsum("ij,ij->i", rows.cs, UaccD)
    arows = Rows(act, rows.dofs[act], rows.cs[act], ws[act], rows.n[act], w[act], rows.mu[act], r_p[act],
                 r_l[act], 0, len(act))
    return S, rows, K, r, arows


@pytest.mark.parametrize("friction, release", [(False, False), (True, True)])
def test_coupled_system_paths_agree(friction, release):
    """One solve of Eq. 14 for a membrane with ~100 particles in its layer (all contacts
    active, or a third released and friction on, an unsymmetric system): the default path
    (Woodbury on K's MUMPS factorisation), Woodbury on PETSc's LU and on SuperLU, the
    condensed system (MUMPS, PETSc's LU) and the MatNest saddle point give the same λ, δu_p
    and δU: to 1e-14 of their largest values (measured ≤ 8.4e-16, the round-off of
    differently ordered eliminations; the issue asks 1e-9); the MatNest operator of Eq. 14
    (system.nest_operator) applied to each solution gives its right-hand side to 5e-12 of
    that right-hand side's largest entry (measured ≤ 5.8e-13: the particle block μ = 2m/Δt²
    ~ 1e8 multiplies increments of 1e-6 m)."""
    from fsi.coupling.system import make_system, nest_operator
    S, rows, K, r, act = _one_system(friction, release)
    assert len(act) > 50
    wet = S.surface().dofs.ravel()
    sols = {}
    for method, factor in [("woodbury", "mumps"), ("woodbury", "petsc"), ("woodbury", "superlu"),
                           ("condensed", "mumps"), ("condensed", "petsc"), ("nest", "mumps")]:
        system = make_system(MPI.COMM_SELF, method, factor, wet)
        system.begin_step(rows)
        system.factor(K)
        system.residual(r)
        sol = system.solve(act)
        dU, dU_all = system.increment()
        sols[method, factor] = (sol.lam.copy(), sol.dup.copy(), np.array(dU_all), sol.dU_rows.copy())
    ref = sols["nest", "mumps"]
    scale = [np.abs(a).max() for a in ref]
    assert scale[0] > 0 and scale[2] > 0
    for key, sol in sols.items():
        err = [np.abs(a - b).max() / s for a, b, s in zip(sol, ref, scale)]
        print(key, " ".join(f"{e:.1e}" for e in err))
        assert max(err) < 1e-14, (key, err)
    # each solution satisfies the MatNest form of Eq. 14
    nest, blocks = nest_operator(K, act, MPI.COMM_SELF)
    isr = nest.getNestISs()[0]
    A = nest.convert("aij", out=PETSc.Mat())
    b = np.empty(A.getSize()[0])
    b[isr[0].getIndices()] = r.getArray(readonly=True)
    b[isr[1].getIndices()] = act.r_p.ravel()
    b[isr[2].getIndices()] = act.r_l
    for key, (lam, dup, dU_all, _) in sols.items():
        x = np.empty_like(b)
        x[isr[0].getIndices()], x[isr[1].getIndices()], x[isr[2].getIndices()] = dU_all, dup.ravel(), lam
        xv, yv = A.createVecs()
        xv.setArray(x)
        A.mult(xv, yv)
        res = np.abs(yv.getArray() - b).max() / np.abs(b).max()
        print(key, f"MatNest residual {res:.1e}")
        assert res < 5e-12, (key, res)


def test_steel_gate_converges_and_the_wall_time_is_accounted(tmp_path):
    """The Antoci gate made of steel (E = 200 GPa, 1 × 8 Q2 at 4 mm, dt = 1e-5 s) for 1000
    steps: the coupled Newton stops at the residual's round-off floor (newton.StoppingTest):
    at most 4 iterations per step on average and no step at the 25-iteration cap (measured
    2.0 and none; without the floor the first step and 7 of 20 000 to 0.2 s reach the cap).
    The run's labelled phases (summary.json phases_seconds) add up to its wall time within
    5 % (measured 2.3 %: the loop's own statements)."""
    out = _run_gate(tmp_path / "steel", ["fluid.spacing=0.004", "structure.geometry.cells=[1,8]",
                                         "structure.youngs_modulus=2e11", "run.dt=1e-5", "run.end_time=0.01",
                                         "run.threads=1"])
    s = json.loads((out / "summary.json").read_text())
    print(f"steel: {s['newton_iterations_per_step']:.2f} iterations per step, {s['newton_capped_steps']} capped; "
          f"unaccounted {s['unaccounted_seconds'] / s['wall_seconds']:.3f} of the wall")
    assert s["status"] == "ok" and s["steps"] == 1000
    assert s["newton_iterations_per_step"] <= 4.0 and s["newton_capped_steps"] == 0
    assert abs(s["unaccounted_seconds"]) <= 0.05 * s["wall_seconds"]
    assert abs(sum(s["phases_seconds"].values()) + s["unaccounted_seconds"] - s["wall_seconds"]) < 1e-6
