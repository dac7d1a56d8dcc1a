"""``python -m fsi.run CASE.toml --out DIR [--set KEY=VALUE ...] [--overwrite] [--verbose]``
and ``python -m fsi.run --resume DIR``.

Exit codes: 0 the run finished (``status = "ok"``); 1 the run failed part way
(``status = "failed"``, outputs kept, resumable from the last checkpoint);
2 a bad case or command line (nothing written); 130 stopped by Ctrl-C after a
checkpoint (``status = "interrupted"``).

An ``--out`` folder that holds an earlier run (any of its result files or a
checkpoint) is refused unless ``--overwrite`` is given, which replaces that run.
One run at a time writes in a folder (``fsi.output.lock``: rank 0 holds it from
before the folder checks to the end).  ``--resume`` checks the folder against its
checkpoint before any work (``fsi.output.checkpoint.check_folder``).  Every check
before the run is agreed over the ranks: a refusal on one rank refuses on all.
SIGINT / SIGTERM during the set-up exit with 130; during the run they stop it after
its step (``fsi.simulation``), a repeated one is ignored.
The libraries' compiler and cache logs (FFCx/cffi, numba) are shown only with
``--verbose``.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import signal
import sys
import tempfile
import time
import warnings

from fsi.case import apply_overrides, read_case, validate
from fsi.errors import CaseError
from fsi.plumbing import first_message

RESULT_FILES = ("case.toml", "probes.csv", "probes.png", "summary.json", "energy.csv")
RESULT_DIRS = ("checkpoint", "frames")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m fsi.run", description=__doc__.split("\n\n")[0])
    p.add_argument("case", nargs="?", help="the case file (TOML)")
    p.add_argument("--out", help="output folder")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one case value (TOML syntax), repeatable")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier run held in --out")
    p.add_argument("--verbose", action="store_true",
                   help="show the libraries' compiler and cache logs and every warning")
    return p


def _quiet(verbose: bool) -> None:
    """Warnings as one ``fsi: warning:`` line each.  Unless ``verbose``: no INFO log records
    (FFCx's JIT compiles its forms through cffi, which logs every compiler command at INFO
    on the root logger), no ResourceWarning (files the form cache leaves to the garbage
    collector) and no deprecation notices (those are for the libraries' developers)."""
    warnings.simplefilter("always")
    warnings.formatwarning = lambda msg, cat, *a, **k: f"fsi: warning: {msg}\n"
    # the root logger's one handler, installed first so that a library's later basicConfig
    # does nothing; it prints a record's message alone (FFCx routes warnings through logging)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_MessageOnly())
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, handlers=[handler])
    if verbose:
        return
    logging.disable(logging.INFO)
    for cat in (ResourceWarning, DeprecationWarning, PendingDeprecationWarning):
        warnings.filterwarnings("ignore", category=cat)


class _MessageOnly(logging.Formatter):
    def format(self, record):
        return record.getMessage().rstrip("\n")


def _summary_of(outdir: str) -> dict | None:
    try:
        with open(os.path.join(outdir, "summary.json")) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def _check_out(outdir: str, overwrite: bool, ranks: int = 1) -> None:
    """``--out`` must be a folder that can be created (or written in), holding no earlier
    run unless ``overwrite``.  Creates nothing.  The refusal of a folder holding a run
    suggests ``--resume`` only when that resume would be accepted."""
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise CaseError("--out", outdir, "a folder", "this is a file")
    probe_in = outdir
    if os.path.isdir(outdir):
        held = [f for f in RESULT_FILES + RESULT_DIRS if os.path.exists(os.path.join(outdir, f))]
        if held and not overwrite:
            s = _summary_of(outdir)
            what = f" (status {s.get('status')} at t = {s.get('time', 0):.4g} s)" if s else ""
            try:
                _resume_checks(outdir, ranks, 0)
                instead = f"add --overwrite to replace it, or --resume {outdir}"
            except CaseError:
                instead = "add --overwrite to replace it"
            raise CaseError("--out", outdir, "a folder without an earlier run", f"it holds one{what}: {instead}")
    else:
        probe_in = os.path.dirname(os.path.abspath(outdir))
        while not os.path.exists(probe_in):
            probe_in = os.path.dirname(probe_in)
        if not os.path.isdir(probe_in):
            raise CaseError("--out", outdir, "a folder that can be created", f"{probe_in} is a file")
    try:
        os.rmdir(tempfile.mkdtemp(dir=probe_in, prefix=".fsi-write-test-"))
    except OSError as err:
        raise CaseError("--out", outdir, "a folder that can be created and written",
                        f"cannot write in {probe_in}: {err.strerror}") from None


def _resume_checks(outdir: str, ranks: int, rank: int, step: int | None = None) -> None:
    """``--resume DIR`` on this rank, before any work: a run that stopped before its end,
    with a readable checkpoint written on as many ranks as this run has (each rank reads
    its own file in full: the last one, or the one of ``step``); on rank 0 also the folder
    the checkpoint was written in (case.toml unchanged, probes.csv and energy.csv intact up
    to the checkpoint)."""
    from fsi.output import checkpoint
    s = _summary_of(outdir) if rank == 0 else None
    if s is not None and s.get("status") == "ok":
        raise CaseError("--resume", outdir, "a run that stopped before its end",
                        f"it finished: status ok at t = {s.get('time', 0):.4g} s after {s.get('steps')} steps; "
                        "nothing to resume")
    if not os.path.isfile(os.path.join(outdir, "case.toml")) or not checkpoint.exists(outdir):
        hint = ""
        if os.path.isfile(os.path.join(outdir, "case.toml")) and s is not None:
            hint = (f"it stopped ({s.get('status')}) at t = {s.get('time', 0):.4g} s before its first "
                    f"checkpoint: {checkpoint._rerun(outdir)}")
        raise CaseError("--resume", outdir, "a run folder with case.toml and a checkpoint/", hint)
    meta, _ = checkpoint.read(outdir, rank, step)
    if rank == 0:
        started = int(meta.get("ranks", 0))
        if started != ranks:
            raise CaseError("--resume", outdir, f"a resume on {started} rank(s), as the run was started "
                                                f"(this is {ranks})")
        checkpoint.check_folder(outdir, meta)


def _resume_step(comm, outdir: str) -> int | None:
    """The step to resume from (collective): the newest one whose checkpoint every rank
    holds (a kill while the ranks wrote leaves some at the step before: each keeps that
    one too, fsi.output.checkpoint).  None when it is every rank's last one."""
    from fsi.output import checkpoint
    held, msg = {}, None
    try:
        held = checkpoint.steps(outdir, comm.Get_rank())
    except CaseError as err:
        msg = str(err)
    first = first_message(comm, msg)
    if first is not None:
        raise _Refused(first)
    every = comm.allgather(sorted(held)) if comm.Get_size() > 1 else [sorted(held)]
    step = checkpoint.common_step(every)
    if step is None:
        raise _Refused(str(CaseError(
            "--resume", outdir, "checkpoints of one step on every rank",
            "the ranks hold steps " + "; ".join(f"rank {r}: {s}" for r, s in enumerate(every))
            + f"; {checkpoint._rerun(outdir)}")))
    return None if all(max(s) == step for s in every) else step


class _Refused(Exception):
    """A CaseError seen on some rank, raised on every rank (its one line)."""


def _agree(comm, fn) -> None:
    """Run ``fn`` on every rank; a CaseError on any of them refuses the run on all of them
    with the first rank's message (no rank goes on alone into a collective)."""
    msg = None
    try:
        fn()
    except CaseError as err:
        msg = str(err)
    first = first_message(comm, msg)
    if first is not None:
        raise _Refused(first)


def _check_mesh_scene(sim) -> None:
    """The scene checks of a structure from a mesh file (fsi.case.scene.check_built_structure),
    on its reference shape: the clamped nodes of its boundary, the fluid's lattice inside it."""
    import numpy as np

    from fsi.case.scene import check_built_structure
    case = sim.case
    surf = sim.structure.surface()
    clamped = np.asarray(surf.points_ref)[np.asarray(surf.fixed, dtype=bool)]
    depths = None
    if sim.boundary is not None:
        from fsi.penetration import max_depth
        from fsi.sph.solver import lattice
        pts, seg = sim.boundary.points(), sim.boundary.surface.segments
        depths = [max_depth(lattice([b], case.fluid.spacing)[0], pts, seg) for b in case.fluid.blocks]
    check_built_structure(case, clamped, depths)


def _clear(outdir: str) -> None:
    """Remove an earlier run's results from ``outdir`` (``--overwrite``)."""
    for name in RESULT_FILES:
        if os.path.exists(os.path.join(outdir, name)):
            os.remove(os.path.join(outdir, name))
    for d in RESULT_DIRS:
        shutil.rmtree(os.path.join(outdir, d), ignore_errors=True)


def write_case(path: str, case) -> None:
    """``case.toml`` as run: the validated tree with the overrides applied and file paths
    made absolute, so that it runs from the output folder (``--resume``)."""
    import tomli_w
    with open(path, "w") as fh:
        fh.write(f"# the case as run, overrides applied: {os.path.abspath(case.source)}\n")
        fh.write(tomli_w.dumps(case.as_run()))


def main(argv=None) -> int:
    started = time.perf_counter()
    signals = _SetupSignals()
    root = True
    try:
        args = _parser().parse_args(argv)
        # Started without mpirun, the run is an MPI singleton, and OpenMPI would fork a support
        # daemon (orted) for it at start-up; nothing here spawns processes, so run without it
        # (ignored under mpirun and by other MPIs)
        os.environ.setdefault("OMPI_MCA_ess_singleton_isolated", "1")
        from mpi4py import MPI
        comm = MPI.COMM_WORLD
        root = comm.Get_rank() == 0
        _quiet(args.verbose)
        if not root:
            warnings.simplefilter("ignore")
        from fsi.output.lock import OutLock
        return _main(args, comm, root, started, signals, OutLock)
    except _Stopped:
        if root:
            print("fsi: stopped before the run started (nothing to resume)", file=sys.stderr)
        return 130
    finally:
        signals.restore()


class _Stopped(Exception):
    """SIGINT or SIGTERM during the set-up."""


class _SetupSignals:
    """SIGINT / SIGTERM during the set-up stop it (``_Stopped``, exit code 130, no
    traceback); once the run is built they ask it to stop after its step (``sim``), and a
    repeated one changes nothing."""

    def __init__(self):
        self.sim = None
        self.stopping = False
        self.old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self.old[sig] = signal.signal(sig, self._handler)
            except ValueError:               # not the main thread (a test calling main())
                pass

    def _handler(self, signum, frame):
        if self.sim is not None:
            self.sim.stop_requested = True
        elif not self.stopping:
            self.stopping = True
            raise _Stopped()

    def restore(self):
        """The handlers as they were before the run; once a stop was asked for, signals are
        ignored instead until the process exits (a repeated Ctrl-C or SIGTERM arriving after
        the clean stop must not kill it on its way out: the exit code stays 130)."""
        stopped = self.stopping or bool(getattr(self.sim, "stop_requested", False))
        for sig, old in self.old.items():
            try:
                signal.signal(sig, signal.SIG_IGN if stopped else old)
            except (ValueError, TypeError):
                pass


def _main(args, comm, root, started, signals, make_lock) -> int:
    """The set-up (nothing written: a refusal is one line and exit 2), then the run; rank 0
    holds the folder's lock from before the folder checks to the end."""
    resume = args.resume is not None
    lock = None
    ok = False
    try:
        outdir, case = _command(args, comm)
        if root:
            lock = make_lock(outdir)
        sim = _checked_simulation(args, comm, root, outdir, case, lock)
        signals.sim = sim
        ok = True
    except (CaseError, _Refused) as err:
        if root:
            print(f"fsi: error: {err}", file=sys.stderr)
        return 2
    finally:
        if lock is not None and not ok:
            lock.release(remove=not resume)
    try:
        return _run(args, comm, root, sim, started)
    finally:
        if lock is not None:
            lock.release()


def _command(args, comm):
    """(the run folder, the validated case) from the command line; the case is None with
    ``--resume`` (read from the folder once its checks pass)."""
    if args.resume is not None:
        if args.case or args.overrides or args.out:
            raise CaseError("--resume", args.resume, "no case file, no --out and no --set with --resume")
        if not os.path.isdir(args.resume):
            raise CaseError("--resume", args.resume, "a run folder with case.toml and a checkpoint/")
        return args.resume, None
    if not args.case:
        raise CaseError("case", None, "a case file: python -m fsi.run CASE.toml --out DIR")
    if not args.out:
        raise CaseError("--out", None, "an output folder")
    _check_out(args.out, True, comm.Get_size())          # a folder that can be created
    tree = apply_overrides(read_case(args.case), args.overrides)
    return args.out, validate(tree, source=args.case)


def _checked_simulation(args, comm, root, outdir, case, lock):
    """The lock, the folder's checks (a resume's against its checkpoint) and the built
    Simulation, each agreed over the ranks."""
    resume, step = args.resume is not None, None
    _agree(comm, lambda: lock.acquire("--resume" if resume else "--out") if root else None)
    if resume:
        _agree(comm, lambda: _resume_checks(outdir, comm.Get_size(), comm.Get_rank()))
        step = _resume_step(comm, outdir)
        if step is not None:         # some rank's last checkpoint is a step ahead of the others'
            _agree(comm, lambda: _resume_checks(outdir, comm.Get_size(), comm.Get_rank(), step))
        path = os.path.join(outdir, "case.toml")
        case = validate(read_case(path), source=path)
    else:
        _agree(comm, lambda: _check_out(outdir, args.overwrite, comm.Get_size()) if root else None)
    # Building the solvers can still find a bad case (a mesh with no quadrilaterals, ...):
    # build before anything is written.
    from fsi.simulation import Simulation
    sim = Simulation(case, comm, outdir)
    if case.structure is not None and case.structure.geometry.mesh is not None:
        _agree(comm, lambda: _check_mesh_scene(sim))
    if resume:                       # a checkpoint that lacks a field: refused on every rank
        _agree(comm, lambda: sim.load_checkpoint(step))
    return sim


def _run(args, comm, root, sim, started) -> int:
    """The run folder's case.toml (a new run), the time loop, probes.png and the end block;
    the exit code."""
    outdir, case = sim.outdir, sim.case
    if root:
        os.makedirs(outdir, exist_ok=True)
        if args.resume is None:
            _clear(outdir)
            write_case(os.path.join(outdir, "case.toml"), case)
    comm.Barrier()
    try:
        summary = sim.run(resume=args.resume is not None)
    except Exception as err:             # not a RunFailure (those end in summary.json): a bug or the system
        if args.verbose:
            raise
        if root:
            print(f"fsi: run failed: {type(err).__name__}: {err} (outputs kept in {outdir}; "
                  "--verbose shows the traceback)", file=sys.stderr)
        return 1
    if root:
        _finish(case, summary, outdir, time.perf_counter() - started)
    if summary["status"] == "interrupted":
        return 130
    if summary["status"] != "ok":
        if root:
            print(f"fsi: run failed: {summary.get('error')}", file=sys.stderr)
        return 1
    return 0


def _finish(case, summary: dict, outdir: str, wall: float) -> None:
    """probes.png, then the end-of-run block on stdout (rank 0)."""
    from fsi.output import console
    try:
        from fsi.output.plots import probes_png
        probes_png(case, os.path.join(outdir, "probes.csv"), os.path.join(outdir, "probes.png"))
    except Exception as err:             # a picture that cannot be drawn does not fail the run
        warnings.warn(f"probes.png not written: {type(err).__name__}: {err}", stacklevel=2)
    print("\n".join(console.end_block(case, summary, outdir, wall)), flush=True)


if __name__ == "__main__":
    sys.exit(main())
