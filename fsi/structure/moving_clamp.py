"""Clamped edges that follow a wall's rigid motion (``structure.geometry.clamped_to``).

Total-Lagrangian: the material point X of a clamped edge is where the wall's rigid motion
(fsi.motion) carries it, x(X, t) = c + T(t) + R(theta(t)) (X - c), so the clamped DOFs take the
prescribed displacement

    u_D(X, t) = c + T(t) + R(theta(t)) (X - c) - X,

exact for any angle (the clamp itself is then strain-free: F = R there, E = (F^T F - I)/2 = 0),
with the rigid-body velocity v_D and acceleration a_D of the motion.  These are time-dependent
Dirichlet values applied around the structure's Newton loop, so that inside it the clamped
DOFs keep a zero increment (K_eff has identity rows and zero columns there, the residual is 0,
and the coupler's ``Surface.fixed`` points do not move):

* ``begin_step``: U = u_D(t_new) at the clamped DOFs after the predictor.  The inertia of
  the clamp's motion on the free DOFs, M_fc (a_eq + b0 v_eq)_c, is in the solver's residual
  form already (its inertia rho (a_eq + b0 v_eq).w runs over every DOF; only the clamped rows
  are zeroed);
* ``end_step``: v = v_D(t_new), a = a_D(t_new) at the clamped DOFs (the integrator's next step
  starts from the motion's exact state there);
* the work the clamp does on the structure,

      W = sum over steps of  (R_n + R_n+1)/2 . (u_c,n+1 - u_c,n) + (g_n + g_n+1)/2 . (u_f,n+1 - u_f,n),
      R = (f_int + b1 f_d)_c,   g = -M_fc (a_D + b0 v_D)          (c: clamped, f: free DOFs,
      M_fc the coupling block of the consistent mass assembled without the clamp),

  the trapezoidal form in which the average-acceleration rule conserves energy, which with the
  solver's kinetic, elastic and gravitational energy of the free DOFs and its damping account
  closes the structure's energy balance (d/dt of the free DOFs' energy is v_c.R + v_f.g less
  the damping).  g is taken from the motion, not from the solver's equation, so that the
  balance also checks that the equation has the clamp's inertia (a stiff plate turned 90 deg:
  closed to 3.4e-5 of the peak energy; 5.9e-3 with the inertia of the clamped DOFs left out).
"""
from __future__ import annotations

import numpy as np

import dolfinx.fem.petsc

from fsi.structure import fem_helpers as fh


class MovingClamp:
    """The clamped DOFs of StructureSolver ``S`` driven by ``motion`` (fsi.motion.RigidMotion)."""

    def __init__(self, S, motion):
        self.motion = motion
        self.dofs = S._bc_local                                   # owned, unrolled
        X = S.V.tabulate_dof_coordinates()[:, :2]
        bs = S._bs
        self.X = X[self.dofs // bs]                               # reference points (k, 2)
        self.comp = self.dofs % bs
        self.Mf = dolfinx.fem.petsc.create_matrix(S._mass_form)   # consistent mass, no clamp
        fh.assemble_matrix_into(self.Mf, S._mass_form, [], 0.0)
        self._x, self._y = self.Mf.createVecs()
        self._fint = dolfinx.fem.petsc.create_vector(S._f_int_form)
        self.work = 0.0

    def _pick(self, field: np.ndarray) -> np.ndarray:
        """The clamped components of a nodal field (k, 2)."""
        return field[np.arange(len(self.dofs)), self.comp]

    def _coupling_force(self, acc_c: np.ndarray) -> np.ndarray:
        """M_fc acc_c on the owned DOFs (0 on the clamped rows): the inertia of the clamp's
        motion on the free DOFs, for the work."""
        self._x.array[:] = 0.0
        self._x.array[self.dofs] = acc_c
        self.Mf.mult(self._x, self._y)
        f = self._y.array.copy()
        f[self.dofs] = 0.0
        return f

    def begin_step(self, S, t_new: float) -> None:
        """The prescribed U at t_new."""
        u = self.motion.position(self.X, t_new) - self.X
        S.u.x.array[self.dofs] = self._pick(u)
        S.u.x.scatter_forward()
        S._sync_ueq()

    def end_step(self, S, t_new: float) -> None:
        """Exact v, a at the clamped DOFs; the clamp's work over the step."""
        x = self.motion.position(self.X, t_new)
        S.v.x.array[self.dofs] = self._pick(self.motion.velocity(x, t_new))
        S.a.x.array[self.dofs] = self._pick(self.motion.acceleration(x, t_new))
        S.v.x.scatter_forward()
        S.a.x.scatter_forward()
        R, g = self._forces(S, self._pick(self.motion.acceleration(x, t_new))
                            + S.rayleigh[0] * self._pick(self.motion.velocity(x, t_new)))
        n = S._nown
        du = S.u.x.array[:n] - S.integrator.un[:n]
        w = 0.5 * (float(np.dot(self._R + R, du[self.dofs])) + float(np.dot(self._g + g, du)))
        self.work += S.comm.allreduce(w)
        self._R, self._g = R, g

    def _forces(self, S, acc_c: np.ndarray):
        """R (the clamped DOFs) and g (owned DOFs, 0 on the clamped ones) of the module
        docstring at the current state, with (a + b0 v)_c = acc_c."""
        fint = fh.assemble_vector_into(self._fint, S._f_int_form).array
        R = (fint + S._damping_force(S.u.x.array, S.v.x.array))[self.dofs]
        return R, -self._coupling_force(acc_c)

    def start(self, S) -> None:
        """At t = 0: the clamped DOFs at the motion's state; the forces the work starts from."""
        x = self.motion.position(self.X, S.t)
        S.u.x.array[self.dofs] = self._pick(x - self.X)
        S.v.x.array[self.dofs] = self._pick(self.motion.velocity(x, S.t))
        S.a.x.array[self.dofs] = self._pick(self.motion.acceleration(x, S.t))
        for f in (S.u, S.v, S.a):
            f.x.scatter_forward()
        self._R, self._g = self._forces(S, self._pick(self.motion.acceleration(x, S.t))
                                        + S.rayleigh[0] * self._pick(self.motion.velocity(x, S.t)))

    def get_state(self) -> np.ndarray:
        return np.concatenate([[self.work], self._R, self._g])

    def set_state(self, st, S) -> None:
        self.work = float(st[0])
        k = len(self.dofs)
        self._R, self._g = np.array(st[1:1 + k]), np.array(st[1 + k:])
