"""One coupled step: detect → Newton with contact and active set (Eq. 14) → update.

``Coupler(cfg, S, F, comm, dt)`` talks to the structure and the fluid only through
docs/INTERFACES.md.  ``step(dt, t_new)`` is called after ``F.step(dt)`` and replaces
``S.step``:

1. ``S.begin_step`` (integrator predictor); surface of the predicted configuration.
2. Detection (contact.py) of the particles with φ < |d| among the candidates of the
   fluid's cell list near the surface; target relocations newΔ (ssosd.py, Eq. 15).
   Contact data of all ranks are gathered on every rank (a few hundred contacts).
3. Newton: K, r = S.assemble(); coupled solve (system.py) inside a primal–dual active set
   (a contact with λ < 0, i.e. pulling, is released; a released one whose gap would fall
   below its target is re-activated; at most ``cfg.max_active_set_iter`` passes);
   S.apply_increment(δU); until the structural residual including the contact forces,
   ‖r − Ws^T λ‖, is below 1e-8 of the step's force scale, or the last correction max|δU| is
   below 1e-9 of the displacement scale max(largest surface displacement, the step's first
   increment).  (The residual alone stalls near a round-off floor of a bending structure: at
   the Antoci gate a third solve was needed in most steps with a kept factorisation, to move
   the structure by ~1e-12 m, i.e. 1e-11 of its displacement; the corrections contract by
   ≤ 0.1 per iteration, so stopping leaves an error ≤ 1e-10 of the displacement.)
   n, ξ, A, B are frozen at detection during the step (the paper's iterate i−1).
   Clamped points (``Surface.fixed``) have a prescribed zero increment: their coefficients
   in the contact rows are zeroed, so the contact share of a clamped node goes to the
   support.  (K carries identity rows there; adding μ-springs to them let the clamp move
   — the cause of the Antoci gate's crumpling next to the clamp at t ≈ 0.065 s.)
   On one rank the default system is ``WoodburySystem``: K is factorised only when
   refreshed, the iterations are a modified Newton on the structure (the contact exact);
   the tangent is refreshed at once when the residual contracts by less than 0.1, and
   otherwise when the time spent in the Newton iterations beyond the second since the
   last refresh exceeds what that refresh cost (a ski-rental rule: within 2× of the best
   fixed refresh interval, without tuning).
4. ``S.end_step``; relocated particles updated (update.py, Eq. A13–A16, Eq. 22).
5. Diagnostics: ``momentum_imbalance`` = |Σ m_p Δv_p + I_s|/max(..) with I_s the impulse
   Δt·(contact force vector applied to the structure, summed over its x and y DOFs,
   including the share of clamped nodes, which their support takes);
   ``max_penetration`` = deepest particle inside the TRUE deformed surface after the step.

Friction (``cfg.friction`` = μ_f > 0; off by default).  Model: Coulomb-like uniform
tangential force on each contacting particle, −μ_eff λ_p s_p t (t the segment tangent,
s_p the sign of the particle's tangential velocity relative to the surface, the surface
velocity estimated from its motion over the previous step), and the opposite on A, B.
μ_eff,p = min(μ_f, m_p |v_rel,t| / (λ_p Δt)): the tangential impulse never reverses the
relative slip.  It enters the solve as the force direction w = n − μ_eff s t (rows keep n).

MPI: every rank detects its own particles; the (small) contact set is replicated by an
allgather, the structure DOFs are K's parallel distribution, δU is gathered to all ranks
by a PETSc scatter; each rank then moves its own particles.  Results do not depend on the
number of ranks beyond round-off.
"""
from __future__ import annotations

import math
import time
import warnings

import numpy as np
from mpi4py import MPI

from fsi.coupling import ssosd, update
from fsi.coupling.contact import detect
from fsi.coupling.surface import build_bins, sample_points, wetted
from fsi.coupling.system import Rows, WoodburySystem, make_system, recover


class Coupler:
    """Monolithic SPH–FEM coupling through node-to-segment contact (see module doc)."""

    def __init__(self, cfg, S, F, comm, dt, gravity=None, v_max=None, method="auto",
                 factor="auto", newton_rtol=1e-8, newton_maxit=25, set_acceleration=False,
                 newton_utol=1e-9,
                 structure_comm=None):
        self.cfg, self.S, self.F, self.comm = cfg, S, F, comm
        # the structure's ranks: comm (distributed), or COMM_SELF on every rank (a replicated
        # structure: the contacts of all ranks are gathered and each rank solves the same system)
        self.scomm = comm if structure_comm is None else structure_comm
        self.method = method
        self.system = make_system(self.scomm, method, factor)
        self.newton_rtol, self.newton_maxit = newton_rtol, newton_maxit
        self.newton_utol = newton_utol
        self.set_acceleration = set_acceleration
        self.friction = float(getattr(cfg, "friction", 0.0) or 0.0)
        self.max_as = int(getattr(cfg, "max_active_set_iter", 20) or 20)
        self.taylor = bool(getattr(cfg, "taylor_correction", True))
        for src in (F, S):                       # the solvers keep gravity as .gravity or .g
            for name in ("gravity", "g"):
                if gravity is None and getattr(src, name, None) is not None:
                    gravity = tuple(np.asarray(getattr(src, name), dtype=float).ravel()[:2])
        self.v_max = float(v_max) if v_max is not None else ssosd.estimate_vmax(F.x, F.v, gravity, comm)
        spacing = self._spacing()
        if cfg.layer_depth is None:
            d = ssosd.default_depth(self.v_max, dt) if self.v_max > 0 else 0.5 * spacing
            self.layer_depth = float(d)
        else:
            self.layer_depth = float(cfg.layer_depth)
            if self.v_max > 0 and comm.Get_rank() == 0:
                ssosd.check_depth(self.layer_depth, self.v_max, dt)
        self._prev_points = None
        self._rhs_only = None
        self._refresh_next = False
        self._waste = 0.0
        self._refresh_cost = 0.0
        self._r0_max = 0.0
        self._steps = 0
        self._contacts_total = 0
        self._load_int = np.zeros(4)   # ∫F_x, ∫F_y, ∫M_z dt and ∫dt since the last take_load()
        self.stats = {"momentum_imbalance": 0.0, "max_penetration": 0.0, "contacts": 0,
                      "newton_iterations": 0, "active_set_iterations": 0, "contacts_mean": 0.0,
                      "timings": {"coupling": 0.0, "detect": 0.0, "solve": 0.0, "update": 0.0,
                                  "structure_calls": 0.0, "total": 0.0},
                      # per phase, without the structure's calls made inside it
                      "phases": {"detect": 0.0, "solve": 0.0, "update": 0.0}}
        self._in_struct = 0.0

    # ------------------------------------------------------------------ helpers
    def _detect_near(self, w, depth):
        """(bins, candidates, contacts) of the local particles closer than ``depth`` to the
        wetted surface ``w``.  The candidates come from the fluid's cell list within depth +
        half the longest segment of the segments' sample points; the bins cover a further
        half segment, so the step reuses them after the solve (the surface moves far less
        than that in one step) for the penetration check."""
        margin = 0.5 * float(w.lengths.max())
        bins = build_bins(w, depth + 1.5 * margin)
        cand = np.asarray(self.F.neighbours_near(sample_points(w), depth + margin), dtype=np.int64)
        return bins, cand, detect(self.F.x, cand, w, bins, depth)

    def _struct(self, fn, *args):
        """Call into the structure, timing it apart: ``timings["coupling"]`` excludes the
        structure's own work (begin/end_step, assemble, apply_increment, surface), which
        its ``S.timings`` already count as structure_seconds."""
        t = time.perf_counter()
        out = fn(*args)
        t = time.perf_counter() - t
        self.stats["timings"]["structure_calls"] += t
        self._in_struct += t
        return out

    def _phase(self, name, t_begin):
        """Close phase ``name`` begun at t_begin: its time without the structure's calls."""
        self.stats["phases"][name] += time.perf_counter() - t_begin - self._in_struct
        self._in_struct = 0.0

    def _spacing(self):
        m = np.asarray(self.F.m, dtype=float).ravel()
        rho = np.asarray(self.F.rho, dtype=float).ravel()
        loc = math.sqrt(m[0] / rho[0]) if len(m) and len(rho) else math.inf
        return self.comm.allreduce(loc, op=MPI.MIN)

    def _reduce(self, val, op):
        """comm.allreduce, skipped on one rank (mpi4py's object reduction costs ~30 us)."""
        return val if self.comm.Get_size() == 1 else self.comm.allreduce(val, op=op)

    def _gather(self, arr):
        if self.comm.Get_size() == 1:
            return arr, 0
        parts = self.comm.allgather(arr)
        off = sum(len(p) for p in parts[: self.comm.Get_rank()])
        return np.concatenate(parts, axis=0), off

    # ------------------------------------------------------------------ the step
    def step(self, dt, t_new):
        T = self.stats["timings"]
        t0 = time.perf_counter()
        self._in_struct = 0.0
        S, F = self.S, self.F
        self._struct(S.begin_step, dt, t_new)
        d = self.layer_depth
        surf = self._struct(S.surface)
        w = wetted(surf)
        bins, cand, con = self._detect_near(w, d)
        k = len(con)
        target = ssosd.relocation(ssosd.overlap(con.phi, d), d)
        if self._steps == 0:
            self._warn_initial_layer(con.phi, target, dt)
        m = np.broadcast_to(np.asarray(F.m, dtype=np.float64), (len(F.x),))[con.idx]
        t_tan = w.tangents[con.seg]
        # tangential slip direction for friction: particle velocity relative to the surface
        if self.friction > 0.0:
            vs = np.zeros((k, 2))
            if self._prev_points is not None and self._prev_points.shape == w.points.shape:
                vpts = (w.points - self._prev_points) / dt
                vs = (1 - con.xi)[:, None] * vpts[con.a] + con.xi[:, None] * vpts[con.b]
            vrel_t = np.einsum("ij,ij->i", F.v[con.idx] - vs, t_tan)
        else:
            vrel_t = np.zeros(k)
        loc = np.column_stack((w.dofs[con.a], w.dofs[con.b])).astype(np.float64) if k else np.zeros((0, 4))
        fixed = getattr(surf, "fixed", None)
        if fixed is None:
            fixed = np.zeros(len(w.points), dtype=bool)
        fx = np.column_stack((fixed[con.a], fixed[con.a], fixed[con.b], fixed[con.b])).astype(np.float64) \
            if k else np.zeros((0, 4))
        pack = np.column_stack((loc, con.xi, con.n, t_tan, 2.0 * m / dt ** 2, target, vrel_t, m, fx)) if k \
            else np.zeros((0, 17))
        allc, off = self._gather(pack)
        C = len(allc)
        dofs = allc[:, 0:4].astype(np.int64)
        xi, n, tt = allc[:, 4], allc[:, 5:7], allc[:, 7:9]
        mu, tgt, vrt, mass = allc[:, 9], allc[:, 10], allc[:, 11], allc[:, 12]
        # clamped DOFs (Surface.fixed) have a prescribed zero increment: their share of the
        # contact goes to the support, so they take no part in the coupled system (in K their
        # rows are identity; a μ-spring added there would let the clamp move).  ``free``
        # zeroes their coefficients in the system; the impulse measured for the momentum
        # balance keeps them (what the clamp passes on to the support).
        free = 1.0 - allc[:, 13:17]
        cs_full = np.column_stack(((1 - xi)[:, None] * n, xi[:, None] * n))
        cs = cs_full * free
        sgn = np.sign(vrt)
        mu_f = np.full(C, self.friction)
        T["detect"] += time.perf_counter() - t0
        self._phase("detect", t0)

        # ---------------- Newton with the contact inside
        uacc = np.zeros((C, 2))            # particle relocation so far this step
        UaccD = np.zeros((C, 4))           # structure increment so far at the contacts' DOFs
        lam = np.zeros(C)
        active = np.ones(C, dtype=bool)
        ws = cs
        w_dir = n
        newton = as_total = 0
        r0 = du0 = du = 0.0
        wood = isinstance(self.system, WoodburySystem)
        ts_newton = time.perf_counter()
        rn_prev = math.inf
        if wood and self.system.lu is not None:
            self.system.new_step(dofs)
        # displacement scale of the increment test (module doc, step 3)
        uscale = float(np.abs(surf.points - surf.points_ref).max()) if len(surf.points) else 0.0
        for it in range(self.newton_maxit + 1):
            if wood:
                need = self.system.lu is None or self.system.dt != dt or self._refresh_next
                K, r = self._assemble(need)
                if need:
                    self._refresh(K, surf, dt, dofs)
            else:
                K, r = self._struct(S.assemble)
            # structural residual including the contact forces of the current λ
            fcn, rn = self._residual_norms(r, dofs, ws, lam)
            if it == 0:
                r0 = rn
                self._r0_max = max(self._r0_max, r0)
            # force scale: the step's initial residual or the contact force, floored by
            # 1e-3 × the largest initial residual of the run so far (a step whose predictor
            # is already nearly exact, r0 ~ round-off, would otherwise chase round-off)
            elif (rn <= self.newton_rtol * max(r0, fcn, 1e-3 * self._r0_max)
                  or du <= self.newton_utol * max(uscale, du0) or it == self.newton_maxit):
                break
            if wood and it >= 1 and rn > 0.1 * rn_prev and rn > 1e-6 * max(r0, fcn) and not need:
                # the frozen tangent no longer contracts well: refresh it at this iterate
                K, r = self._assemble(True)
                self._refresh(K, surf, dt, dofs)
            rn_prev = rn
            ts = time.perf_counter()
            if wood:
                self.system.set_rhs(r)
            for pas in range(self.max_as):
                as_total += 1
                if self.friction > 0.0:
                    w_dir = n - (mu_f * sgn)[:, None] * tt
                    ws = np.column_stack(((1 - xi)[:, None] * w_dir, xi[:, None] * w_dir)) * free
                UC = np.einsum("ij,ij->i", cs, UaccD)
                r_p = -mu[:, None] * uacc
                r_l = -tgt + np.einsum("ij,ij->i", n, uacc) - UC
                act = np.flatnonzero(active)
                nloc_act = int(np.count_nonzero(active[off:off + k]))
                off_act = int(np.count_nonzero(active[:off]))
                rows = Rows(dofs, cs, ws, n, w_dir, mu, r_p, r_l).subset(act, off_act, nloc_act)
                if wood:
                    dUd = self.system.solve(K, r, rows, key=None if self.friction > 0.0 else active.tobytes())
                    lam_a, dup_a = recover(rows, dUd[act])
                else:
                    dU, dU_all, lam_a, dup_a = self.system.solve(K, r, rows)
                    dUd = dU_all[dofs]
                lam_new = np.zeros(C)
                lam_new[act] = lam_a
                dup = -uacc.copy()                     # released: total relocation back to 0
                dup[act] = dup_a
                # gaps of released contacts after this solve
                gap = np.einsum("ij,ij->i", n, uacc + dup) - np.einsum("ij,ij->i", cs, UaccD + dUd)
                release = active & (lam_new < 0.0)
                engage = (~active) & (gap < tgt - 1e-9 * d)
                lam_change = False
                if self.friction > 0.0:          # cap: the tangential impulse never reverses the slip
                    cap = np.where(lam_new > 0, mass * np.abs(vrt) / np.maximum(lam_new * dt, 1e-300), self.friction)
                    mu_next = np.minimum(self.friction, cap)
                    lam_change = bool(np.any(np.abs(mu_next - mu_f) > 1e-12 * self.friction))
                    mu_f = mu_next
                lam = np.where(active, lam_new, 0.0)
                if not release.any() and not engage.any() and not lam_change:
                    break
                if pas == self.max_as - 1:       # out of passes: keep the last solve as it is
                    self.stats["active_set_unconverged"] = self.stats.get("active_set_unconverged", 0) + 1
                    break
                active = (active & ~release) | engage
            if wood:
                dU, dU_all = self.system.expand()
            T["solve"] += time.perf_counter() - ts
            self._struct(S.apply_increment, dU)
            UaccD += dUd
            uacc += dup
            newton += 1
            du = float(np.abs(dU_all).max()) if len(dU_all) else 0.0
            if it == 0:
                du0 = du
        tu = time.perf_counter()
        self._phase("solve", ts_newton)
        if wood and newton > 2:
            # refresh policy ("ski rental"): the aged tangent costs Newton iterations beyond
            # the first; once their accumulated time exceeds what the last refresh cost, refresh
            # for the next step.  Total overhead ≤ 2 × the best fixed refresh interval.
            self._waste += (newton - 2) * (tu - ts_newton) / (newton + 1)
            if self._waste > self._refresh_cost:
                self._refresh_next = True
        if wood and self.scomm.Get_size() < self.comm.Get_size():
            # a replicated structure: the ski-rental rule above is decided on timings, which
            # differ between ranks; rank 0 decides for all, so that every copy takes the same
            # refreshes and stays bitwise the same (else they differ at Newton's tolerance)
            self._refresh_next = self.comm.bcast(self._refresh_next, root=0)
        self._struct(S.end_step)

        # ---------------- update of the local particles
        mine = slice(off, off + k)
        dup_loc = uacc[mine] * active[mine, None]
        v0 = F.v[con.idx].copy() if k else np.zeros((0, 2))
        p_fluid = update.relocate(F, con.idx, dup_loc, dt, self.taylor, self.set_acceleration)
        p_fluid = self._reduce(p_fluid, MPI.SUM)
        # impulse given to the structure: Δt × (−Ws^T λ) summed over its x and y DOFs
        lam = np.where(active, lam, 0.0)
        ws_full = np.column_stack(((1 - xi)[:, None] * w_dir, xi[:, None] * w_dir))
        # nodal contact forces of all contacts (replicated on every rank), summed over the
        # surface's x and y DOFs (each DOF once, clamped ones included)
        if C:
            nd = int(max(dofs.max(), surf.dofs.max())) + 1
            fd = np.bincount(dofs.ravel(), (ws_full * lam[:, None]).ravel(), nd)
            load = self._structure_load(fd, surf)
        else:
            load = np.zeros(3)
        imp = dt * load[:2]
        self._load_int += dt * np.array([*load, 1.0])
        pref = float((m * np.sqrt(np.einsum("ij,ij->i", v0, v0))).sum()) if k else 0.0
        pref = self._reduce(pref, MPI.SUM)
        imbalance = update.relative_mismatch(p_fluid, imp, 1e-12 * pref)

        # ---------------- penetration of the true deformed surface
        surf2 = self._struct(S.surface)
        w2 = wetted(surf2)
        pen_c = detect(F.x, cand, w2, bins, 0.0)
        pen = float(max(0.0, -pen_c.phi.min())) if len(pen_c) else 0.0
        pen = self._reduce(pen, MPI.MAX)
        if self.friction > 0.0:
            self._prev_points = w2.points.copy()
        T["update"] += time.perf_counter() - tu
        self._phase("update", tu)
        T["total"] += time.perf_counter() - t0
        T["coupling"] = T["total"] - T["structure_calls"]

        n_act = int(np.count_nonzero(active))
        self._steps += 1
        self._contacts_total += n_act
        gap = np.einsum("ij,ij->i", n, uacc) - np.einsum("ij,ij->i", cs, UaccD) if C else np.zeros(0)
        self.last = {"lam": lam, "gap": gap, "active": active, "uacc": uacc, "UaccD": UaccD, "v0": v0,
                     "idx": con.idx, "offset": off, "phi": con.phi, "target": tgt, "n": n, "xi": xi}
        self.stats.update(momentum_imbalance=imbalance, max_penetration=pen, contacts=n_act,
                          newton_iterations=newton, active_set_iterations=as_total,
                          contacts_mean=self._contacts_total / self._steps,
                          momentum_fluid=p_fluid, impulse_structure=imp)
        return self.stats

    def rest_fluid_on_surface(self) -> int:
        """Initial condition: fluid that starts against the structure rests on it.

        A block laid out on its lattice next to the structure has its first column half a
        spacing from the surface, outside the layer |d| (Eq. 21 gives |d| < dx/2 at the
        usual steps), so no contact holds it at t = 0: the column relaxes into the gap like
        a small dam break and then hits the structure.  Measured on the Antoci column
        against a stiff gate: no load for the first 11 / 6 / 4 ms at 4 / 2 / 1 mm, then
        2.8 / 2.5 / 2.0 times the hydrostatic one.  The particles closer than 0.51 dx to the
        wetted surface but outside the layer are moved along the normal onto the layer's
        edge (φ = |d|), velocity, density and pressure unchanged, so the contact carries
        the load from the first steps: water at rest against a support removed at t = 0,
        as in the experiments.  Called once, on a fresh start (``coupling.rest_on_surface``).
        Returns the number of particles moved on all ranks."""
        F, d = self.F, self.layer_depth
        reach = 0.51 * self._spacing()
        moved = 0
        if reach > d and len(F.x):
            con = self._detect_near(wetted(self._struct(self.S.surface)), reach)[2]
            sel = con.phi > d
            idx = con.idx[sel]
            F.x[idx] -= (con.phi[sel] - d)[:, None] * con.n[sel]
            moved = len(idx)
        return int(self._reduce(moved, MPI.SUM))

    def _warn_initial_layer(self, phi, target, dt):
        """Eq. 15 is made for particles that enter the layer a little per step.  Fluid that
        STARTS inside it (φ0 < |d|, e.g. |d| above half the spacing of a block touching the
        structure) is pushed out within the first steps at up to 2 newΔ/Δt: warn."""
        vmax = float(2.0 * target.max() / dt) if len(target) else 0.0
        phimin = float(phi.min()) if len(phi) else math.inf
        vmax = self.comm.allreduce(vmax, op=MPI.MAX)
        phimin = self.comm.allreduce(phimin, op=MPI.MIN)
        if vmax > 0.5 * self.v_max and self.comm.Get_rank() == 0:
            warnings.warn(f"fluid starts inside the contact layer (closest particle {phimin:.3g} m from "
                          f"the structure, |d| = {self.layer_depth:.3g} m): the first relocations give "
                          f"it up to {vmax:.3g} m/s; use a layer_depth below {max(phimin, 0.0):.3g} m or "
                          f"start the fluid farther away", stacklevel=3)

    def _assemble(self, matrix: bool):
        """S.assemble(matrix=...) where the structure offers it (refresh r only when
        ``matrix`` is False), else the full S.assemble()."""
        if self._rhs_only is None:
            import inspect
            try:
                self._rhs_only = "matrix" in inspect.signature(self.S.assemble).parameters
            except (TypeError, ValueError):
                self._rhs_only = False
        if self._rhs_only:
            return self._struct(self.S.assemble, matrix)
        return self._struct(self.S.assemble)

    def _refresh(self, K, surf, dt, dofs):
        """New factorisation of K (and Z) for the Woodbury system."""
        t = time.perf_counter()
        fixed = getattr(surf, "fixed", None)
        sdofs = surf.dofs if fixed is None else surf.dofs[~np.asarray(fixed, dtype=bool)]
        self.system.refresh(K, sdofs)
        self.system.dt = dt
        self.system.new_step(dofs)
        self._refresh_next = False
        self._waste = 0.0
        self._refresh_cost = time.perf_counter() - t
        self.stats["timings"]["solve"] += time.perf_counter() - t

    def _residual_norms(self, r, dofs, ws, lam):
        """(‖Ws^T λ‖, ‖r − Ws^T λ‖) over all ranks (numpy on the owned part of r)."""
        lo, hi = r.getOwnershipRange()
        ra = r.getArray(readonly=True)
        if len(lam) and np.any(lam != 0.0):
            own = (dofs >= lo) & (dofs < hi)
            fc = np.bincount(dofs[own] - lo, (ws * lam[:, None])[own], hi - lo)
        else:
            fc = np.zeros(hi - lo)
        sq = np.array([fc @ fc, (ra - fc) @ (ra - fc)])
        if self.scomm.Get_size() > 1:
            sq = self.scomm.allreduce(sq, op=MPI.SUM)
        return math.sqrt(sq[0]), math.sqrt(sq[1])

    # ------------------------------------------------------------------ load on the structure
    def _structure_load(self, fd, surf):
        """(F_x, F_y, M_z): the load the fluid puts on the structure this step, from the nodal
        contact forces fd = Ws^T λ: −fd at the surface nodes (each DOF once, clamped ones
        included: what the support takes is part of the load), and its moment about the
        origin Σ (x F_y − y F_x) at the nodes' positions at the start of the step.  Its force
        is the impulse of the momentum balance (÷ Δt); all three, integrated over time, are
        behind the fluid_force and fluid_moment probes (take_load)."""
        rows = self._surface_rows(surf)
        fx, fy = -fd[surf.dofs[rows, 0]], -fd[surf.dofs[rows, 1]]
        x = surf.points[rows]
        return np.array([fx.sum(), fy.sum(), (x[:, 0] * fy - x[:, 1] * fx).sum()])

    def take_load(self):
        """(F_x, F_y, M_z about the origin): the fluid's mean load on the structure since the
        last call (per unit width: N/m and N·m/m; zero before the first step); resets the
        integral.  A moment about a point p is M_z − (p_x F_y − p_y F_x)."""
        Fx, Fy, Mz, T = self._load_int
        self._load_int = np.zeros(4)
        return (Fx / T, Fy / T, Mz / T) if T > 0 else (0.0, 0.0, 0.0)

    def _surface_rows(self, surf):
        """One surface row per distinct node (by its x DOF, ascending; cached: the topology
        is fixed)."""
        key = id(surf.dofs)
        if getattr(self, "_srows_key", None) != key:
            self._srows = np.unique(surf.dofs[:, 0], return_index=True)[1]
            self._srows_key = key
        return self._srows

    # ------------------------------------------------------------------ restart
    def get_state(self):
        return {"steps": np.array([self._steps, self._contacts_total], dtype=np.int64),
                "r0_max": np.array([self._r0_max]),
                "load_integral": self._load_int.copy(),
                "prev_points": (self._prev_points if self._prev_points is not None else np.zeros((0, 2)))}

    def set_state(self, state):
        self._steps, self._contacts_total = (int(v) for v in state["steps"])
        if "r0_max" in state:
            self._r0_max = float(np.asarray(state["r0_max"]).ravel()[0])
        if "load_integral" in state:
            self._load_int = np.asarray(state["load_integral"], dtype=float).ravel()[:4].copy()
        pp = np.asarray(state.get("prev_points", np.zeros((0, 2))))
        self._prev_points = pp if len(pp) else None
