"""Static load stepping (analysis = "static"): full Newton on K_T, no inertia, no damping.

This is the static path only.  A dynamic step, in a run and in the tests, is the coupled
step with no contact rows (fsi.coupling.structure_step.StructureStep: the coupled Newton,
its StoppingTest and TangentPolicy, the cap accepted, counted and warned).  Here ``solve``
iterates on the equation of the current load step: residual by ``S._assemble_residual``,
the tangent by ``S._assemble_tangent`` into S.la.K and its MUMPS factorisation
(linalg.Algebra), refreshed at every iteration.
"""
from __future__ import annotations

import numpy as np


class NewtonError(RuntimeError):
    """The static Newton did not converge; ``.residuals`` holds the history."""

    def __init__(self, msg, residuals):
        super().__init__(msg)
        self.residuals = residuals


def solve(S, label: str):
    """Full Newton on the current load step's equation; (iterations, residual norms
    ||r_k||, increment norms ||dU_k||).

    Convergence (tol = newton_tol), checked after each solve k >= 1:
        ||dU_k|| <= tol ||U_k||                             (displacement criterion)
    or, before a solve, ||r_k|| <= tol max(||r_0||, ||f_eq||) (residual; also ends
    k = 0 when the load is already balanced).  The residual test alone is not enough: the
    internal forces of a bending beam are sums of element forces 1e6-1e8 times larger than
    the net nodal force, so ||r|| stalls at a round-off floor far above tol ||f||, while dU
    drops to 1e-16 relative.  At newton_max_iter iterations: NewtonError (a load step has
    no use unconverged, unlike a dynamic step, which is accepted at the cap)."""
    cfg = S.cfg
    res, inc = [], []
    tol = cfg.newton_tol
    for it in range(cfg.newton_max_iter + 1):
        S._assemble_residual()
        rn = S._norm(S._r.array)
        res.append(rn)
        if not np.isfinite(rn):
            break
        if it == 0:
            scale = max(rn, S._norm(S._feq))
        if rn <= tol * scale:
            return it, res, inc
        if it == cfg.newton_max_iter:
            break
        S._assemble_tangent()
        S.la.factorise()
        S.la.solve()
        S.apply_increment(S._dU)
        du = S._norm(S._dU.array_r)
        inc.append(du)
        if du <= tol * S._norm(S.u.x.array[:S._nown]):
            return it + 1, res, inc
    raise NewtonError(f"{label}: Newton did not converge in {cfg.newton_max_iter} iterations "
                      f"(residuals {', '.join(f'{x:.3e}' for x in res)})", res)


def solve_static(S, load_steps: int = 10, callback=None) -> dict:
    """Load stepping: the dead loads (gravity and tractions, ramps ignored) scaled by
    lam = k/load_steps, k = 1..load_steps, each solved by full Newton on K_T (no
    inertia, no damping) from the previous equilibrium; ``callback(lam)`` after each
    load step (e.g. to write probes).  Returns {"newton_iterations": total,
    "load_steps": [{"load_factor", "newton_iterations", "residuals" (||r_k||),
    "increments" (||dU_k||)}, ...]}."""
    out = []
    S.forms.cu.value = 1.0
    try:
        for k in range(1, load_steps + 1):
            lam = k / load_steps
            S._static_factor = lam
            S._f_ext(0.0, out=S._feq, factor=lam)
            it, res, inc = solve(S, f"static load step {k}/{load_steps}")
            out.append({"load_factor": lam, "newton_iterations": it, "residuals": res,
                        "increments": inc})
            S.steps += 1
            if callback is not None:
                callback(lam)
    finally:
        S._static_factor = None
    return {"newton_iterations": sum(o["newton_iterations"] for o in out), "load_steps": out}
