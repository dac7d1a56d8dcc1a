"""Cost of the coupled step: the Antoci case run side by side, and one step without solvers.

    /usr/bin/python3 -m fsi.coupling.bench antoci [--end-time 0.4] [--out DIR]
    /usr/bin/python3 -m fsi.coupling.bench step [--method auto|woodbury|condensed|nest] [--depth 1e-3]

``antoci`` runs cases/antoci_gate.toml (1 mm, dt 0.01 ms) one after another on one core
(``run.threads = 1``), one rank with two threads, two ranks, and the same fluid with the gate
replaced by a rigid wall (fluid only; the case's tree without [structure] and [coupling], the
wall above the gate taken down to the floor) on one core and two ranks; prints each run's wall
time, its phases per step (summary.json phases_seconds), the coupling + structure time per
step, the LU package's calls per step (summary.json solver_calls_per_step) and the ratios
1 core / 2 ranks, 2 ranks / fluid only on 2 ranks.
Quote it with the machine's load (printed).

``step``:
Structure stand-in with the exact sparsity of a 30 × 4 Q2 mesh of the gate (0.079 × 0.005 m,
61 × 9 nodes, 1098 DOFs; every element couples its 9 nodes), a linear SPD effective
tangent (mass-dominated, as K + 4M/Δt²), refilled each assemble; the wetted surface is the
gate's two long faces and free end.  Fluid: particles at 1 mm spacing filling the layer in
front of the wet face (and behind), velocity 1 m/s towards the gate.  Prints the coupling
time per step by phase (the structure's own assemble is shown apart).
"""
from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc

from fsi.interfaces import Surface


class GateStandIn:
    def __init__(self, comm, nx=4, ny=30, W=0.005, H=0.079, dt=2e-5):
        nnx, nny = 2 * nx + 1, 2 * ny + 1
        X, Y = np.meshgrid(np.linspace(0, W, nnx), np.linspace(0, H, nny))
        self.X = np.column_stack((X.ravel(), Y.ravel()))   # node (i, j) -> j*nnx + i
        nid = lambda i, j: j * nnx + i
        rows, cols = [], []
        for ey in range(ny):
            for ex in range(nx):
                nodes = [nid(2 * ex + a, 2 * ey + b) for b in range(3) for a in range(3)]
                d = np.array([[2 * n, 2 * n + 1] for n in nodes]).ravel()
                rows.append(np.repeat(d, len(d)))
                cols.append(np.tile(d, len(d)))
        N = 2 * len(self.X)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        A = sp.csr_matrix((np.full(len(rows), -1.0), (rows, cols)), shape=(N, N))
        A.sum_duplicates()
        A = A - sp.diags(A.diagonal()) + sp.diags(np.abs(A).sum(axis=1).A1 + 1e3)   # SPD, diag. dominant
        self.K0 = A.tocsr()
        self.K0.sort_indices()
        self.N = self.ndofs = N
        self.u = np.zeros(N)
        self.K = PETSc.Mat().createAIJ((N, N), csr=(self.K0.indptr.astype(PETSc.IntType),
                                                    self.K0.indices.astype(PETSc.IntType), self.K0.data),
                                       comm=PETSc.COMM_SELF)
        self.r = self.K.createVecLeft()
        # surface: left face (x = 0, going down, normal −x), bottom (free end), right face (up)
        left = [nid(0, j) for j in range(nny - 1, -1, -1)]
        bottom = [nid(i, 0) for i in range(1, nnx)]
        right = [nid(nnx - 1, j) for j in range(1, nny)]
        chain = left + bottom + right
        self.pts_nodes = np.array(chain)
        self.seg = np.column_stack((np.arange(len(chain) - 1), np.arange(1, len(chain))))
        self.pdofs = np.column_stack((2 * self.pts_nodes, 2 * self.pts_nodes + 1))

    def begin_step(self, dt, t_new):
        pass

    def assemble(self, matrix=True):
        self.K.setValuesCSR(self.K0.indptr.astype(PETSc.IntType), self.K0.indices.astype(PETSc.IntType),
                            self.K0.data)
        self.K.assemble()
        self.r.setArray(-(self.K0 @ self.u))
        return self.K, self.r

    def apply_increment(self, dU):
        self.u = self.u + dU.getArray(readonly=True)

    def end_step(self):
        self.u[:] = 0.0          # keep the geometry fixed: a steady benchmark

    def surface(self):
        p = self.X[self.pts_nodes] + self.u[self.pdofs]
        return Surface(self.X[self.pts_nodes], p, self.seg, self.pdofs)


class ParticlesStandIn:
    def __init__(self, x, v, m):
        self.x, self.v = x.copy(), v.copy()
        self.a = np.zeros_like(x)
        self.m = np.full(len(x), m)
        self.rho = np.full(len(x), 1000.0)
        self.p = np.zeros(len(x))
        self.x0, self.v0 = x.copy(), v.copy()
        from scipy.spatial import cKDTree
        self._tree = cKDTree(self.x)

    def reset(self):
        self.x[:], self.v[:] = self.x0, self.v0

    def neighbours_near(self, points, radius):
        hits = self._tree.query_ball_point(points, radius)
        return np.unique(np.concatenate([np.asarray(h, dtype=np.int64) for h in hits]))

    def taylor_gradients(self, idx):
        return np.zeros((len(idx), 2)), np.zeros((len(idx), 2))


ANTOCI_RUNS = [  # label, ranks, fluid only, overrides
    ("1 core", 1, False, ["run.threads=1"]),
    ("1 rank, 2 threads", 1, False, ["run.threads=2"]),
    ("2 ranks", 2, False, ["run.threads=1"]),
    ("fluid only, 1 core", 1, True, ["run.threads=1"]),
    ("fluid only, 2 ranks", 2, True, ["run.threads=1"]),
]


def _fluid_only(case_path: str, out: str) -> str:
    """The Antoci case's tree with the gate replaced by a rigid wall (see module doc)."""
    import tomli_w
    from fsi.case import read_case
    tree = read_case(case_path)
    tree.pop("structure")
    tree.pop("coupling", None)
    tree["wall"][1]["points"] = [[0.1, 0.0], [0.1, 0.2]]
    tree["probe"] = [p for p in tree.get("probe", []) if p["quantity"] in ("water_level", "pressure")]
    path = f"{out}/antoci_fluid_only.toml"
    with open(path, "w") as fh:
        fh.write(tomli_w.dumps(tree))
    return path


def antoci(argv) -> None:
    import json
    import os
    import subprocess
    import sys
    ap = argparse.ArgumentParser(prog="python -m fsi.coupling.bench antoci")
    ap.add_argument("--end-time", type=float, default=0.4)
    ap.add_argument("--out", default="runs/bench_antoci")
    ap.add_argument("--only", default="", help="comma-separated run numbers (1-5) to run, default all")
    a = ap.parse_args(argv)
    from fsi.plumbing import REPO, child_env
    case = os.path.join(REPO, "cases", "antoci_gate.toml")
    os.makedirs(a.out, exist_ok=True)
    fluid = _fluid_only(case, a.out)
    env = child_env()
    picked = {int(k) for k in a.only.split(",") if k} or set(range(1, len(ANTOCI_RUNS) + 1))
    res = {}
    for k, (label, ranks, fluid_only, sets) in enumerate(ANTOCI_RUNS, 1):
        if k not in picked:
            continue
        out = os.path.join(a.out, f"run{k}")
        cmd = [sys.executable, "-m", "fsi.run", fluid if fluid_only else case, "--out", out, "--overwrite"]
        for o in sets + [f"run.end_time={a.end_time}"]:
            cmd += ["--set", o]
        if ranks > 1:
            cmd = ["mpirun", "-n", str(ranks), "--oversubscribe"] + cmd
        load = os.getloadavg()[0]
        print(f"[{k}] {label}: {' '.join(cmd[cmd.index('-m') - 1:])}  (load {load:.2f})", flush=True)
        subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        s = json.load(open(os.path.join(out, "summary.json")))
        res[k] = s
        n = max(s["steps"], 1)
        ph = ", ".join(f"{p} {1e3 * v / n:.3f}" for p, v in sorted(s["phases_seconds"].items()) if v > 1e-4 * s["wall_seconds"])
        print(f"    wall {s['wall_seconds']:.1f} s ({1e3 * s['wall_seconds'] / n:.3f} ms/step; load after "
              f"{os.getloadavg()[0]:.2f}); per step: {ph}; unaccounted {1e3 * s['unaccounted_seconds'] / n:.3f}",
              flush=True)
        if not fluid_only:
            cs = 1e3 * (s.get("coupling_seconds", 0.0) + s.get("structure_seconds", 0.0)) / n
            calls = ", ".join(f"{k} {v:.2f}" for k, v in s.get("solver_calls_per_step", {}).items())
            print(f"    coupling + structure {cs:.3f} ms/step; LU calls per step: {calls}; Newton "
                  f"{s.get('newton_iterations_per_step', 0):.2f} iterations/step", flush=True)
    w = {k: s["wall_seconds"] for k, s in res.items()}
    for a_, b_, what in ((1, 3, "1 core / 2 ranks (the speed-up of two ranks)"),
                         (1, 2, "1 core / 1 rank with 2 threads"),
                         (3, 5, "2 ranks / fluid only on 2 ranks"),
                         (1, 4, "1 core / fluid only on 1 core")):
        if a_ in w and b_ in w:
            print(f"{what}: {w[a_] / w[b_]:.2f}")


def main(argv=None):
    import sys
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "antoci":
        return antoci(argv[1:])
    if argv and argv[0] == "step":
        argv = argv[1:]
    ap = argparse.ArgumentParser(prog="python -m fsi.coupling.bench step")
    ap.add_argument("--method", default="auto")
    ap.add_argument("--factor", default="mumps")
    ap.add_argument("--depth", type=float, default=1e-3)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--fluid-width", type=float, default=0.004)
    a = ap.parse_args(argv)
    from fsi.coupling.coupler import Coupler
    from fsi.timing import Timers

    @dataclass
    class Cfg:
        layer_depth: float = a.depth
        friction: float = 0.0
        max_active_set_iter: int = 20
        taylor_correction: bool = True

    dt, dx = 2e-5, 1e-3
    S = GateStandIn(MPI.COMM_SELF)
    # particles left of the gate (x < 0), at 1 mm, from -fluid_width up to φ = 0.3 dx
    xs = np.arange(-a.fluid_width, 0.0, dx) + 0.3 * dx
    xs = xs[xs < 0]
    ys = np.arange(0.5 * dx, 0.079, dx)
    P = np.array([(x, y) for x in xs for y in ys])
    F = ParticlesStandIn(P, np.tile([1.0, 0.0], (len(P), 1)), 1000 * dx * dx)
    C = Coupler(Cfg(), S, F, MPI.COMM_SELF, dt, v_max=2.0, method=a.method, factor=a.factor)
    for s in range(a.steps + 20):
        if s == 20:                       # after JIT and the first factorisation
            C.timers.seconds.clear()
            t0 = time.perf_counter()
        F.reset()
        F.x += F.v * dt
        C.step(dt, (s + 1) * dt)
    wall = time.perf_counter() - t0
    T = C.timers.seconds
    n = a.steps
    print(f"method {a.method} ({a.factor}), |d| = {a.depth:g} m, particles {len(P)}, contacts {C.report.contacts}, "
          f"structure DOFs {S.N}, Newton its {C.report.iterations}")
    print(f"per step {1e3 * wall / n:.3f} ms: " + ", ".join(f"{k} {1e3 * v / n:.3f}" for k, v in sorted(T.items())))


if __name__ == "__main__":
    main()
