"""Newton with the contact inside: Eq. 14 solved at each iteration, λ ≥ 0 by an active set.

One step (``ContactNewton.solve``):

    for each Newton iteration:
        K, r = S.assemble()            (K only when a fresh tangent is due, TangentPolicy)
        stop when ‖r − Ws^T λ‖ is small (StoppingTest)
        active set: solve Eq. 14 for the active contacts; release a contact with λ < 0
            (pulling), re-activate a released one whose gap would fall below its target;
            at most ``max_passes`` passes
        S.apply_increment(δU); stop when max|δU| is small (StoppingTest)

The unknowns of an iteration are the increments (δU, δu_p) and the TOTAL λ; what earlier
iterations moved is carried in the right-hand sides (system.Rows).  n, ξ, A, B stay frozen
during the step (the paper's iterate i−1).  Clamped DOFs have a prescribed zero increment
(rows.py: their coefficients are zero; K has identity rows there).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI

from fsi.coupling import friction
from fsi.coupling.solution import Rows


class StoppingTest:
    """When the coupled Newton of a step has converged: one tolerance ``tol`` (the case's
    ``structure.newton_tol``) and a cap ``maxit`` (``structure.newton_max_iter``).

    Force test, before a solve: the structural residual including the contact forces,
    ‖r − Ws^T λ‖ ≤ tol · max(r0, ‖Ws^T λ‖, 1e-3 r0_max), r0 the step's first residual and
    r0_max the largest first residual of the run so far (a step whose predictor is already
    nearly exact, r0 ~ round-off, would otherwise chase round-off), or below the residual's
    round-off floor ε ‖K‖∞ h (``set_floor``; ε the machine epsilon, h the shortest segment
    of the wetted surface: the strain is computed from F = I + ∇u with an absolute error ~ε,
    so the internal forces carry errors ~ε E h, and ‖K‖∞ ~ E).  Increment test, after a
    solve: max|δU| ≤ tol · max(u_s, δU_0), u_s the surface's largest displacement apart from
    its clamp's rigid motion at the step's start (``displacement_scale``) and δU_0 the step's
    first increment.  The residual of a bending structure stalls near its round-off floor,
    far above tol · r0 for a stiff one; the increments keep contracting (by ≤
    ``TangentPolicy.slow_ratio`` per iteration, or the tangent is refreshed), so stopping on
    the increment leaves an error ≤ tol × its scale.

    At ``maxit`` iterations the step is accepted as it is and reported capped
    (``NewtonResult.capped``; the time loop counts such steps and warns once)."""

    def __init__(self, tol: float = 1e-9, maxit: int = 25):
        self.rtol = self.utol = float(tol)
        self.maxit = int(maxit)
        self.r0_max = 0.0
        self.floor = 0.0

    def set_floor(self, K, h: float) -> None:
        """The residual's round-off floor ε ‖K‖∞ h of a fresh tangent K."""
        from petsc4py import PETSc
        self.floor = np.finfo(float).eps * K.norm(PETSc.NormType.NORM_INFINITY) * h

    def begin(self, uscale: float) -> None:
        self.uscale, self.r0, self.du0 = uscale, None, None

    def residual_small(self, rn: float, fcn: float) -> bool:
        if self.r0 is None:                     # the step's first residual: the scale
            self.r0 = rn
            self.r0_max = max(self.r0_max, rn)
            return False
        return rn <= max(self.rtol * max(self.r0, fcn, 1e-3 * self.r0_max), self.floor)

    def increment_small(self, du: float) -> bool:
        if self.du0 is None:
            self.du0 = du
        return du <= self.utol * max(self.uscale, self.du0)

    def slow_floor(self, fcn: float) -> float:
        """Below this residual a slow contraction is round-off, not a stale tangent."""
        return 1e-6 * max(self.r0, fcn)


class TangentPolicy:
    """When the Newton takes a fresh tangent (K assembled and given to the system).

    Decided on counts only, so that a run's numerics do not depend on how fast the machine
    is (two runs of one case are bitwise equal, and so is a resumed run: ``state`` goes
    into the checkpoint).  A system that factorises at every solve (``keeps_factor``
    False) gets a fresh tangent at every iteration: full Newton.  A system that keeps K's
    factorisation (Woodbury) gets one

    * at its first step and when the step size changes (K_eff holds 4 M/Δt²);
    * at once, within a step, when an iteration contracts the residual by less than
      ``slow_ratio`` while above round-off (the frozen tangent no longer converges well);
    * at the next step's start once the iterations beyond ``free`` per step, summed since
      the last refresh, exceed ``refresh_cost``: a refresh costs about ``refresh_cost``
      Newton iterations (factorisation, the surface flexibility Z and the tangent's
      assembly against one residual assembly and one solve), so this ski-rental rule pays
      at most twice what the best fixed refresh interval would, without tuning.
    """

    def __init__(self, every_iteration: bool, *, free: int = 2, refresh_cost: float = 50.0,
                 slow_ratio: float = 0.1):
        self.every_iteration = every_iteration
        self.free, self.refresh_cost, self.slow_ratio = free, refresh_cost, slow_ratio
        self.dt = None
        self.due = False
        self.waste = 0

    def wanted(self, dt: float) -> bool:
        return self.every_iteration or self.dt != dt or self.due

    def slow(self, rn: float, rn_prev: float, floor: float) -> bool:
        return not self.every_iteration and rn > self.slow_ratio * rn_prev and rn > floor

    def refreshed(self, dt: float) -> None:
        self.dt, self.due, self.waste = dt, False, 0

    def end_step(self, iterations: int) -> None:
        if self.every_iteration:
            return
        self.waste += max(iterations - self.free, 0)
        if self.waste > self.refresh_cost:
            self.due = True

    def state(self) -> np.ndarray:
        """(dt of the factorised tangent or 0, due, extra iterations since the refresh)."""
        return np.array([self.dt or 0.0, float(self.due), float(self.waste)])

    def restore(self, st) -> None:
        dt, due, waste = (float(x) for x in np.asarray(st, dtype=float).ravel()[:3])
        self.dt, self.due, self.waste = (dt if dt > 0.0 else None), bool(due), int(waste)


@dataclass
class NewtonResult:
    """The step's converged contact state (over all the step's contacts, in rows' order)."""
    lam: np.ndarray        # (C,) λ, 0 on released contacts
    active: np.ndarray     # (C,) bool
    uacc: np.ndarray       # (C, 2) particle relocation Δu_p of the step
    UaccD: np.ndarray      # (C, 4) structure increment of the step at the contacts' DOFs
    w: np.ndarray          # (C, 2) force direction of the last solve (n without friction)
    iterations: int
    passes: int            # active-set passes, all iterations
    unconverged: int       # iterations whose active set did not settle within max_passes
    capped: bool = False   # the iterations reached StoppingTest.maxit without meeting its tests


def residual_norms(r, dofs: np.ndarray, ws: np.ndarray, lam: np.ndarray, comm):
    """(‖Ws^T λ‖, ‖r − Ws^T λ‖) over the structure's ranks (on the owned part of r).  With no
    contact rows (the structure alone) it is (0, ‖r‖), and the coupling's numba kernels are not
    imported: a structure-only run loads no numba."""
    lo, hi = r.getOwnershipRange()
    ra = r.getArray(readonly=True)
    if len(lam):
        from fsi.coupling import kernels
        sq = kernels.contact_residual(ra, dofs, ws, lam, lo)
    else:
        sq = np.array([0.0, float(ra @ ra)])
    if comm.Get_size() > 1:
        sq = comm.allreduce(sq, op=MPI.SUM)
    return math.sqrt(sq[0]), math.sqrt(sq[1])


class ContactNewton:
    """The coupled Newton of one step (module doc) on structure ``S`` and ``system``."""

    def __init__(self, S, system, stop: StoppingTest, tangent: TangentPolicy, scomm, *,
                 max_passes: int = 20, friction_coefficient: float = 0.0, gap_tol: float = 0.0,
                 element_size: float = 0.0):
        self.S, self.system, self.stop, self.tangent, self.scomm = S, system, stop, tangent, scomm
        self.h = element_size               # for the residual's round-off floor (StoppingTest)
        self.max_passes = max_passes
        self.mu_f = friction_coefficient
        self.gap_tol = gap_tol              # a released contact re-engages below target − gap_tol
        self._K = None                      # the factorised tangent (get_state)
        self._restored = None               # a checkpoint's tangent values, factorised at the next iteration

    def _residual(self, dt: float, fresh: bool):
        """r at the current iterate; with ``fresh`` (or a checkpoint's tangent to restore)
        K too, factorised by the system."""
        restore = self._restored is not None and not fresh
        K, r = self.S.assemble(fresh or restore)
        if restore:                              # the tangent the checkpointed run factorised
            ia, ja, _ = K.getValuesCSR()
            if len(ja) != len(self._restored):
                raise ValueError("checkpointed tangent does not fit the structure's matrix")
            K.setValuesCSR(ia, ja, self._restored)
            K.assemble()
        if fresh or restore:
            self.system.factor(K)
            self.stop.set_floor(K, self.h)
            self._K = K
            if fresh:
                self.tangent.refreshed(dt)
        self._restored = None
        return r

    def get_state(self) -> dict:
        """The Newton's own state for a bitwise continuation: the tangent policy's counters
        and the values of the factorised tangent (K's non-zeros, CSR order; empty before the
        first step or for a system that factorises at every solve)."""
        keep = self.system.keeps_factor and self._K is not None
        return {"tangent_policy": self.tangent.state(),
                "tangent_values": self._K.getValuesCSR()[2].copy() if keep else np.zeros(0),
                "r0_max": np.array([self.stop.r0_max])}

    def set_state(self, state: dict) -> None:
        if "tangent_policy" in state:
            self.tangent.restore(state["tangent_policy"])
        if "r0_max" in state:
            self.stop.r0_max = float(np.asarray(state["r0_max"]).ravel()[0])
        vals = np.asarray(state.get("tangent_values", np.zeros(0)), dtype=np.float64)
        self._restored = vals.copy() if len(vals) and self.tangent.dt is not None else None

    def solve(self, rows, uscale: float, dt: float) -> NewtonResult:
        C = len(rows)
        st = NewtonResult(np.zeros(C), np.ones(C, dtype=bool), np.zeros((C, 2)), np.zeros((C, 4)),
                          rows.n, 0, 0, 0)
        mu_eff = np.full(C, self.mu_f)
        ws = rows.cs
        self.system.begin_step(rows)
        self.stop.begin(uscale)
        rn_prev = math.inf
        for it in range(self.stop.maxit):
            r = self._residual(dt, self.tangent.wanted(dt))
            fcn, rn = residual_norms(r, rows.dofs, ws, st.lam, self.scomm)
            if not math.isfinite(rn):
                raise RuntimeError(f"coupled Newton: residual {rn} at iteration {it}")
            if self.stop.residual_small(rn, fcn):
                break
            if it >= 1 and self.tangent.slow(rn, rn_prev, self.stop.slow_floor(fcn)):
                r = self._residual(dt, True)        # the frozen tangent no longer contracts well
            rn_prev = rn
            self.system.residual(r)
            if self.mu_f == 0.0 and C and hasattr(self.system, "active_set"):
                dUd, dup = self._active_set_kernel(rows, st)
            else:
                sol, dup, ws, mu_eff = self._active_set(rows, st, mu_eff, dt)
                dUd = sol.dU_rows
            dU, dU_all = self.system.increment()
            self.S.apply_increment(dU)
            st.UaccD += dUd
            st.uacc += dup
            st.iterations += 1
            if self.stop.increment_small(float(np.abs(dU_all).max()) if len(dU_all) else 0.0):
                break
        else:
            st.capped = True
        self.tangent.end_step(st.iterations)
        return st

    def _active_set_kernel(self, rows, st: NewtonResult):
        """The passes of ``_active_set`` without friction, in the system's one numba call
        (woodbury.WoodburySystem.active_set): the same rule and algebra."""
        lam, dup, dUd, passes, unsettled = self.system.active_set(rows, st.active, st.uacc, st.UaccD,
                                                                  self.max_passes, self.gap_tol)
        st.lam, st.w = lam, rows.n
        st.passes += passes
        st.unconverged += unsettled
        return dUd, dup

    def _active_set(self, rows, st: NewtonResult, mu_eff, dt):
        """Passes of the primal–dual active set for one Newton iteration: updates st.lam,
        st.active (and the friction coefficients); returns the last Solution, the particle
        increments δu_p of all contacts (released ones return to zero relocation), the force
        coefficients Ws and μ_eff."""
        n, cs, mu, tgt = rows.n, rows.cs, rows.mu, rows.target
        C = len(rows)
        UC = np.einsum("ij,ij->i", cs, st.UaccD)
        r_p = -mu[:, None] * st.uacc
        r_l = -tgt + np.einsum("ij,ij->i", n, st.uacc) - UC
        for pas in range(self.max_passes):
            st.passes += 1
            w = n if self.mu_f == 0.0 else friction.direction(n, rows.t, mu_eff, rows.slip)
            ws = rows.force_coefficients(w)
            act = np.flatnonzero(st.active)
            mine = st.active[rows.mine]
            arows = Rows(act, rows.dofs[act], cs[act], ws[act], n[act], w[act], mu[act], r_p[act], r_l[act],
                         int(np.count_nonzero(st.active[:rows.offset])), int(np.count_nonzero(mine)))
            sol = self.system.solve(arows)
            lam_new = np.zeros(C)
            lam_new[act] = sol.lam
            dup = -st.uacc.copy()                  # released: total relocation back to 0
            dup[act] = sol.dup
            # gaps of released contacts after this solve
            gap = np.einsum("ij,ij->i", n, st.uacc + dup) - np.einsum("ij,ij->i", cs, st.UaccD + sol.dU_rows)
            release = st.active & (lam_new < 0.0)
            engage = (~st.active) & (gap < tgt - self.gap_tol)
            mu_changed = False
            if self.mu_f > 0.0:
                mu_next = friction.coefficient(self.mu_f, lam_new, rows.mass, rows.slip, dt)
                mu_changed = bool(np.any(np.abs(mu_next - mu_eff) > 1e-12 * self.mu_f))
                mu_eff = mu_next
            st.lam = np.where(st.active, lam_new, 0.0)
            st.w = w
            if not release.any() and not engage.any() and not mu_changed:
                break
            if pas == self.max_passes - 1:      # out of passes: keep the last solve as it is
                st.unconverged += 1
                break
            st.active = (st.active & ~release) | engage
        return sol, dup, ws, mu_eff


def shortest_segment(surf) -> float:
    """The shortest segment of the surface in the reference configuration (the element size h
    of the residual's round-off floor, StoppingTest.set_floor)."""
    d = surf.points_ref[surf.segments[:, 1]] - surf.points_ref[surf.segments[:, 0]]
    return float(np.sqrt(np.einsum("ij,ij->i", d, d)).min()) if len(d) else 0.0


def displacement_scale(surf) -> float:
    """The increment test's scale (StoppingTest): the largest surface displacement apart
    from the clamp's rigid motion, max |x − (R X + c)| over the surface's points, R, c the
    rotation and translation that carry the clamped points (``surf.fixed``) best from X to x
    (``rigid_fit``).  A clamp that has not moved (or fewer than two clamped points) leaves
    R = I, c = 0: the largest displacement itself.  A structure carried by a moving clamp
    (tests/integration/test_moving_walls.py's turning plate) would otherwise measure its
    increments against the clamp's metres of travel rather than its own deformation."""
    if not len(surf.points):
        return 0.0
    x, X = np.asarray(surf.points), np.asarray(surf.points_ref)
    fixed = np.asarray(surf.fixed, dtype=bool)
    if np.count_nonzero(fixed) < 2 or np.array_equal(x[fixed], X[fixed]):
        return float(np.abs(x - X).max())
    R, c = rigid_fit(X[fixed], x[fixed])
    return float(np.abs(x - (X @ R.T + c)).max())


def rigid_fit(X: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, c): the 2D rotation R and translation c minimising Σ |x_i − (R X_i + c)|² over
    point pairs (X_i, x_i) (the orthogonal Procrustes problem in the plane: the angle
    θ = atan2(Σ a_i × b_i, Σ a_i · b_i) of the centred points a = X − X̄, b = x − x̄,
    c = x̄ − R X̄; Schönemann 1966)."""
    Xc, xc = X.mean(axis=0), x.mean(axis=0)
    a, b = X - Xc, x - xc
    th = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])), float(np.sum(a * b)))
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    return R, xc - R @ Xc
