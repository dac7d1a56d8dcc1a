"""Benchmarks.  ``python -m fsi.bench sph``: the SPH fluid alone.

The 0.1 x 0.14 m water column of the Antoci case (c0 = 30 m/s, h = 1.3 dx) collapsing in a
0.5 m tank, at 1 mm (14 000 particles) and 0.5 mm (56 000).  After a warm-up (compilation
and the first steps), blocks of a fixed number of steps are timed, alternating 1 and 2 numba
threads in one process (the machine is shared, so both see the same background load), and then
on 2 MPI ranks of one thread each (mpirun, spawned here).  Printed: particle-steps per second
(median over the repeats, with the range), the speed-up of 2 threads / 2 ranks over 1 thread,
and the mean number of neighbours per particle (sources within 2h, self and mirrors included),
and the time per step of each phase (FluidSolver.timings_detail) on 1 and 2 threads.

Then the fluid models of ``--compare-schemes`` (default paper, delta_sph: fsi.case.FLUID_SCHEMES)
side by side on 1 thread, blocks alternating between them in one process.

Then, with ``--compare-integrators leapfrog:0.2,verlet:0.46``, the integrators side by side (ms
per step, and simulated time per wall second at each one's Courant number).

    python -m fsi.bench sph [--spacings 0.001 0.0005] [--steps 100] [--repeats 5] [--no-mpi]
                            [--scheme S] [--compare-schemes paper,delta_sph]
                            [--compare-integrators leapfrog:0.2,verlet:0.46]

``python -m fsi.bench fluid-alone``: the fluid of cases/antoci_gate.toml with the gate as a rigid
wall (its upstream face), the default fluid model, run to ``--end-time`` on ``--ranks`` MPI
ranks of one thread with each integrator at its own step (``--integrators
leapfrog:1e-5,verlet:2e-5`` at 1 mm: each one's step on the gate), the integrators alternating
(A B A B) ``--repeats`` times.  Printed: each run's wall time of the steps (set-up apart), its
steps, whether it stayed finite and bounded, and the speed-up of each over the first.

    python -m fsi.bench fluid-alone [--spacing 0.001] [--end-time 0.4] [--ranks 2] [--repeats 1]
                                    [--integrators leapfrog:1e-5,verlet:2e-5] [--gate rigid|open]

(``--gate open``: no gate, the column collapses into the tank; the leap-frog's step at 2e-5 s
blows up at the jet's front there.)
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

from fsi.plumbing import REPO, child_env


def _column(spacing, comm=None, threads=1, scheme=None, integrator=None):
    """The column as a FluidSolver, with the fluid model of ``scheme`` (fsi.case.FLUID_SCHEMES,
    every key: wall images and integrator included; None: the schema's default), the
    integrator overridden when given."""
    from fsi.case import SCHEMA, Block, FluidConfig, Wall
    from fsi.sph.solver import FluidSolver
    f = FluidConfig.for_scheme(scheme or SCHEMA["fluid"]["scheme"].default, sound_speed=30.0, spacing=spacing,
                               blocks=[Block((0.0, 0.0), (0.1, 0.14))])
    if integrator:
        f.integrator = integrator
    walls = [Wall([(0.0, 0.3), (0.0, 0.0), (0.5, 0.0), (0.5, 0.3)])]
    return FluidSolver(f, walls, (0.0, -9.81), comm, threads=threads)


def _steps_for(spacing, steps):
    """Steps per timed block: ``steps`` at 1 mm, scaled by (spacing / 1 mm)^2 so that every
    block is about the same work (steps x 14 000 particle-steps)."""
    return max(10, int(round(steps * (spacing / 0.001) ** 2)))


def _time_block(F, nsteps, dt, comm=None):
    if comm is not None:
        comm.Barrier()
    t = time.perf_counter()
    for _ in range(nsteps):
        F.step(dt)
    if comm is not None:
        comm.Barrier()
    return time.perf_counter() - t


def bench_threads(spacing, steps, repeats, warm=20, scheme=None):
    import numba
    F1 = _column(spacing, threads=1, scheme=scheme)
    F2 = _column(spacing, threads=2, scheme=scheme)
    dt = F1.stable_dt(0.2)
    nsteps = _steps_for(spacing, steps)
    for F, k in ((F1, 1), (F2, 2)):
        numba.set_num_threads(k)
        _time_block(F, warm, dt)
        for key in F.timings_detail:
            F.timings_detail[key] = 0.0
    r1, r2 = [], []
    for _ in range(repeats):
        numba.set_num_threads(1)
        r1.append(F1.n_global * nsteps / _time_block(F1, nsteps, dt))
        numba.set_num_threads(2)
        r2.append(F2.n_global * nsteps / _time_block(F2, nsteps, dt))
    phases = [{k: v / (repeats * nsteps) * 1e3 for k, v in F.timings_detail.items()} for F in (F1, F2)]
    return dict(n=F1.n_global, neighbours=F1.mean_neighbours(), steps=nsteps, one=r1, two=r2,
                phases_ms=phases)


def bench_schemes(spacing, steps, repeats, schemes, warm=20):
    """The fluid models of ``schemes`` side by side on 1 thread: blocks alternate between them
    in one process (the same background load); returns {scheme: [rates]}."""
    import numba
    numba.set_num_threads(1)
    Fs = {s: _column(spacing, threads=1, scheme=s) for s in schemes}
    dt = min(F.stable_dt(0.2) for F in Fs.values())
    nsteps = _steps_for(spacing, steps)
    for F in Fs.values():
        _time_block(F, warm, dt)
    out = {s: [] for s in schemes}
    for _ in range(repeats):
        for s, F in Fs.items():
            out[s].append(F.n_global * nsteps / _time_block(F, nsteps, dt))
    return out


def bench_integrators(spacing, steps, repeats, courants, warm=20):
    """The integrators of ``courants`` ({name: Courant number c0 dt/h}) side by side on 1 thread
    with the default fluid model, blocks alternating in one process; returns {name: [ms per
    step]} and the steps' dt."""
    import numba
    numba.set_num_threads(1)
    Fs = {k: _column(spacing, threads=1, integrator=k) for k in courants}
    dts = {k: F.stable_dt(courants[k]) for k, F in Fs.items()}
    nsteps = _steps_for(spacing, steps)
    for k, F in Fs.items():
        _time_block(F, warm, dts[k])
    out = {k: [] for k in courants}
    for _ in range(repeats):
        for k, F in Fs.items():
            out[k].append(_time_block(F, nsteps, dts[k]) / nsteps * 1e3)
    return out, dts


def worker(spacing, steps, repeats, warm=20, scheme=None):
    """Run under mpirun: each rank one thread; rank 0 prints the rates as JSON."""
    from mpi4py import MPI
    comm = MPI.COMM_WORLD
    F = _column(spacing, comm=comm, threads=1, scheme=scheme)
    dt = F.stable_dt(0.2)
    nsteps = _steps_for(spacing, steps)
    _time_block(F, warm, dt, comm)
    rates = [F.n_global * nsteps / _time_block(F, nsteps, dt, comm) for _ in range(repeats)]
    nlocal = comm.gather(int(F.x.shape[0]), root=0)
    if comm.Get_rank() == 0:
        print("RESULT " + json.dumps(dict(rates=rates, nlocal=nlocal)))


def _mpirun_result(ranks, worker_args, timeout=None):
    """``python -m fsi.bench WORKER_ARGS...`` under ``mpirun -n ranks``: (its RESULT JSON or
    None, the completed process)."""
    env = dict(child_env(), OMPI_MCA_rmaps_base_oversubscribe="1")
    cmd = ["mpirun", "-n", str(ranks), "--oversubscribe", sys.executable, "-m", "fsi.bench", *worker_args]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    return (json.loads(lines[-1][7:]) if r.returncode == 0 and lines else None), r


def _named_values(text: str) -> dict:
    """"NAME:VALUE,NAME:VALUE" -> {NAME: float(VALUE)}, in order."""
    out = {}
    for item in text.split(","):
        name, value = item.split(":")
        out[name] = float(value)
    return out


def bench_mpi(spacing, steps, repeats, scheme=None):
    args = ["sph-worker", "--spacing", repr(spacing), "--steps", str(steps), "--repeats", str(repeats)]
    if scheme:
        args += ["--scheme", scheme]
    res, r = _mpirun_result(2, args, timeout=1800)
    if res is None:
        print(r.stderr[-2000:], file=sys.stderr)
        return None
    return res["rates"]


def _gate_fluid(spacing, comm, integrator, gate="rigid"):
    """The fluid of cases/antoci_gate.toml at ``spacing``, the gate's upstream face a rigid wall
    (``gate = "rigid"``: the water stays in its reservoir) or no gate (``"open"``: the column
    collapses into the tank, its jet along the floor)."""
    from fsi.case import Wall, load
    from fsi.sph.solver import FluidSolver
    c = load(os.path.join(REPO, "cases", "antoci_gate.toml"), [f"fluid.spacing={spacing}"])
    (x0, y0), (_, y1) = c.structure.geometry.lower, c.structure.geometry.upper
    c.fluid.integrator = integrator
    walls = list(c.walls) + ([Wall([(x0, y0), (x0, y1)])] if gate == "rigid" else [])
    return FluidSolver(c.fluid, walls, c.gravity, comm, threads=1)


def fluid_alone_worker(spacing, end_time, integrator, dt, gate):
    """Run under mpirun: the gate's fluid to ``end_time`` at ``dt``; rank 0 prints JSON."""
    from mpi4py import MPI
    from fsi.plumbing import allreduce
    from fsi.sph.integrate import max_norm
    comm = MPI.COMM_WORLD
    F = _gate_fluid(spacing, comm, integrator, gate)
    n = int(math.ceil(end_time / dt - 1e-9))
    wall = _time_block(F, n, dt, comm)
    vmax = allreduce(comm, max_norm(F.v), "max")
    finite = bool(allreduce(comm, int(np.isfinite(F.x).all() and np.isfinite(F.rho).all()), "min"))
    if comm.Get_rank() == 0:
        print("RESULT " + json.dumps(dict(wall=wall, steps=n, t=F.t, vmax=vmax, finite=finite,
                                          c0=F.c0, h=F.h, n=F.n_global)))


def main_fluid_alone(args):
    steps = _named_values(args.integrators)
    print(f"the Antoci fluid alone (gate: {args.gate}), spacing {args.spacing:g} m, to t = {args.end_time:g} s, "
          f"{args.ranks} ranks x 1 thread, default fluid model; each integrator at its own step, "
          f"alternating, {args.repeats} repeat(s)", flush=True)
    walls = {k: [] for k in steps}
    for rep in range(args.repeats):
        for name, dt in steps.items():
            res, r = _mpirun_result(args.ranks, ["fluid-alone-worker", "--spacing", repr(args.spacing),
                                                 "--end-time", repr(args.end_time), "--integrator", name,
                                                 "--dt", repr(dt), "--gate", args.gate])
            if res is None:
                print(f"  {name}: failed (exit {r.returncode}): {r.stderr.strip().splitlines()[-1:]}", flush=True)
                continue
            walls[name].append(res["wall"])
            ok = res["finite"] and res["vmax"] < res["c0"]
            print(f"  repeat {rep + 1}: {name:9s} dt {dt:.3g} s (Courant {res['c0'] * dt / res['h']:.2f}), "
                  f"{res['steps']} steps, {res['n']} particles: {res['wall']:.1f} s "
                  f"({res['wall'] / res['steps'] * 1e3:.2f} ms/step), max |v| {res['vmax']:.2f} m/s, "
                  f"{'ok' if ok else 'NOT ok'}", flush=True)
    base = next(iter(steps))
    if walls[base]:
        for name, w in walls.items():
            if w:
                print(f"{name}: median wall {np.median(w):.1f} s, {np.median(walls[base]) / np.median(w):.2f}x "
                      f"faster than {base}", flush=True)


def _fmt(r):
    r = np.asarray(r) / 1e6
    return f"{np.median(r):6.2f} ({r.min():.2f}-{r.max():.2f})"


def main_sph(args):
    from fsi.case import SCHEMA
    print(f"fluid model: fluid.scheme = {args.scheme or SCHEMA['fluid']['scheme'].default!r}")
    print("SPH benchmark: 0.1 x 0.14 m water column, c0 = 30 m/s, h = 1.3 dx, CFL 0.2; "
          f"median (min-max) of {args.repeats} blocks, million particle-steps per second")
    print(f"{'spacing':>8} {'particles':>9} {'nbrs':>5} {'steps':>5}  {'1 thread':>20}  "
          f"{'2 threads':>20} {'x':>5}  {'2 ranks':>20} {'x':>5}")
    for dx in args.spacings:
        res = bench_threads(dx, args.steps, args.repeats, scheme=args.scheme)
        mpi = None if args.no_mpi else bench_mpi(dx, args.steps, args.repeats, args.scheme)
        m1, m2 = np.median(res["one"]), np.median(res["two"])
        line = (f"{dx:8.4f} {res['n']:9d} {res['neighbours']:5.1f} {res['steps']:5d}  {_fmt(res['one']):>20}  "
                f"{_fmt(res['two']):>20} {m2 / m1:5.2f}")
        if mpi:
            line += f"  {_fmt(mpi):>20} {np.median(mpi) / m1:5.2f}"
        print(line, flush=True)
        for k, ph in zip((1, 2), res["phases_ms"]):
            print(f"          {k}-thread phases (ms/step, timed blocks): " +
                  ", ".join(f"{a} {b:.3f}" for a, b in ph.items()), flush=True)
    if args.compare_integrators:
        courants = _named_values(args.compare_integrators)
        print("integrators side by side, default fluid model, 1 thread, alternating blocks: "
              "ms per step (median, min-max) and simulated time per wall second at each one's "
              "Courant number")
        for dx in args.spacings:
            r, dts = bench_integrators(dx, args.steps, args.repeats, courants)
            speed = {k: dts[k] / (np.median(v) * 1e-3) for k, v in r.items()}
            base = next(iter(speed))
            print(f"{dx:8.4f}  " + "  ".join(
                f"{k} (Courant {courants[k]}): {np.median(v):.3f} ({min(v):.3f}-{max(v):.3f}) ms, "
                f"{speed[k] * 1e3:.2f} ms/s ({speed[k] / speed[base]:.2f}x)" for k, v in r.items()), flush=True)
    if args.compare_schemes:
        schemes = args.compare_schemes.split(",")
        print(f"fluid models side by side, 1 thread, alternating blocks: {', '.join(schemes)}")
        for dx in args.spacings:
            r = bench_schemes(dx, args.steps, args.repeats, schemes)
            base = np.median(r[schemes[0]])
            print(f"{dx:8.4f}  " + "  ".join(f"{s}: {_fmt(v)} ({np.median(v) / base:.3f}x)" for s, v in r.items()),
                  flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m fsi.bench")
    sub = p.add_subparsers(dest="what", required=True)
    s = sub.add_parser("sph", help="the SPH fluid: 1 thread, 2 threads, 2 MPI ranks")
    s.add_argument("--spacings", type=float, nargs="+", default=[0.001, 0.0005],
                   help="particle spacings in metres (the column is 0.1 m wide)")
    s.add_argument("--steps", type=int, default=100,
                   help="steps per timed block at 1 mm (scaled by spacing^2 at other spacings)")
    s.add_argument("--repeats", type=int, default=5)
    s.add_argument("--no-mpi", action="store_true")
    s.add_argument("--scheme", default=None, help="fluid.scheme of the main table (default: the schema's)")
    s.add_argument("--compare-schemes", default="paper,delta_sph",
                   help="fluid models timed side by side on 1 thread ('' for none)")
    s.add_argument("--compare-integrators", default="",
                   help="NAME:COURANT,... timed side by side (e.g. leapfrog:0.2,verlet:0.46)")
    f = sub.add_parser("fluid-alone", help="the Antoci fluid with a rigid gate: the integrators at their steps")
    f.add_argument("--spacing", type=float, default=0.001)
    f.add_argument("--end-time", type=float, default=0.4)
    f.add_argument("--ranks", type=int, default=2)
    f.add_argument("--repeats", type=int, default=1)
    f.add_argument("--integrators", default="leapfrog:1e-5,verlet:2e-5",
                   help="NAME:DT,... (the first is the baseline of the speed-ups)")
    f.add_argument("--gate", choices=("rigid", "open"), default="rigid",
                   help="the gate a rigid wall (the issue's benchmark) or none (the column collapses)")
    fw = sub.add_parser("fluid-alone-worker", help=argparse.SUPPRESS)
    fw.add_argument("--spacing", type=float, required=True)
    fw.add_argument("--end-time", type=float, required=True)
    fw.add_argument("--integrator", required=True)
    fw.add_argument("--dt", type=float, required=True)
    fw.add_argument("--gate", default="rigid")
    w = sub.add_parser("sph-worker", help=argparse.SUPPRESS)
    w.add_argument("--spacing", type=float, required=True)
    w.add_argument("--steps", type=int, required=True)
    w.add_argument("--repeats", type=int, required=True)
    w.add_argument("--scheme", default=None)
    a = p.parse_args(argv)
    if a.what == "sph":
        for dx in a.spacings:
            if not 0.0 < dx <= 0.01:
                p.error(f"--spacings {dx:g}: expected a spacing in metres in (0, 0.01] "
                        "(the column is 0.1 m wide; 1 mm is 0.001)")
        main_sph(a)
    elif a.what == "fluid-alone":
        main_fluid_alone(a)
    elif a.what == "fluid-alone-worker":
        fluid_alone_worker(a.spacing, a.end_time, a.integrator, a.dt, a.gate)
    else:
        worker(a.spacing, a.steps, a.repeats, scheme=a.scheme)


if __name__ == "__main__":
    main()
