"""A step of the structure alone: the coupled step with no contact rows.

The same Newton as the coupled step (newton.ContactNewton: StoppingTest, TangentPolicy, the
cap reported, not raised) on the structure's own distribution, through ``PlainSystem``: K's
LU (MUMPS) kept across iterations and steps while the tangent policy allows, one solve per
iteration.  Uses of the structure only the protocol fsi.interfaces.Structure.
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from fsi.coupling.newton import (ContactNewton, NewtonResult, StoppingTest, TangentPolicy,
                                 displacement_scale, shortest_segment)
from fsi.coupling.rows import ContactRows
from fsi.coupling.solution import Rows, Solution
from fsi.plumbing import lu_ksp


class PlainSystem:
    """K δU = r with K's factorisation kept (``keeps_factor``): the coupled system's calls
    (system.py) for a step without contacts."""

    keeps_factor = True

    def __init__(self, package: str = "mumps"):
        self.package = package
        self.ksp = None
        self.calls = {"factorisations": 0, "solves": 0, "multi_solves": 0}

    def begin_step(self, rows) -> None:
        if len(rows):
            raise ValueError("PlainSystem solves the structure alone (no contact rows)")

    def factor(self, K) -> None:
        if self.ksp is None:
            self.ksp = lu_ksp(K.getComm(), K, self.package)
            self.dU = K.createVecRight()
            self.scatter, self.dU_all = PETSc.Scatter.toAll(self.dU)
        self.ksp.setOperators(K)
        self.ksp.setUp()
        self.calls["factorisations"] += 1

    def residual(self, r) -> None:
        self._r = r

    def solve(self, rows: Rows) -> Solution:
        self.ksp.solve(self._r, self.dU)
        if self.ksp.getConvergedReason() < 0:
            raise RuntimeError(f"LU ({self.package}) failed on the structure's tangent "
                               f"(reason {self.ksp.getConvergedReason()})")
        self.calls["solves"] += 1
        return Solution(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 4)))

    def increment(self):
        self.scatter.scatter(self.dU, self.dU_all, addv=PETSc.InsertMode.INSERT,
                             mode=PETSc.ScatterMode.FORWARD)
        return self.dU, self.dU_all.getArray(readonly=True)


def no_contacts(dt: float) -> ContactRows:
    z = np.zeros
    return ContactRows(z((0, 4), np.int64), z(0), z((0, 2)), z((0, 2)), z(0), z(0), z(0), z((0, 4)), dt=dt)


class StructureStep:
    """``step(dt, t_new)``: begin_step, the Newton on no contacts, end_step (module doc)."""

    def __init__(self, S, comm, newton_tol: float = 1e-9, newton_max_iter: int = 25, package: str = "mumps"):
        self.S, self.scale = S, displacement_scale
        self.system = PlainSystem(package)
        self.newton = ContactNewton(S, self.system, StoppingTest(newton_tol, newton_max_iter),
                                    TangentPolicy(False), comm, element_size=shortest_segment(S.surface()))
        self.newton_max_iter = int(newton_max_iter)

    def step(self, dt: float, t_new: float) -> NewtonResult:
        self.S.begin_step(dt, t_new)
        res = self.newton.solve(no_contacts(dt), self.scale(self.S.surface()), dt)
        self.S.end_step()
        return res

    def get_state(self) -> dict:
        return self.newton.get_state()

    def set_state(self, state: dict) -> None:
        self.newton.set_state(state)
