"""MPI reductions, the direct (LU) solver and the environment of a child run: the plumbing the
solvers and the run drivers share.

* :func:`allreduce` — a value reduced over the ranks by "sum", "max" or "min"; no call on one
  rank or without a communicator (mpi4py's object reduction costs ~30 µs a call);
* :func:`any_rank` — flags OR-ed over the ranks in one collective;
* :func:`first_message` — the first rank's message, for an error every rank reports alike;
* :func:`lu_ksp` / :func:`set_lu` — a PETSc KSP that solves by one LU factorisation (MUMPS
  by default);
* :func:`child_env` — the environment of a ``python -m fsi...`` child process (this tree
  first on PYTHONPATH, OpenMPI allowed to run as root).

mpi4py and petsc4py are imported on first use: a fluid-only run does not load PETSc.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

REPO = str(Path(__file__).resolve().parents[1])     # the tree holding the fsi package


def _op(name: str):
    from mpi4py import MPI
    return {"sum": MPI.SUM, "max": MPI.MAX, "min": MPI.MIN}[name]


def allreduce(comm, value, op: str = "sum"):
    """``value`` reduced over ``comm`` by ``op`` ("sum", "max", "min"), on every rank; on one
    rank or with ``comm`` None the value itself.  Numbers go through mpi4py's object
    reduction; an ndarray's "max" / "min" go element by element through the buffer reduction
    (the object reduction's max() of two arrays has no truth value), its "sum" through the
    object one (elementwise +)."""
    if comm is None or comm.Get_size() == 1:
        return value
    if isinstance(value, np.ndarray) and op != "sum":
        out = np.empty_like(value)
        comm.Allreduce(np.ascontiguousarray(value), out, op=_op(op))
        return out
    return comm.allreduce(value, op=_op(op))


def any_rank(comm, *flags: bool) -> list[bool]:
    """Each flag OR-ed over the ranks (one collective; none on one rank)."""
    if comm.Get_size() == 1:
        return [bool(f) for f in flags]
    from mpi4py import MPI
    buf = np.array(flags, dtype=np.int64)
    comm.Allreduce(MPI.IN_PLACE, buf, op=MPI.MAX)
    return [bool(f) for f in buf]


def first_message(comm, message: str | None) -> str | None:
    """The message of the lowest rank that has one (collective), None when no rank has one."""
    messages = comm.allgather(message) if comm.Get_size() > 1 else [message]
    return next((m for m in messages if m), None)


def set_lu(ksp, package: str = "mumps"):
    """Make ``ksp`` a direct solver: no Krylov iteration (preonly), one LU factorisation by
    ``package`` ("mumps", or "petsc" for PETSc's own sparse LU).  Returns ``ksp``."""
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType(package)
    return ksp


def lu_ksp(comm, A, package: str = "mumps", prefix: str | None = None):
    """A new KSP on ``comm`` that solves ``A x = b`` by LU (:func:`set_lu`).  With ``prefix``
    it reads PETSc's options database under that prefix (``-<prefix>pc_factor_...``)."""
    from petsc4py import PETSc
    ksp = PETSc.KSP().create(comm)
    if prefix is not None:
        ksp.setOptionsPrefix(prefix)
    set_lu(ksp, package)
    ksp.setOperators(A)
    if prefix is not None:
        ksp.setFromOptions()
    return ksp


def child_env() -> dict:
    """os.environ with this tree first on PYTHONPATH and OMPI_ALLOW_RUN_AS_ROOT(_CONFIRM) = 1
    unless set: what a ``python -m fsi...`` child (under mpirun or not) needs."""
    env = dict(os.environ)
    env["PYTHONPATH"] = REPO + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    return env
