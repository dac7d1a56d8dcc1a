"""Per-call cost of the coupled step, continued from a run's checkpoint.

    [mpirun -n 2] /usr/bin/python3 scripts/coupled_step_profile.py RUN_DIR [--steps 300] [--warm 20]
                                                                  [--set key=value ...]

RUN_DIR is the folder of a coupled run with a checkpoint (its case.toml and checkpoint/;
e.g. `python -m fsi.run cases/antoci_gate.toml --set run.end_time=0.1 --out RUN_DIR`, or a
2-rank run for a 2-rank profile: the checkpoint is per rank).  The checkpoint is copied to a
temporary folder, the run continues ``--warm`` steps, then ``--steps`` steps are timed: the
run's labelled phases (fsi.timing, as in summary.json) per step, the LU package's calls and
the Newton iterations per step, and the wall time per call of the coupled step's parts
(the LU solve, the active-set kernel, the full increment, detection, relocation,
diagnostics, the rows' gather) and, on several ranks, the wait before the coupled step (a
barrier: the fluid's load imbalance).  Wall clock: quote it with the machine's load
(printed)."""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mpi4py import MPI  # noqa: E402

from fsi.case import load  # noqa: E402
from fsi.simulation import Simulation  # noqa: E402


class CallTimes:
    """Wall time and count of calls of wrapped methods."""

    def __init__(self):
        self.seen = {}

    def wrap(self, obj, name: str, label: str) -> None:
        f = getattr(obj, name)

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                c = self.seen.setdefault(label, [0, 0.0])
                c[0] += 1
                c[1] += time.perf_counter() - t0
        setattr(obj, name, timed)

    def barrier_before(self, obj, name: str, comm) -> None:
        f = getattr(obj, name)

        def waited(*a, **k):
            t0 = time.perf_counter()
            comm.Barrier()
            c = self.seen.setdefault("wait before the coupled step", [0, 0.0])
            c[0] += 1
            c[1] += time.perf_counter() - t0
            return f(*a, **k)
        setattr(obj, name, waited)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="scripts/coupled_step_profile.py")
    ap.add_argument("run_dir")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--warm", type=int, default=20)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    a = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    case = load(os.path.join(a.run_dir, "case.toml"), ["run.end_time=10"] + a.sets)
    out = comm.bcast(tempfile.mkdtemp(prefix="fsi_profile_") if comm.rank == 0 else None)
    if comm.rank == 0:
        shutil.copytree(os.path.join(a.run_dir, "checkpoint"), os.path.join(out, "checkpoint"))
    comm.Barrier()
    sim = Simulation(case, comm, out)
    sim.load_checkpoint()
    for _ in range(a.warm):
        sim.step()
    c = sim.coupler
    sim.timers.seconds.clear()
    calls = CallTimes()
    for obj, name, label in ((c.system.lu, "solve", "LU solve (K^-1 r)"), (c.system, "active_set", "active-set kernel"),
                             (c.system, "increment", "full increment dU"), (c, "_detect", "detect"),
                             (c, "_relocate", "relocate"), (c, "_diagnose", "diagnostics")):
        if hasattr(obj, name):
            calls.wrap(obj, name, label)
    if comm.size > 1:
        calls.barrier_before(c, "step", comm)
    calls0 = dict(c.system.calls)
    its = 0
    t0 = time.perf_counter()
    for _ in range(a.steps):
        sim.step()
        its += c.report.iterations
    wall = time.perf_counter() - t0
    n = a.steps
    for rank in range(comm.size):
        comm.Barrier()
        if comm.rank != rank:
            continue
        T = sim.timers.seconds
        print(f"rank {rank}: {n} steps to t = {sim.t:.4f} s, {1e3 * wall / n:.3f} ms/step (load "
              f"{os.getloadavg()[0]:.2f}), {c.report.contacts} contacts at the end", flush=True)
        print("  phases, ms/step: " + ", ".join(f"{k} {1e3 * v / n:.3f}" for k, v in sorted(T.items())), flush=True)
        cs = sum(v for k, v in T.items() if k.startswith(("coupling.", "structure")))
        print(f"  coupling + structure {1e3 * cs / n:.3f} ms/step; LU calls per step: "
              + ", ".join(f"{k} {(v - calls0[k]) / n:.3f}" for k, v in c.system.calls.items())
              + f"; Newton {its / n:.3f} iterations/step", flush=True)
        for label, (k, t) in sorted(calls.seen.items()):
            print(f"  {label:30s} {k / n:5.2f} calls/step {1e6 * t / k:8.1f} us/call {1e3 * t / n:7.3f} ms/step",
                  flush=True)
    if comm.rank == 0:
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
