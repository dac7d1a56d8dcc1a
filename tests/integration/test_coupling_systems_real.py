"""The coupled systems on the real structure (dolfinx plate) and the real fluid (fsi.sph):
the serial Woodbury solve (K factorised when refreshed, modified Newton) against the nested
MatNest -> AIJ -> MUMPS saddle point (full Newton) and the condensed solve."""
from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI

pytest.importorskip("dolfinx")
from support.scenes import IMPACT_PLATE, simulation  # noqa: E402

from fsi.coupling.coupler import Coupler  # noqa: E402

def _run(tmp_path, method):
    sim = simulation(tmp_path, IMPACT_PLATE, method)
    case = sim.case
    sim.coupler = Coupler(case.coupling, sim.structure, sim.fluid, MPI.COMM_WORLD, sim.dt,
                          gravity=case.gravity, method=method, structure_comm=sim.structure.comm)
    sim.fluid.v[:, 1] = -1.0
    x0 = sim.fluid.x.copy()
    contacts = 0
    while sim.t < case.run.end_time - 1e-12:
        sim.step()
        contacts = max(contacts, sim.coupler.report.contacts)
    return sim, x0, contacts


def test_woodbury_and_nest_agree_on_the_real_plate(tmp_path):
    """A 10 × 6 mm block at 1 m/s onto the clamped–clamped plate (8 × 2 Q2, SVK, ζ = 2 %),
    333 steps: Woodbury (modified Newton on a kept factorisation, contacts by the Woodbury
    identity), nest (MatNest → AIJ → MUMPS, full Newton) and condensed give the same
    structure displacement and particle displacements.  Both Newtons stop at 1e-8 of the
    force scale (or an increment 1e-9 of the displacement), so they agree to that effect:
    measured nest vs condensed 3.6e-13 (round-off), Woodbury vs nest 2.8e-10 to 9.7e-10 of the
    largest displacement over three runs (the refresh policy is timed); asserted at 3e-12 and
    5e-9.  No particle inside the plate (fsi.penetration)."""
    res = {m: _run(tmp_path, m) for m in ("woodbury", "nest", "condensed")}
    u = {m: r[0].structure.u.x.array.copy() for m, r in res.items()}
    dx = {m: r[0].fluid.x - r[1] for m, r in res.items()}
    scale = np.abs(u["nest"]).max()
    assert scale > 1e-5 and min(r[2] for r in res.values()) >= 10      # a real impact
    d_nc = max(np.abs(u["nest"] - u["condensed"]).max(), np.abs(dx["nest"] - dx["condensed"]).max()) / scale
    d_wn = max(np.abs(u["woodbury"] - u["nest"]).max(), np.abs(dx["woodbury"] - dx["nest"]).max()) / scale
    print(f"nest vs condensed {d_nc:.2e}, woodbury vs nest {d_wn:.2e} of {scale:.3e} m")
    assert d_nc < 3e-12, d_nc
    assert d_wn < 5e-9, d_wn
    for sim, _, _ in res.values():
        assert sim.boundary_penetration == 0.0
