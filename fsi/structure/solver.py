"""``StructureSolver``: plane-strain, total-Lagrangian, hyperelastic FEM in dolfinx.

    M a + C v + f_int(u) = f_ext(t),   C v = b0 M v + b1 f_d(u, v)   (METHOD.md Sec. 2, Eq. 12-13)

The solver is assembled from parts, each in its own module:

    forms.py     the weak forms as mathematics (f_int from P = dpsi/dF, f_d, m, loads, R, K_eff)
    dynamics.py  Newmark / Wilson-theta (Integrator: u_n, v_n, a_n and the affine maps), Rayleigh fit
    linalg.py    PETSc objects made once and refilled (K_eff, M, K0, r, dU, MUMPS)
    state.py     the checkpoint record StructureState, the damping and traction work
    output.py    probes at material points, XDMF frames
    modal.py     the first natural frequencies (K0, M), for the damping fit

A dynamic step is split in parts (the protocol fsi.interfaces.Structure), and the Newton
around them is the coupled one, also for the structure alone (fsi.coupling.structure_step:
the coupled step with no contact rows)::

    S.begin_step(dt, t_new)            # predictor U0 = u_n + dt v_n
    while not converged:
        K, r = S.assemble()            # K = dR/dU (clamped rows/cols identity), r = -R(U)
        ... solve K dU = r (+ constraints) ...
        S.apply_increment(dU)          # U += dU
    S.end_step()                       # v, a at t_new; time and step count advance

The unknown is always U = u_{n+1}: ``surface()`` and the probes see u_{n+1}.  With
Wilson-theta the equation (and so r) holds at ``S.equation_time`` = t_n + theta dt.
``assemble(matrix=False)`` refreshes r only.  Per Newton iteration the cost is one vector
assembly of the dynamic residual (in a coupled run by the form's generated kernel from
numba, fsi.structure.assembly) and one back-substitution; when the tangent is re-assembled
is the coupled Newton's choice (fsi.coupling.newton.TangentPolicy).  Static analysis
(``solve_static``, newton.py) has its own full Newton on K_T without inertia.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from fsi.errors import CaseError
from fsi.interfaces import Surface
from fsi.structure import dolfinx_compat as compat
from fsi.structure import fem_helpers as fh
from fsi.structure import dynamics, forms as sforms, modal, newton
from fsi.structure.boundary import update_points, wetted_surface
from fsi.structure.linalg import Algebra
from fsi.structure.mesh import build as build_mesh
from fsi.structure.output import FrameWriter, Probes
from fsi.structure.state import StructureState, WorkAccount

import dolfinx.fem as fem


class StructureSolver:
    """See INTERFACES.md.  All methods are collective."""

    def __init__(self, cfg, gravity=(0.0, 0.0), comm=None, analysis: str = "dynamic", *,
                 eigen_method: str = "auto", jit_options: dict | None = None,
                 cell_kernels: bool = False, timers=None):
        self.cfg, self.comm = cfg, comm if comm is not None else MPI.COMM_WORLD
        if analysis not in ("dynamic", "static"):
            raise ValueError(f"analysis {analysis!r}")
        self.analysis, self.eigen_method = analysis, eigen_method
        self._space()
        self._clamp(analysis)
        fs = self.forms = sforms.elastic(cfg, self.V, self.mesh, self.mesh_data, self.u,
                                         gravity, jit_options)
        self.ueq, self._Ueq = fs.ueq, fs.ueq.x.array
        self.la = Algebra(fs, self.bcs, self._bc_local, self.comm, timers=timers)
        self.K, self.M, self.K0, self._r, self._dU = self.la.K, self.la.M, self.la.K0, self.la.r, self.la.dU
        self._rstart = self.la.rstart
        self._f_grav = self._dead_load(fs.gravity)
        self._f_loads = [self._dead_load(f) for f in fs.tractions]
        self._f_ext = dynamics.DeadLoads(self._f_grav, self._f_loads, cfg.loads)     # f_ext(t)
        self._freqs, self.rayleigh = None, (0.0, 0.0)
        if analysis == "dynamic" and cfg.damping_ratio > 0.0:
            w1, w2 = 2.0 * np.pi * self.natural_frequencies[:2]
            self.rayleigh = dynamics.rayleigh_coefficients(cfg.damping_ratio, w1, w2)
        sforms.add_dynamics(fs, self.rayleigh, analysis == "dynamic")
        self._damp = fs.veq is not None
        self.veq, self._acc, self._ud, self._vd = fs.veq, fs.acc, fs.ud, fs.vd
        self._accv = fs.acc.x.array
        self._res_dyn_form, self._f_int_form, self._mass_form = fs.residual, fs.f_int, fs.mass
        self._power_form = fs.power
        self.la.use_cell_kernels(self.V, cell_kernels)
        n = len(self._U)
        self.integrator = dynamics.Integrator(cfg.integrator, cfg.wilson_theta, self.rayleigh[0], n, cell_kernels)
        self._kav = self.integrator.kav
        self._feq = np.zeros(self._nown)
        self.works = WorkAccount(fs, self.la, self._f_ext, self.comm)
        self.t, self.steps, self.equation_time = 0.0, 0, 0.0
        self._dt, self._static_factor = None, None
        self._surface, self._frames = None, None
        self.probes = Probes(self.mesh, self.comm, {"displacement": self.u, "velocity": self.v,
                                                    "acceleration": self.a})
        if analysis == "dynamic":
            self._initial_acceleration()
        self._moving_clamp = None          # clamped edges that follow a wall (moving_clamp.py)
        if getattr(cfg.geometry, "clamp_motion", None) is not None and analysis == "dynamic":
            from fsi.structure.moving_clamp import MovingClamp
            self._moving_clamp = MovingClamp(self, cfg.geometry.clamp_motion)
            self._moving_clamp.start(self)

    # ==================================================================== set-up
    def _space(self):
        """The mesh, the vector space, u, v, a and their value arrays (views fixed for the run)."""
        self.mesh_data = build_mesh(self.cfg.geometry, self.comm)
        self.mesh = self.mesh_data.mesh
        V = self.V = compat.vector_space(self.mesh, self.cfg.geometry.degree)
        self._bs = V.dofmap.index_map_bs
        self._nown = V.dofmap.index_map.size_local * self._bs
        self.ndofs = V.dofmap.index_map.size_global * self._bs
        self.u, self.v, self.a = (fem.Function(V, name=s) for s in ("displacement", "velocity", "acceleration"))
        self._U, self._V, self._A = self.u.x.array, self.v.x.array, self.a.x.array

    def _clamp(self, analysis):
        edges = self.cfg.geometry.clamped
        facets = np.concatenate([self.mesh_data.edge_facets(e) for e in edges]
                                or [np.zeros(0, np.int32)]).astype(np.int32)
        self.bc, self._bc_local = fh.clamp(self.V, facets)       # the bc; its owned DOFs, unrolled
        self.bcs = [self.bc]
        if self.comm.allreduce(len(self._bc_local)) == 0 and analysis == "static":
            raise CaseError("structure.geometry.clamped", list(edges), "at least one clamped edge for a static analysis")

    def _dead_load(self, form) -> np.ndarray:
        f = self.la.vector(form).copy()
        f[self._bc_local] = 0.0
        return f

    def _norm(self, a: np.ndarray) -> float:
        s = float(np.dot(a, a))
        if self.comm.size > 1:
            s = self.comm.allreduce(s)
        return s ** 0.5

    def _initial_acceleration(self):
        """a0 = M^-1 (f_ext(0) - f_int(u0) - C v0) so that the integrator starts in
        equilibrium (the average-acceleration rule otherwise oscillates)."""
        rhs = self._f_ext(self.t) - fh.assemble_vector_into(self.la.f, self._f_int_form).array
        if self.rayleigh[1] or self.rayleigh[0]:
            mv = self.la.mass_product(self._V[:self._nown])
            rhs -= self.rayleigh[0] * mv + self._damping_force(self._U, self._V)
        rhs[self._bc_local] = 0.0
        self._A[:self._nown] = self.la.mass_solve(rhs)
        self.a.x.scatter_forward()

    def _damping_force(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """b1 f_d(u, v) (owned entries) for local arrays u, v (ghosts included); 0 undamped."""
        if not self._damp:
            return np.zeros(self._nown)
        self._ud.x.array[:] = u
        self._vd.x.array[:] = v
        return fh.assemble_vector_into(self.la.f, self.forms.damping).array.copy()

    @property
    def natural_frequencies(self) -> np.ndarray:
        """First two natural frequencies (Hz) of the clamped structure linearised at u = 0:
        K0 x = (2 pi f)^2 M x.  Without any clamp, the first two elastic ones."""
        if self._freqs is None:
            self._freqs = modal.clamped_frequencies(self.K0, self.M, self._rstart + self._bc_local,
                                                    self.comm, self.eigen_method)
        return self._freqs

    _cav = property(lambda self: self.integrator.cav)     # coefficient of U in a_eq + b0 v_eq

    # ==================================================================== step parts
    def begin_step(self, dt: float, t_new: float):
        """Start the step t -> t_new = t + dt: store (u_n, v_n, a_n), set the predictor
        U0 = u_n + dt v_n (see dynamics.newmark) and the equation-point coefficients."""
        c = self.integrator.begin(self.t, dt, t_new, self._U, self._V, self._A)
        self._dt, self._t_new = dt, t_new
        self._set_equation(c)
        self._sync_ueq()
        self.integrator.equation_load(self._f_ext, self._feq)
        self.equation_time = self.integrator.equation_time
        self._static_factor = None
        if self._moving_clamp is not None:
            self._moving_clamp.begin_step(self, t_new)

    def _set_equation(self, c: dynamics.StepCoefficients) -> None:
        """K_eff's coefficients of the step: cu, cvd of the forms, cm of M."""
        self._cm = c.a_eq.cU + self.rayleigh[0] * c.v_eq.cU
        self.forms.cu.value = c.u_eq.cU
        if self._damp:
            self.forms.cvd.value = c.v_eq.cU

    def _sync_ueq(self):
        """u_eq and v_eq (damping) from the current U (affine maps of begin_step)."""
        ig = self.integrator
        if self.ueq is not self.u:
            np.multiply(self._U, self.forms.cu.value, out=self._Ueq)
            self._Ueq += ig.ku
        if self._damp:
            veq = self.veq.x.array
            np.multiply(self._U, self.forms.cvd.value, out=veq)
            veq += ig.kv

    def _assemble_residual(self) -> None:
        """r = f_eq - f_int(u_eq) - b1 f_d(u_eq, v_eq) - M (a_eq + b0 v_eq), 0 on clamped rows
        (dynamic: one form, the inertia as rho (a_eq + b0 v_eq).w); r = f_eq - f_int (static)."""
        if self._static_factor is None:
            self.integrator.inertia_field(self._U, self._accv)
            self.la.residual(self._res_dyn_form, self._feq)
        else:
            self.la.residual(self._f_int_form, self._feq)

    def _assemble_tangent(self):
        """K_eff = cu K_T(u_eq) + cm M + b1 (cu d/du_eq + cvd d/dv_eq) f_d at the current
        iterate (copied into the tangent's own fields uK, vK), clamped rows/columns identity."""
        fs, dyn = self.forms, self._static_factor is None
        self.la.tangent(fs.tangent_dyn if (dyn and self._damp) else fs.tangent, self._cm if dyn else 0.0,
                        ((fs.uK, self._Ueq), (fs.vK, self.veq.x.array if self._damp else None)))

    def assemble(self, matrix: bool = True):
        """(K_eff, r) at the current iterate: K_eff = dR/dU (PETSc Mat, created once and
        refilled; clamped rows and columns zero with 1 on the diagonal), r = -R(U) (PETSc
        Vec, 0 on clamped rows).  Forces added to r by the caller act at ``equation_time``.
        ``matrix=False`` refreshes r only (K_eff is left as it was)."""
        self._assemble_residual()
        if matrix:
            self._assemble_tangent()
        return self.K, self._r

    def add_nodal_forces(self, r: PETSc.Vec, dofs: np.ndarray, values: np.ndarray):
        """r[dofs] += values for the rows this rank owns (dofs: global indices as in
        ``surface().dofs``, identical arrays on all ranks); clamped rows stay 0."""
        loc = np.asarray(dofs).ravel() - self._rstart
        own = (loc >= 0) & (loc < self._nown)
        np.add.at(r.array, loc[own], np.asarray(values, dtype=float).ravel()[own])
        r.array[self._bc_local] = 0.0

    def apply_increment(self, dU: PETSc.Vec):
        """U += dU (owned values; ghosts and u_eq updated)."""
        self._U[:self._nown] += dU.array_r
        if self.comm.Get_size() > 1:
            self.u.x.scatter_forward()
        self._sync_ueq()

    def end_step(self):
        """v_{n+1}, a_{n+1} from the converged U; time and step counter advance."""
        ig = self.integrator
        ig.end(self._U, self._V, self._A)
        if self.ueq is not self.u:
            self._Ueq[:] = self._U
        if self._moving_clamp is not None:
            self._moving_clamp.end_step(self, self._t_new)
        self.works.add_step(self._dt, self.t, self._t_new, ig.un, self._U, ig.vn, self._V, self._nown)
        self.t = self._t_new
        self.steps += 1

    def energy(self) -> dict:
        """Stored energies (J per unit width) and accumulated works:
        kinetic ½ vᵀMv, elastic ∫ψ(F) dX, gravitational −∫ρ g·u dX (relative to the
        reference configuration), damping_dissipated ∫ vᵀCv dt, external_work of tractions."""
        n = self._nown
        v = self._V[:n]
        kin = 0.5 * self.comm.allreduce(float(np.dot(v, self.la.mass_product(v))))
        grav = -self.comm.allreduce(float(np.dot(self._f_grav, self._U[:n])))
        return {"structure_kinetic": kin, "structure_elastic": fh.assemble_scalar(self.forms.psi, self.comm),
                "structure_gravitational": grav, "damping_dissipated": self.works.damping,
                "external_work": self.works.external + (self._moving_clamp.work if self._moving_clamp else 0.0)}

    # ==================================================================== static solve
    def solve_static(self, load_steps: int = 10, callback=None) -> dict:
        """Load stepping with full Newton (newton.solve_static; the static path only)."""
        return newton.solve_static(self, load_steps, callback)

    # ==================================================================== probes, surface, frames
    def contains(self, point) -> bool:               # is the reference point in the structure?
        return self.probes.locate(point)[0] >= 0

    def probe(self, point, quantity: str, component: str) -> float:
        """Displacement or velocity component ("x"/"y") at a material point given in
        reference coordinates, the same value on every rank (output.Probes)."""
        return self.probes.value(point, quantity, component)

    def surface(self) -> Surface:
        """Wetted boundary (all exterior edges except clamped ones) with current deformed
        points and nodal velocities; same arrays on every rank, the same object refreshed
        in place at each call (see boundary.py)."""
        if self._surface is None:
            self._surface, self._surface_plan = wetted_surface(
                self.V, self.mesh_data.facet_tags, self.mesh_data.tags_of(self.cfg.geometry.clamped),
                self._rstart + self._bc_local,
                self.ndofs, self.comm)
        update_points(self._surface, self._surface_plan, self.u, self.v)
        return self._surface

    def write_frame(self, t: float, outdir: str, index: int = 0):
        """``outdir/structure_<index>.xdmf``: the deformed structure (output.FrameWriter)."""
        if self._frames is None:
            self._frames = FrameWriter(self.mesh, self.comm)
        self._frames.write(t, outdir, index, self.u, self.v)

    # ==================================================================== checkpoint
    def state(self) -> StructureState:
        """The record to continue from (this rank's owned values; restore on the same ranks)."""
        n = self._nown
        return StructureState(
            u=self._U[:n].copy(), v=self._V[:n].copy(), a=self._A[:n].copy(), t=self.t, steps=self.steps,
            works=np.array([self.works.damping, self.works.external]),
            clamp=self._moving_clamp.get_state() if self._moving_clamp else np.zeros(0))

    def restore(self, st: StructureState) -> None:
        """Set the state of ``st`` (the factorised tangent is the Newton's state:
        StructureStep.set_state, Coupler's checkpoint part "newton")."""
        n = self._nown
        if len(st.u) != n:
            raise ValueError("structure state from a different partition (same number of ranks needed)")
        for f, arr in ((self.u, st.u), (self.v, st.v), (self.a, st.a)):
            f.x.array[:n] = arr
            f.x.scatter_forward()
        self.t, self.steps = st.t, st.steps
        self.works.damping, self.works.external = (float(x) for x in st.works)
        if self._moving_clamp is not None and len(st.clamp):
            self._moving_clamp.set_state(st.clamp, self)
        if self.ueq is not self.u:
            self._Ueq[:] = self._U

    def get_state(self) -> dict:
        return self.state().to_arrays()                 # the checkpoint's named arrays

    def set_state(self, state: dict):
        self.restore(StructureState.from_arrays(state))
