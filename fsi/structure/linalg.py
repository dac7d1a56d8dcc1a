"""The structure's linear algebra: PETSc objects made once and refilled (plumbing).

``Algebra`` holds the effective tangent K_eff, the consistent mass M and the tangent at rest
K0 (one sparsity pattern, made from the tangent form), the residual and increment vectors,
and a MUMPS LU of K_T for the static load stepping (newton.py).  Every assembly goes into these
objects (fem_helpers' assemble-into calls, no allocation per call); vector and scalar forms
of a structure that is whole on this rank are evaluated by their FFCx kernels from numba
(fsi.structure.assembly.CellForm) when ``cell_kernels`` is set.  A ``Timers``
(fsi.timing) counts the assemblies under ``structure.residual`` / ``structure.tangent``.
"""
from __future__ import annotations

import numpy as np
from petsc4py import PETSc

import dolfinx.fem.petsc  # noqa: F401  (fem.petsc)

from fsi.plumbing import lu_ksp
from fsi.structure import fem_helpers as fh

_SAME = PETSc.Mat.Structure.SAME_NONZERO_PATTERN


class Algebra:
    """The PETSc objects of one structure (module doc).  ``forms``: forms.StructureForms;
    ``bcs`` the clamp's conditions, ``bc_local`` its owned unrolled DOFs."""

    def __init__(self, forms, bcs, bc_local, comm, timers=None):
        self.forms, self.bcs, self.bc_local, self.comm = forms, bcs, bc_local, comm
        self.timers = timers
        self.K = dolfinx.fem.petsc.create_matrix(forms.tangent)
        self.M = dolfinx.fem.petsc.create_matrix(forms.mass)
        self.K0 = dolfinx.fem.petsc.create_matrix(forms.tangent)
        fh.assemble_matrix_into(self.M, forms.mass, bcs, 0.0)
        fh.assemble_matrix_into(self.K0, forms.tangent, bcs, 0.0)     # at uK = 0
        self.f = dolfinx.fem.petsc.create_vector(forms.f_int)          # assembled vector forms
        self.r = self.K.createVecLeft()
        self.dU = self.K.createVecRight()
        self.w = self.K.createVecRight()
        self.tmp = self.K.createVecLeft()
        self.rstart = self.K.getOwnershipRange()[0]
        self.ksp = lu_ksp(comm, self.K, prefix="fsi_structure_")
        self.cell_forms = {}

    def use_cell_kernels(self, V, on: bool) -> None:
        """Evaluate the residual and power forms by their kernels from numba (``on``, and the
        structure whole on this rank; a coupled run, which has numba loaded anyway)."""
        if on and self.comm.Get_size() == 1:
            from fsi.structure.assembly import CellForm
            for form in (self.forms.residual, self.forms.power):
                if form is not None:
                    self.cell_forms[id(form)] = CellForm(form, V)

    def _time(self, label: str):
        if self.timers is not None:
            self.timers.start(label)

    def _stop(self):
        if self.timers is not None:
            self.timers.stop()

    def vector(self, form, vec=None) -> np.ndarray:
        """The local values of the assembled vector form (into ``vec``, default ``self.f``)."""
        vec = self.f if vec is None else vec
        cf = self.cell_forms.get(id(form))
        if cf is None:
            return fh.assemble_vector_into(vec, form).array
        out = vec.array
        out[:] = 0.0
        return cf.vector(out)

    def scalar(self, form) -> float:
        """The scalar form over the whole structure."""
        cf = self.cell_forms.get(id(form))
        if cf is None:
            return fh.assemble_scalar(form, self.comm)
        return cf.scalar()

    def residual(self, form, f_eq: np.ndarray) -> PETSc.Vec:
        """r = f_eq - (the vector form), 0 on clamped rows."""
        self._time("structure.residual")
        f = self.vector(form)
        r = self.r.array
        np.subtract(f_eq, f[:len(r)], out=r)
        r[self.bc_local] = 0.0
        self._stop()
        return self.r

    def tangent(self, form, cm: float, point=()) -> PETSc.Mat:
        """K = the bilinear form (clamped rows/columns identity) + cm M, its coefficients set
        first from ``point``: pairs (Function, values of its first entries; None: skip)."""
        self._time("structure.tangent")
        for f, arr in point:
            if f is not None and arr is not None and len(arr):
                f.x.array[:len(arr)] = arr
                if len(arr) < len(f.x.array):
                    f.x.scatter_forward()
        fh.assemble_matrix_into(self.K, form, self.bcs, 1.0)
        if cm:
            self.K.axpy(cm, self.M, _SAME)
        self._stop()
        return self.K

    def factorise(self) -> None:
        self.ksp.setOperators(self.K)
        self.ksp.setUp()

    def solve(self) -> PETSc.Vec:
        """dU = K^-1 r with the last factorisation."""
        self.ksp.solve(self.r, self.dU)
        return self.dU

    def mass_solve(self, b: np.ndarray) -> np.ndarray:
        """M^-1 b on the free DOFs (clamped rows identity; b's clamped entries should be 0)."""
        M1 = self.M.copy()
        M1.zeroRowsColumns((self.rstart + self.bc_local).astype(PETSc.IntType), 1.0)
        rhs, x = M1.createVecLeft(), M1.createVecRight()
        rhs.array[:] = b
        ksp = lu_ksp(self.comm, M1, prefix="fsi_structure_mass_")
        ksp.solve(rhs, x)
        out = x.array.copy()
        ksp.destroy()
        M1.destroy()
        return out

    def mass_product(self, v: np.ndarray) -> np.ndarray:
        """M v (owned entries)."""
        self.w.array[:] = v
        self.M.mult(self.w, self.tmp)
        return self.tmp.array
