"""The coupled saddle-point system of Eq. 14 (paper Appendix A4–A9, A16; METHOD.md §3).

Sign convention, from the contact potential (A4–A8).  For contact p with segment A–B,
ξ and outward normal n frozen at detection (the paper's iterate i−1), the gap increment is

    g_p = n·(Δu_p − Δu_C),   Δu_C = (1 − ξ) ΔU_A + ξ ΔU_B,

and the SSOSD target (Eq. 15) is g_p = newΔ_p.  With λ_p ≥ 0 the compressive normal
force (pushing the particle out along +n and the structure in along −n), the potential

    Π_new = Π_s(ΔU) + Σ_p ½ μ_p |Δu_p|² − Σ_p λ_p (g_p − newΔ_p),   μ_p = 2 m_p/Δt²  (A16)

is stationary at

    K ΔU          + Cs^T λ = r_s        (structure: force −λ_p n shared (1−ξ), ξ by A, B)
    μ Δu_p        − n λ_p  = 0          (particle: pushed out by λ_p n)
    Cs ΔU − n·Δu_p          = −newΔ     (constraint)

with Cs_p = [(1−ξ)n on A's DOFs, ξ n on B's], i.e. the paper's rows B of Eq. 14 with the
sign of λ chosen so that the matrix is symmetric and λ ≥ 0 is compressive.  K and r_s are
the structure's effective tangent and r = −residual from ``S.assemble()``; under Newton the
unknowns are the increments (δU, δu_p) of one iteration and the TOTAL λ (the structure's
residual does not contain the contact force), so the particle and constraint right-hand
sides carry what earlier iterations already moved (see ``Rows.r_p``, ``Rows.r_l``).

Friction (optional) changes only the direction of the force, n → w = n − μ_f s t (see
coupler.py); the constraint rows keep n (n·w = 1), so the system becomes unsymmetric.

Two solvers of the same system, selectable, checked equal in the tests:

* ``NestSystem`` — as the paper: blocks [[K, 0, Ws^T], [0, μI, −W_p^T], [Cs, −N_p, 0]] in
  a PETSc MatNest (K is the structure's matrix, refilled by it; the particle/contact blocks
  are rebuilt from CSR arrays each step, their size being the number of contacts), then
  ``convert('aij')`` and MUMPS LU.  Each rank owns the rows of its own particles and
  contacts; structure rows follow K's distribution.
* ``CondensedSystem`` — the same system with the diagonal particle block and the λ's
  eliminated exactly (Schur complement; one contact per particle, |n| = 1):

      λ_p  = μ_p (Cs_p δU − r_l,p) − n·r_p,p
      (K + Ws^T diag(μ) Cs) δU = r_s + Ws^T (μ r_l + n·r_p)
      δu_p = (r_p,p + λ_p w_p)/μ_p

  The contact adds μ_p = 2m_p/Δt² springs inside K's own sparsity pattern (A and B belong
  to one element), so K's pattern, its MUMPS symbolic analysis and all work objects are
  made once and refilled; only a numeric factorisation per solve.  Default.  On one rank
  the factorisation is PETSc's native sparse LU by default (``factor="auto"``): at ~1100
  DOFs MUMPS's per-factorisation overhead is ~3 ms against ~0.7 ms (measured, bench.py);
  MUMPS on several ranks or on request.

Both take the contact data replicated on every rank (``Rows``: a few hundred contacts,
gathered once per step), so the active-set decisions are identical on all ranks.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from petsc4py import PETSc

from fsi.coupling import kernels


@dataclass
class Rows:
    """Active contacts (replicated on all ranks, ordered by rank then local order)."""
    dofs: np.ndarray      # (c,4) global DOFs [A_x, A_y, B_x, B_y]
    cs: np.ndarray        # (c,4) constraint coefficients [(1−ξ)n, ξ n]
    ws: np.ndarray        # (c,4) force coefficients [(1−ξ)w, ξ w]
    n: np.ndarray         # (c,2)
    w: np.ndarray         # (c,2) force direction on the particle (n without friction)
    mu: np.ndarray        # (c,) 2 m_p / Δt²
    r_p: np.ndarray       # (c,2) particle RHS: −μ (Δu_p already applied this step)
    r_l: np.ndarray       # (c,) constraint RHS: −newΔ + n·Δu_p,acc − Cs ΔU_acc
    offset: int = 0       # first row of this rank's contacts (NestSystem)
    count: int = -1       # number of this rank's contacts (NestSystem)

    def __len__(self):
        return len(self.mu)

    def subset(self, keep: np.ndarray, offset: int, count: int) -> "Rows":
        return Rows(self.dofs[keep], self.cs[keep], self.ws[keep], self.n[keep], self.w[keep],
                    self.mu[keep], self.r_p[keep], self.r_l[keep], offset, count)


def recover(rows: Rows, dUd: np.ndarray):
    """λ and δu_p of the active ``rows`` from δU at their DOFs ``dUd`` (c,4):
    λ_p = μ_p (Cs_p δU − r_l,p) − n·r_p,p,  δu_p = (r_p,p + λ_p w_p)/μ_p."""
    cdu = np.einsum("ij,ij->i", rows.cs, dUd)
    lam = rows.mu * (cdu - rows.r_l) - np.einsum("ij,ij->i", rows.n, rows.r_p)
    dup = (rows.r_p + lam[:, None] * rows.w) / rows.mu[:, None]
    return lam, dup


def _mumps_ksp(comm, A, package: str = "mumps") -> PETSc.KSP:
    ksp = PETSc.KSP().create(comm)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    pc.setFactorSolverType(package)
    ksp.setOperators(A)
    return ksp


class _Base:
    def __init__(self, comm, factor: str = "auto"):
        self.comm = comm
        self.factor = factor
        self.timings = {"assemble": 0.0, "factor_solve": 0.0}
        self._K = None

    def _setup(self, K):
        if self._K is not None and K.handle == self._K.handle:
            return
        self._K = K
        self.comm = K.getComm()
        self.rstart, self.rend = K.getOwnershipRange()
        self.N = K.getSize()[0]
        self.dU = K.createVecRight()
        self.b = K.createVecLeft()
        self.scatter, self.dU_all = PETSc.Scatter.toAll(self.dU)
        self._on_setup(K)

    def _on_setup(self, K):
        pass

    def gather_dU(self, dU) -> np.ndarray:
        self.scatter.scatter(dU, self.dU_all, addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        return self.dU_all.getArray(readonly=True)

    def recover(self, rows: Rows, dU_all: np.ndarray):
        """λ and δu_p from δU (exact for both backends: same equations)."""
        return recover(rows, dU_all[rows.dofs])


class CondensedSystem(_Base):
    """Exact Schur condensation of Eq. 14 onto the structure's DOFs (see module doc)."""

    def _on_setup(self, K):
        self.Kc = K.duplicate(copy=True)
        self.Kc.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
        pkg = self.factor
        if pkg == "auto":      # serial: PETSc's own sparse LU (nested dissection) — same
            pkg = "mumps" if self.comm.getSize() > 1 else "petsc"   # factors, less overhead
        self.package = pkg
        self.ksp = _mumps_ksp(self.comm, self.Kc, pkg)
        self.ksp_plain = None

    def solve(self, K, r, rows: Rows):
        """Returns (δU Vec, δU gathered ndarray, λ (c,), δu_p (c,2))."""
        t0 = time.perf_counter()
        self._setup(K)
        K.copy(self.Kc, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        r.copy(self.b)
        c = len(rows)
        if c:
            own = (rows.dofs >= self.rstart) & (rows.dofs < self.rend)          # (c,4)
            # K_c += Ws^T μ Cs : row (p, i) -> dof_i, columns dofs_p[0:4], values ws_i μ cs_j
            vals = rows.ws[:, :, None] * (rows.mu[:, None, None] * rows.cs[:, None, :])   # (c,4,4)
            sel = own.ravel()
            rmap = rows.dofs.ravel()[sel].astype(PETSc.IntType)
            cols = np.repeat(rows.dofs[:, None, :], 4, axis=1).reshape(-1, 4)[sel]
            v = vals.reshape(-1, 4)[sel]
            m = len(rmap)
            if m:
                indptr = (4 * np.arange(m + 1)).astype(PETSc.IntType)
                self.Kc.setValuesIJV(indptr, cols.ravel().astype(PETSc.IntType), v.ravel(),
                                     addv=PETSc.InsertMode.ADD_VALUES, rowmap=rmap)
                coef = rows.mu * rows.r_l + np.einsum("ij,ij->i", rows.n, rows.r_p)
                bv = (rows.ws * coef[:, None]).ravel()[sel]
                self.b.setValues(rmap, bv, addv=PETSc.InsertMode.ADD_VALUES)
        self.Kc.assemble()
        self.b.assemble()
        t1 = time.perf_counter()
        self.ksp.solve(self.b, self.dU)
        if self.ksp.getConvergedReason() < 0:
            raise RuntimeError(f"MUMPS failed on the coupled system (reason {self.ksp.getConvergedReason()})")
        t2 = time.perf_counter()
        dU_all = self.gather_dU(self.dU)
        lam, dup = self.recover(rows, dU_all) if c else (np.zeros(0), np.zeros((0, 2)))
        self.timings["assemble"] += t1 - t0
        self.timings["factor_solve"] += t2 - t1
        return self.dU, dU_all, lam, dup


class NestSystem(_Base):
    """Eq. 14 as a MatNest [[K, 0, Ws^T], [0, μI, −W_p^T], [Cs, −N_p, 0]] → AIJ → MUMPS."""

    def solve(self, K, r, rows: Rows):
        t0 = time.perf_counter()
        self._setup(K)
        comm = self.comm
        c = len(rows)
        if c == 0:
            if getattr(self, "ksp_plain", None) is None:
                self.ksp_plain = _mumps_ksp(comm, K)
            self.ksp_plain.setOperators(K)
            t1 = time.perf_counter()
            self.ksp_plain.solve(r, self.dU)
            t2 = time.perf_counter()
            self.timings["assemble"] += t1 - t0
            self.timings["factor_solve"] += t2 - t1
            return self.dU, self.gather_dU(self.dU), np.zeros(0), np.zeros((0, 2))
        off, cl = rows.offset, (rows.count if rows.count >= 0 else c)
        nloc = self.rend - self.rstart
        loc = slice(off, off + cl)
        ar = np.arange(cl)
        # (0,2): Ws^T, rows = structure DOFs owned here, columns = all contacts
        own = (rows.dofs >= self.rstart) & (rows.dofs < self.rend)
        ci = np.repeat(np.arange(c)[:, None], 4, axis=1)[own]
        A02 = sp.csr_matrix((rows.ws[own], (rows.dofs[own] - self.rstart, ci)), shape=(nloc, c))
        # (2,0): Cs, rows = this rank's contacts
        A20 = sp.csr_matrix((rows.cs[loc].ravel(), (np.repeat(ar, 4), rows.dofs[loc].ravel())), shape=(cl, self.N))
        # (1,1): μ I on the particle DOFs; (1,2): −w; (2,1): −n
        mu2 = np.repeat(rows.mu[loc], 2)
        A12 = sp.csr_matrix((-rows.w[loc].ravel(), (np.arange(2 * cl), np.repeat(off + ar, 2))), shape=(2 * cl, c))
        A21 = sp.csr_matrix((-rows.n[loc].ravel(), (np.repeat(ar, 2), 2 * off + np.arange(2 * cl))), shape=(cl, 2 * c))

        def mat(a, rsz, csz):
            a.sum_duplicates()
            a.sort_indices()
            return PETSc.Mat().createAIJ(size=(rsz, csz), csr=(a.indptr.astype(PETSc.IntType),
                                                               a.indices.astype(PETSc.IntType), a.data), comm=comm)
        ncol_s = K.getSizes()[1]
        m02 = mat(A02, (nloc, self.N), (cl, c))
        m20 = mat(A20, (cl, c), ncol_s)
        Mp = mat(sp.csr_matrix((mu2, (np.arange(2 * cl), 2 * off + np.arange(2 * cl))), shape=(2 * cl, 2 * c)),
                 (2 * cl, 2 * c), (2 * cl, 2 * c))
        m12 = mat(A12, (2 * cl, 2 * c), (cl, c))
        m21 = mat(A21, (cl, c), (2 * cl, 2 * c))
        nest = PETSc.Mat().createNest([[K, None, m02], [None, Mp, m12], [m20, m21, None]], comm=comm)
        isr = nest.getNestISs()[0]
        A = nest.convert("aij", out=PETSc.Mat())        # a new AIJ (MAT_INITIAL_MATRIX)
        x, b = A.createVecs()
        b.setValues(isr[0].getIndices(), r.getArray(readonly=True))
        b.setValues(isr[1].getIndices(), rows.r_p[loc].ravel())
        b.setValues(isr[2].getIndices(), rows.r_l[loc])
        b.assemble()
        t1 = time.perf_counter()
        ksp = _mumps_ksp(comm, A)
        ksp.solve(b, x)
        if ksp.getConvergedReason() < 0:
            raise RuntimeError(f"MUMPS failed on the coupled system (reason {ksp.getConvergedReason()})")
        t2 = time.perf_counter()
        xa = x.getArray(readonly=True)
        lo = x.getOwnershipRange()[0]
        self.dU.setArray(xa[isr[0].getIndices() - lo])
        lam_loc = xa[isr[2].getIndices() - lo].copy()
        dup_loc = xa[isr[1].getIndices() - lo].reshape(-1, 2).copy()
        if comm.getSize() > 1:
            mc = comm.tompi4py()
            lam, dup = np.concatenate(mc.allgather(lam_loc)), np.vstack(mc.allgather(dup_loc))
        else:
            lam, dup = lam_loc, dup_loc
        dU_all = self.gather_dU(self.dU)
        for o in (ksp, A, nest, m02, m20, Mp, m12, m21, x, b):
            o.destroy()
        self.timings["assemble"] += t1 - t0
        self.timings["factor_solve"] += t2 - t1
        return self.dU, dU_all, lam, dup


class WoodburySystem:
    """Serial fast path: the condensed system of ``CondensedSystem`` solved through a
    factorisation of K alone that is kept across Newton iterations and time steps, the
    contact springs entering by the Sherman–Morrison–Woodbury identity on the wetted DOFs.

    The contact adds W^T D C to K (rows C_p = Cs_p, W_p = Ws_p, D = diag(μ)); they touch
    only the t wetted DOFs T of the active contacts.  With Z = K^{-1} E_S for all wetted
    DOFs S (computed once per factorisation of K), G = E_S^T Z (the surface compliance) and
    y = K^{-1} r + Z_T q, q = W_T^T (μ r_l + n·r_p) (the contact part of the RHS):

        δU = y − Z_T x,   x = (I + P G_TT)^{-1} P y_T        (t-form, P = W_T^T D C_T)
                          x = W_T^T (D^{-1} + C_T G_TT W_T^T)^{-1} C_T y_T   (c-form)

    whichever of t, c (number of active contacts) is smaller; the small dense matrix is
    factorised once per active set of the step and reused by the Newton iterations.  Per
    active-set pass only the values of δU at the contacts' DOFs are formed
    (E_D^T δU = y_D + G_D,T (q − x), as one s × s product); the full δU (one N × s product)
    once per Newton iteration (``expand``).  C_T and W_T are formed as small dense matrices,
    so every product is one BLAS call.  Exact for the factorised K (checked
    against CondensedSystem in the tests).  The coupler refreshes K (``refresh``) when the
    step size changes, Newton's residual contracts by less than 0.1 per iteration, or by the
    ski-rental rule of coupler.py (the extra iterations have cost more than a refresh); between
    refreshes the structure's part of Newton is a modified Newton (the contact part is
    always exact), converged to the same tolerance.  SuperLU (scipy) factorises K.
    """

    def __init__(self, comm, factor: str = "auto"):
        self.comm = comm
        self.timings = {"assemble": 0.0, "factor_solve": 0.0, "refresh": 0.0}
        self.refreshes = 0
        self.lu = None
        self.dt = None
        self._yr = None
        self._small = {}
        self._colD = np.zeros(0, dtype=np.int64)

    def refresh(self, K, surface_dofs: np.ndarray):
        """Factorise K (a sequential AIJ) and compute Z = K^{-1} E_S for the wetted DOFs."""
        import scipy.sparse.linalg as spla
        t0 = time.perf_counter()
        ia, ja, a = K.getValuesCSR()
        n = K.getSize()[0]
        A = sp.csr_matrix((a, ja, ia), shape=(n, n)).tocsc()
        self.lu = spla.splu(A)
        self.N = n
        S = np.unique(np.asarray(surface_dofs, dtype=np.int64).ravel())
        self.S = S
        self.col = np.full(n, -1, dtype=np.int64)
        self.col[S] = np.arange(len(S))
        E = np.zeros((n, len(S)))
        E[S, np.arange(len(S))] = 1.0
        self.Z = np.ascontiguousarray(self.lu.solve(E))        # (N, s)
        self.G = np.ascontiguousarray(self.Z[S, :])            # (s, s)
        if not hasattr(self, "dU"):
            self.dU = K.createVecRight()
        self.refreshes += 1
        self._small = {}
        self.timings["refresh"] += time.perf_counter() - t0

    def new_step(self, dofs_all: np.ndarray):
        """Contacts of a new step (their DOFs, (C,4)): drop the cached small factors."""
        self._small = {}
        self._dofs_all = dofs_all
        self._colD = self.col[dofs_all.ravel()]                # −1: clamped / not wetted (Z row 0)

    def set_rhs(self, r):
        """y_r = K^{-1} r for this Newton iteration (reused by every active-set pass)."""
        t0 = time.perf_counter()
        self._r = np.array(r.getArray(readonly=True), dtype=np.float64)
        self._yr = self.lu.solve(self._r)
        self._corr = None
        self.timings["factor_solve"] += time.perf_counter() - t0

    def _factor_small(self, rows: Rows):
        """The small dense system of an active set: C_T, W_T (c × t, dense; t wetted DOFs T
        touched by the active contacts), G_TT and the LU factors of the c- or t-form matrix."""
        import scipy.linalg as sla
        cols = self.col[rows.dofs]                             # (c,4), −1 on DOFs not in S
        ok = (cols >= 0) & ((rows.cs != 0.0) | (rows.ws != 0.0))
        T, inv = np.unique(cols[ok], return_inverse=True)
        t = len(T)
        c = len(rows)
        f = {"T": T, "t": t}
        if t == 0:
            return f
        li = np.zeros(cols.shape, dtype=np.int64)
        li[ok] = inv
        cs = np.where(ok, rows.cs, 0.0)
        ws = np.where(ok, rows.ws, 0.0)
        flat = (np.arange(c)[:, None] * t + li).ravel()
        Cm = np.bincount(flat, cs.ravel(), c * t).reshape(c, t)    # C_T (dense, for the solves)
        Wm = np.bincount(flat, ws.ravel(), c * t).reshape(c, t)    # W_T
        GTT = np.ascontiguousarray(self.G[np.ix_(T, T)])
        f.update(Cm=Cm, Wm=Wm, GTT=GTT)
        f["form"] = "c" if c < t else "t"
        cap = kernels.capacitance(li, cs, ws, np.ascontiguousarray(rows.mu, dtype=np.float64), GTT, c < t)
        f["lu"] = sla.lu_factor(cap, check_finite=False)
        return f

    def solve(self, K, r, rows: Rows, key=None):
        """δU at the DOFs of all the step's contacts (``new_step``), (C,4), for
        the factorised K and the active ``rows`` (see class doc); ``set_rhs(r)`` first.
        ``key`` identifies the active set (cached small factor).  Returns δU at the
        contacts' DOFs (C,4); λ, δu_p follow from ``recover``; ``expand`` gives the full δU."""
        import scipy.linalg as sla
        t0 = time.perf_counter()
        c = len(rows)
        f = self._small.get(key) if key is not None else None
        if f is None:
            f = self._factor_small(rows) if c else {"t": 0}
            if key is not None:
                self._small[key] = f
        yr = self._yr
        D = self._dofs_all
        if c and f["t"]:
            T, Cm, Wm = f["T"], f["Cm"], f["Wm"]
            coef = rows.mu * rows.r_l + np.einsum("ij,ij->i", rows.n, rows.r_p)
            q = Wm.T @ coef
            yT = yr[self.S[T]] + f["GTT"] @ q
            cy = Cm @ yT                                                   # C_T y_T
            if f["form"] == "c":
                x = Wm.T @ sla.lu_solve(f["lu"], cy, check_finite=False)
            else:
                x = sla.lu_solve(f["lu"], Wm.T @ (rows.mu * cy), check_finite=False)
            zs = np.zeros(len(self.S))
            zs[T] = q - x                                      # the correction on S's columns
            self._corr = zs
        else:
            self._corr = None
        dUd = yr[D.ravel()]                                    # D: (C, 4), C may be 0
        if self._corr is not None and len(D):
            g = self.G @ self._corr                            # E_S^T Z z at the wetted DOFs
            cD = self._colD
            dUd = dUd + np.where(cD >= 0, g[np.maximum(cD, 0)], 0.0)
        dUd = dUd.reshape(D.shape)
        self.timings["factor_solve"] += time.perf_counter() - t0
        return dUd

    def expand(self):
        """Full δU of the last solve, y_r + Z z (Vec, ndarray)."""
        t0 = time.perf_counter()
        if self._corr is None:
            dU_all = self._yr
        else:
            dU_all = self._yr + self.Z @ self._corr
        self.dU.setArray(dU_all)
        self.timings["factor_solve"] += time.perf_counter() - t0
        return self.dU, dU_all


def make_system(comm, method: str = "condensed", factor: str = "auto"):
    """``factor`` for the condensed system: "mumps", "petsc" (serial only) or "auto"
    (petsc on one rank, mumps on several).  The nest system (zero λλ block, needs
    pivoting) always uses MUMPS."""
    if method == "auto":
        method = "woodbury" if comm.Get_size() == 1 else "condensed"
    if method == "woodbury":
        if comm.Get_size() > 1:
            raise ValueError("the woodbury coupled-system method is serial (use condensed)")
        return WoodburySystem(comm, factor)
    if method == "condensed":
        return CondensedSystem(comm, factor)
    if method == "nest":
        return NestSystem(comm)
    raise ValueError(f"unknown coupled-system method {method!r} (condensed, nest)")
