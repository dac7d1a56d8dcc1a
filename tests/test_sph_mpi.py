"""1 rank vs 2 ranks (MPI slabs, halos, migration, rebalancing) on a small dam break.

The same script runs under ``mpirun -n 1`` and ``-n 2``: a = 0.05 m column, dx = a/20 (800
particles), 0.08 s (~1900 steps, the front runs to Z ~ 2, particles cross the slab cut and the
cuts are rebalanced).  Summation order differs between the runs (different source order in each
rank's cell list), so agreement is to rounding amplified by the flow, not bitwise.  Tolerances:
surge front Z within 0.5 % (of Z ~ 2), water level at x = a/2 within dx/2, pressure probe at
(a/4, dx) within 1 % of rho0 g 2a, kinetic energy within 1 %, same particle count.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

SCRIPT = r'''
import json, sys, warnings
import numpy as np
from mpi4py import MPI
from fsi.case import Block, FluidConfig, Probe, Wall
from fsi.sph.solver import FluidSolver
comm = MPI.COMM_WORLD
a = 0.05; dx = a / 20
f = FluidConfig(density=1000.0, sound_speed=20.0, spacing=dx, smoothing_ratio=1.3, gamma=7.0,
                alpha=1.0, beta=0.2, xsph=0.05, blocks=[Block((0.0, 0.0), (a, 2 * a))])
walls = [Wall([(0.0, 3 * a), (0.0, 0.0), (5 * a, 0.0), (5 * a, 3 * a)])]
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


def _run(tmp_path, n):
    script = tmp_path / "mpi_dam.py"
    script.write_text(SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(REPO), OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
    cmd = ["mpirun", "-n", str(n), "--oversubscribe", sys.executable, str(script)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


@pytest.mark.mpi
def test_one_rank_vs_two_ranks(tmp_path):
    r1 = _run(tmp_path, 1)
    r2 = _run(tmp_path, 2)
    print(r1, r2, sep="\n")
    assert r1["n"] == r2["n"] == 800
    assert min(r2["nlocal"]) > 0.3 * r2["n"]                 # both ranks carry work
    assert abs(r1["front"] - r2["front"]) < 0.005 * r1["front"], (r1, r2)
    assert abs(r1["level"] - r2["level"]) < 0.5 * 0.05 / 20, (r1, r2)
    assert abs(r1["p"] - r2["p"]) < 0.01 * 1000 * 9.81 * 0.1, (r1, r2)
    assert abs(r1["ke"] - r2["ke"]) < 0.01 * r1["ke"], (r1, r2)
    assert r1["front"] > 1.5                                   # the flow did develop
