"""1 rank vs 2 and 3 ranks (MPI slabs, halos, migration, rebalancing) on a small dam break.

The same script runs under ``mpirun -n 1``, ``-n 2`` and ``-n 3``: a = 0.05 m column, dx = a/20 (800
particles), 0.08 s (~1900 steps, the front runs to Z ~ 2, particles cross the slab cut and the
cuts are rebalanced).  Summation order differs between the runs (different source order in each
rank's cell list), so agreement is to rounding amplified by the flow, not bitwise: measured
relative differences to 1 rank (2 / 3 ranks) front 9e-16 / 9e-16, level 3e-16 / 3e-16, kinetic
energy 1.2e-14 / 7.9e-15, pressure probe 5.1e-13 / 1.2e-12.  Asserted: 1e-13 on the front, the
level and the kinetic energy, 1e-11 on the pressure (~10x the largest), same particle count,
every rank carrying work.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

SCRIPT = r'''
import json, sys, warnings
import numpy as np
from mpi4py import MPI
from fsi.case import Probe
from fsi.sph.solver import FluidSolver
from support.factories import fluid_config, tank
comm = MPI.COMM_WORLD
a = 0.05; dx = a / 20
f = fluid_config(dx, [((0.0, 0.0), (a, 2 * a))], 20.0, "paper", integrator=sys.argv[1], wall_pressure=sys.argv[2])
walls = tank(5 * a, 3 * a)
F = FluidSolver(f, walls, (0.0, -9.81), comm, threads=1)
dt = 2.0e-5
moved = 0
for k in range(int(round(0.08 / dt))):
    F.step(dt)
(x,) = F.gather("x")
out = dict(n=int(x.shape[0]), front=float(x[:, 0].max() + dx / 2) / a,
           level=F.probe(Probe("l", "water_level", (a / 2,), "x")),
           p=F.probe(Probe("p", "pressure", (a / 4, dx), "x")), ke=F.kinetic_energy(),
           nlocal=comm.allgather(int(F.x.shape[0])), cuts=[float(c) for c in F.decomp.cuts[1:-1]])
if comm.Get_rank() == 0:
    print("RESULT " + json.dumps(out))
'''


def _run(tmp_path, n, integrator="leapfrog", wall_pressure="mirror"):
    script = tmp_path / "mpi_dam.py"
    script.write_text(SCRIPT)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(REPO / "tests")]), OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
    cmd = ["mpirun", "-n", str(n), "--oversubscribe", sys.executable, str(script), integrator, wall_pressure]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


@pytest.mark.mpi
@pytest.mark.parametrize("integrator, wall_pressure", [
    pytest.param("leapfrog", "mirror", marks=pytest.mark.slow),       # the paper's scheme
    pytest.param("verlet", "hydrostatic", marks=pytest.mark.slow)])   # the default model (21-29 s)
def test_one_rank_vs_two_and_three_ranks(tmp_path, integrator, wall_pressure):
    """With the verlet scheme the halo's and the images' densities are brought to rho^{n+1}
    between its two passes (FluidSolver._density_pass): a halo left at rho^n differs from 1
    rank at the first step the slabs meet."""
    r1 = _run(tmp_path, 1, integrator, wall_pressure)
    assert r1["n"] == 800 and r1["front"] > 1.5                # the flow did develop
    for n in (2, 3):
        rn = _run(tmp_path, n, integrator, wall_pressure)
        print(r1, rn, sep="\n")
        assert rn["n"] == 800
        assert min(rn["nlocal"]) > 0.2 * rn["n"]               # every rank carries work
        for k, tol in (("front", 1e-13), ("level", 1e-13), ("ke", 1e-13), ("p", 1e-11)):
            assert abs(r1[k] - rn[k]) < tol * abs(r1[k]), (k, r1[k], rn[k])
