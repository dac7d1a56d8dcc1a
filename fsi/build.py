"""The parts of a scene, built from its case, and its time step (fsi.simulation's set-up).

Each builder imports its solver module itself, so what a scene lacks is neither imported nor
built (a fluid-only run loads no PETSc, an uncoupled one no fsi.coupling).
"""
from __future__ import annotations

import math
import warnings

from fsi.case import Case


def fluid_solver(case: Case, comm):
    from fsi.sph.solver import FluidSolver
    return FluidSolver(case.fluid, case.walls, case.gravity, comm, threads=case.run.threads)


def structure_solver(case: Case, comm, timers):
    """A coupled run evaluates the residual by the forms' generated kernels from numba (no
    per-call set-up); a structure-only run by dolfinx's assembler and does not load numba."""
    from fsi.structure.solver import StructureSolver
    return StructureSolver(case.structure, case.gravity, comm, analysis=case.run.analysis,
                           cell_kernels=case.coupled, timers=timers)


def structure_comm(case: Case, comm):
    """The communicator of the structure.  In a coupled run on several ranks with
    ``coupling.structure_partition = "replicated"`` (the default) every rank holds the whole
    structure on its own (COMM_SELF) and solves the coupled system redundantly, with the
    contacts of all ranks gathered: the serial Woodbury path of fsi.coupling.system on every
    rank, bitwise the same on each, and no communication in the Newton loop.  2D structures
    are small (the Antoci gate: 1098 DOFs), where a distributed solve is mostly messages (the
    README's Choices, "Eq. 14 solve").  "distributed", and every structure-only run, spreads
    the structure over the ranks (dolfinx's partition)."""
    from mpi4py import MPI
    if (comm.Get_size() > 1 and case.fluid is not None and case.coupling is not None
            and case.coupling.structure_partition == "replicated"):
        return MPI.COMM_SELF
    return comm


def boundary(structure):
    """The independent penetration measure's polygon: the structure's whole deformed
    boundary, tested against every particle after each step (fsi.penetration)."""
    from fsi.penetration import StructureBoundary
    return StructureBoundary(structure)


def coupler(case: Case, structure, fluid, comm, dt, timers):
    """Detection, the coupled solve of Eq. 14 and the update, one call a step."""
    from fsi.coupling.coupler import Coupler
    return Coupler(case.coupling, structure, fluid, comm, dt, gravity=case.gravity,
                   factor=case.coupling.factor, structure_comm=structure.comm, timers=timers,
                   newton_tol=case.structure.newton_tol, newton_max_iter=case.structure.newton_max_iter)


def stepper(case: Case, structure):
    """The structure alone: the coupled step's Newton with no contact rows."""
    from fsi.coupling.structure_step import StructureStep
    return StructureStep(structure, structure.comm, case.structure.newton_tol, case.structure.newton_max_iter)


def time_step(case: Case, fluid, structure, warn: bool) -> tuple[float, bool]:
    """(dt, shorten_last).  The run ends at run.end_time exactly: a fluid-only run with the
    automatic step keeps it and shortens its last step (``shorten_last``); any other run (a
    given run.dt, a structure, whose factorisation and the coupler are built for one step)
    takes the uniform dt' = end_time / ceil(end_time / dt) <= dt.  A static run's "step" is
    its load increment.  ``warn``: warn of a given run.dt above the fluid's stable step."""
    run = case.run
    if run.analysis == "static":
        return 1.0 / run.load_steps, False
    if fluid is not None and structure is None and run.dt is None:
        return fluid.stable_dt(run.cfl), True
    dt = _given_step(case, fluid, structure, warn)
    n = max(math.ceil(run.end_time / dt - 1e-9), 1)
    return (dt if abs(n * dt - run.end_time) <= 1e-9 * run.end_time else run.end_time / n), False


def _given_step(case: Case, fluid, structure, warn: bool) -> float:
    """run.dt, else the fluid's stable step, else (a structure alone) 50 steps per period of
    the higher of its first two modes, at most run.output_every."""
    run = case.run
    if fluid is not None:
        if run.dt is None:
            return fluid.stable_dt(run.cfl)
        stable = fluid.stable_dt(fluid.warn_cfl)
        if run.dt > stable * (1 + 1e-9) and warn:
            warnings.warn(f"run.dt = {run.dt:.4g} s is above the stable step {stable:.4g} s "
                          f"(CFL {fluid.warn_cfl} of fluid.integrator = {fluid.integrator!r}); "
                          "the run may blow up", stacklevel=3)
        return run.dt
    if run.dt is not None:
        return run.dt
    f2 = max(structure.natural_frequencies)
    return min(run.output_every, 1.0 / (50.0 * f2))
