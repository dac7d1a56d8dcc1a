"""One coupled step: detect → Newton with contact and active set (Eq. 14) → update.

``Coupler(cfg, S, F, comm, dt)`` talks to the structure and the fluid only through the
protocols of fsi.interfaces (docs/INTERFACES.md).  ``step(dt, t_new)`` is called after
``F.step(dt)`` and is the structure's step (alone, a structure steps through
structure_step.StructureStep, the same Newton with no contact rows):

1. **detect** — ``S.begin_step`` (integrator predictor); the particles with φ < |d| among
   the candidates of the fluid's cell list near the predicted wetted surface (contact.py,
   Eq. A1), their SSOSD targets newΔ (ssosd.py, Eq. 15), gathered on every rank as one
   typed record (rows.py);
2. **solve** — Newton with the active set on Eq. 14 (newton.py) through one of the systems
   of system.py; ``S.end_step``;
3. **update** — the local relocated particles (update.py, Eq. A13–A16, Eq. 22);
4. **diagnostics** — ``momentum_imbalance`` = |Σ m_p Δv_p + I_s|/max(..) with I_s the
   impulse Δt·(contact force on the structure, summed over its x and y DOFs, including the
   share of clamped nodes, which their support takes); the fluid's load on the structure
   (``take_load``); ``max_penetration`` = the deepest particle inside the TRUE deformed
   surface after the step.

MPI: every rank detects its own particles; the (small) contact set is replicated by an
allgather, the structure DOFs are K's parallel distribution (or a copy of the structure on
every rank, ``structure_comm`` = COMM_SELF); each rank then moves its own particles.
Results do not depend on the number of ranks beyond round-off.  Timings: the labelled
timers ``coupling.detect`` / ``.solve`` / ``.update`` / ``.diagnostics``, and ``structure``
for the time inside S's methods (fsi.timing: exclusive).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields

import numpy as np
from mpi4py import MPI

from fsi.coupling import friction, rows as contact_rows, ssosd, update
from fsi.coupling.contact import Contacts, detect
from fsi.coupling.newton import ContactNewton, StoppingTest, TangentPolicy, displacement_scale, shortest_segment
from fsi.coupling.surface import SegmentBins, Wetted, build_bins, sample_points, wetted
from fsi.coupling.system import make_system
from fsi.interfaces import Fluid, Structure, Surface
from fsi.plumbing import allreduce
from fsi.timing import Timers, timed


@dataclass
class StepReport:
    """What one coupled step did (``Coupler.step``)."""
    contacts: int             # active contacts at the end of the step (all ranks)
    iterations: int           # Newton iterations (solves of Eq. 14)
    capped: bool              # the Newton stopped at its cap without meeting its stopping test
    passes: int               # active-set passes over all iterations
    unsettled: int            # iterations whose active set still changed at max_active_set_iter passes
    imbalance: float          # |Σ m_p Δv_p + I_s| / max(...) (module doc)
    penetration: float        # deepest particle inside the true deformed surface after the step (m)
    load: np.ndarray          # (F_x, F_y, M_z): the fluid's load on the structure this step
    impulse: np.ndarray       # (2,) Δt (F_x, F_y): the contact's impulse on the structure
    momentum_fluid: np.ndarray  # (2,) Σ m_p Δv_p of the relocated particles (all ranks)
    contact_work: float       # the contact's work on the structure this step (J/m)


@dataclass
class Totals:
    """Running totals of a run's coupled steps (checkpointed with the coupler)."""
    steps: int = 0
    contacts: int = 0         # Σ active contacts
    unsettled: int = 0        # Σ StepReport.unsettled
    capped: int = 0           # steps whose Newton stopped at its cap

    @property
    def contacts_mean(self) -> float:
        return self.contacts / self.steps if self.steps else 0.0

    def add(self, rep: StepReport) -> None:
        self.steps += 1
        self.contacts += rep.contacts
        self.unsettled += rep.unsettled
        self.capped += int(rep.capped)


@dataclass
class Detection:
    """What the detection of a step found: the local contacts and the replicated rows, with
    the surface geometry, bins and candidates it used (reused for the penetration check)."""
    wet: Wetted
    bins: SegmentBins
    candidates: np.ndarray
    local: Contacts
    rows: contact_rows.ContactRows


class Coupler:
    """Monolithic SPH–FEM coupling through node-to-segment contact (see module doc)."""

    def __init__(self, cfg, S: Structure, F: Fluid, comm, dt, gravity=None, v_max=None,
                 method="auto", factor="mumps", newton_tol=1e-9, newton_max_iter=25,
                 set_acceleration=False, structure_comm=None, timers: Timers | None = None):
        self.cfg, self.F, self.comm = cfg, F, comm
        self.timers = timers if timers is not None else Timers()
        self.S = timed(S, self.timers, "structure")
        # the structure's ranks: comm (distributed), or COMM_SELF on every rank (a replicated
        # structure: the contacts of all ranks are gathered and each rank solves the same system)
        self.scomm = comm if structure_comm is None else structure_comm
        self.friction = float(cfg.friction or 0.0)
        self.taylor = bool(cfg.taylor_correction)
        self.limit_to_approach = getattr(cfg, "relocation_limit", "approach") == "approach"
        self.set_acceleration = set_acceleration
        self.v_max = float(v_max) if v_max is not None else ssosd.estimate_vmax(F.x, F.v, gravity, comm)
        if cfg.layer_depth is None:
            d = ssosd.default_depth(self.v_max, dt) if self.v_max > 0 else 0.5 * self._spacing()
            self.layer_depth = float(d)
        else:
            self.layer_depth = float(cfg.layer_depth)
            if self.v_max > 0 and comm.Get_rank() == 0:
                ssosd.check_depth(self.layer_depth, self.v_max, dt)
        surf = S.surface()
        self.system = make_system(self.scomm, method, factor, surf.dofs[~surf.fixed])
        self.newton = ContactNewton(self.S, self.system, StoppingTest(newton_tol, newton_max_iter),
                                    TangentPolicy(not self.system.keeps_factor),
                                    self.scomm, max_passes=int(cfg.max_active_set_iter),
                                    friction_coefficient=self.friction, gap_tol=1e-9 * self.layer_depth,
                                    element_size=shortest_segment(surf))
        self.newton_max_iter = int(newton_max_iter)
        self._surface_nodes = np.unique(surf.dofs[:, 0], return_index=True)[1]   # one row per node
        self._used = np.unique(surf.segments)                                    # points on a segment
        self._prev_points = None
        self.moved = (np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
        self.totals = Totals()
        self._segment_start = 0                    # totals.steps when this process took over (resume)
        self.report: StepReport | None = None      # the last step's
        self._load_int = np.zeros(4)   # ∫F_x, ∫F_y, ∫M_z dt and ∫dt since the last take_load()
        self.contact_work_structure = 0.0   # the contact's work on the structure (_account_work)
        self._work_prev = self._work_start()  # (nodal force, points) at the end of the last step

    # ------------------------------------------------------------------ the step
    def step(self, dt: float, t_new: float) -> StepReport:
        """One coupled step (module doc)."""
        T = self.timers
        with T("coupling.detect"):
            self.S.begin_step(dt, t_new)
            surf = self.S.surface()
            found = self._detect(surf, dt)
        with T("coupling.solve"):
            result = self.newton.solve(found.rows, displacement_scale(surf), dt)
            self.S.end_step()
        with T("coupling.update"):
            p_fluid = self._relocate(found, result, dt)
        with T("coupling.diagnostics"):
            self.report = self._diagnose(found, result, surf, p_fluid, dt)
        self.totals.add(self.report)
        return self.report

    # ------------------------------------------------------------------ its parts
    def _detect(self, surf: Surface, dt: float) -> Detection:
        """Contacts of the local particles with the predicted surface, gathered as rows."""
        d, F = self.layer_depth, self.F
        w = wetted(surf)
        bins, cand, con = self._detect_near(w, d)
        target = ssosd.relocation(ssosd.overlap(con.phi, d), d)
        if self.limit_to_approach:
            con, target = self._limit_to_approach(con, target, surf, dt)
        if self.totals.steps == 0:
            self._warn_initial_layer(con.phi, target, dt)
        t = w.tangents[con.seg]
        slip = (friction.slip(F.v[con.idx], con.xi, con.a, con.b, t, w.points, self._prev_points, dt)
                if self.friction > 0.0 else np.zeros(len(con)))
        fa, fb = surf.fixed[con.a], surf.fixed[con.b]
        local = {"dofs": np.column_stack((w.dofs[con.a], w.dofs[con.b])), "xi": con.xi, "n": con.n, "t": t,
                 "mass": self._masses(con.idx), "target": target, "slip": slip,
                 "free": 1.0 - np.column_stack((fa, fa, fb, fb)).astype(np.float64)}
        return Detection(w, bins, cand, con, contact_rows.gather(local, self.comm, dt))

    def _limit_to_approach(self, con: Contacts, target, surf: Surface, dt: float):
        """The SSOSD targets limited by each particle's approach in the step, and the
        contacts left with a target (ssosd.limit_to_approach: the relocation does no net
        work).  Needs the structure's nodal velocities at the start of the step
        (``surf.velocities``, V_n until ``end_step``); without them the targets are kept."""
        vel = surf.velocities
        if vel is None or len(con) == 0:
            return con, target
        vc = (1.0 - con.xi)[:, None] * vel[con.a] + con.xi[:, None] * vel[con.b]
        v_rel = np.einsum("ij,ij->i", con.n, self.F.v[con.idx] - vc)
        target = ssosd.limit_to_approach(target, con.phi, v_rel, dt)
        keep = target > 0.0
        if keep.all():
            return con, target
        return Contacts(*(getattr(con, f.name)[keep] for f in fields(Contacts))), target[keep]

    def _detect_near(self, w: Wetted, depth: float):
        """(bins, candidates, contacts) of the local particles closer than ``depth`` to the
        wetted surface ``w``.  The candidates come from the fluid's cell list within depth +
        half the longest segment of the segments' sample points; the bins cover a further
        half segment, so the step reuses them after the solve (the surface moves far less
        than that in one step) for the penetration check."""
        margin = 0.5 * float(w.lengths.max())
        bins = build_bins(w, depth + 1.5 * margin)
        cand = np.asarray(self.F.neighbours_near(sample_points(w, self._used), depth + margin), dtype=np.int64)
        return bins, cand, detect(self.F.x, cand, w, bins, depth)

    def _relocate(self, found: Detection, res, dt: float) -> np.ndarray:
        """Move this rank's relocated particles (update.py); the fluid's momentum gain over
        all ranks."""
        mine = found.rows.mine
        dup = res.uacc[mine] * res.active[mine, None]
        idx, F = found.local.idx, self.F
        self._v0 = F.v[idx].copy()
        self.moved = (idx, F.x[idx].copy(), self._v0, F.rho[idx].copy())   # before the update
        p_fluid = update.relocate(F, idx, dup, dt, self.taylor, self.set_acceleration)
        return allreduce(self.comm, p_fluid, "sum")

    def _diagnose(self, found: Detection, res, surf: Surface, p_fluid, dt: float) -> StepReport:
        rows, con = found.rows, found.local
        # the load on the structure: −Ws^T λ at its nodes (clamped DOFs included)
        fd = None
        load = np.zeros(3)
        if len(rows):
            fd_pairs = rows.force_coefficients(res.w, clamped=True) * res.lam[:, None]
            nd = int(max(rows.dofs.max(), surf.dofs.max())) + 1
            fd = np.bincount(rows.dofs.ravel(), fd_pairs.ravel(), nd)
            load = self._structure_load(fd, surf)
        imp = dt * load[:2]
        self._load_int += dt * np.array([*load, 1.0])
        m = rows.mass[rows.mine]
        pref = float((m * np.sqrt(np.einsum("ij,ij->i", self._v0, self._v0))).sum()) if len(con) else 0.0
        imbalance = update.relative_mismatch(p_fluid, imp, 1e-12 * allreduce(self.comm, pref, "sum"))
        # penetration of the true deformed surface, on the detection's candidates and bins
        w2 = wetted(self.S.surface())
        work = self._account_work(fd, surf, w2.points)
        pen_c = detect(self.F.x, found.candidates, w2, found.bins, 0.0)
        pen = allreduce(self.comm, float(max(0.0, -pen_c.phi.min())) if len(pen_c) else 0.0, "max")
        if self.friction > 0.0:
            self._prev_points = w2.points.copy()
        return StepReport(contacts=int(np.count_nonzero(res.active)), iterations=res.iterations,
                          capped=res.capped, passes=res.passes, unsettled=res.unconverged,
                          imbalance=imbalance, penetration=pen, load=load, impulse=imp,
                          momentum_fluid=np.asarray(p_fluid), contact_work=work)

    def _account_work(self, fd, surf: Surface, points_end: np.ndarray) -> float:
        """The step's contact work on the structure ½ (f_n + f_{n+1})·(x_{n+1} − x_n) over the
        surface nodes (each once), f = −fd the contact's nodal force on the structure
        (fsi/energy.py); added to ``contact_work_structure``."""
        rows = self._surface_nodes
        f = (-np.column_stack((fd[surf.dofs[rows, 0]], fd[surf.dofs[rows, 1]])) if fd is not None
             else np.zeros((len(rows), 2)))
        x = points_end[rows]
        f0, x0 = self._work_prev
        work = 0.5 * float(np.sum((f0 + f) * (x - x0)))
        self.contact_work_structure += work
        self._work_prev = (f, x.copy())
        return work

    def _work_start(self):
        """The contact work's state at the start of a run or a resumed segment: no contact
        force yet, the surface nodes where the structure is."""
        rows = self._surface_nodes
        return np.zeros((len(rows), 2)), self.S.surface().points[rows].copy()

    def summary(self) -> dict:
        """The coupling's fields of summary.json: the layer depth, the steps whose active set
        did not settle, the mean number of contacts, and the LU package's calls per step
        (factorisations, single solves, multiple-right-hand-side solves of the coupled
        system, all Newton iterations of a step)."""
        n = max(self.totals.steps - self._segment_start, 1)       # this process's steps
        return {"layer_depth": self.layer_depth, "active_set_unconverged_steps": self.totals.unsettled,
                "contacts_mean": self.totals.contacts_mean,
                "solver_calls_per_step": {k: v / n for k, v in self.system.calls.items()}}

    # ------------------------------------------------------------------ helpers
    def _masses(self, idx: np.ndarray) -> np.ndarray:
        m = np.asarray(self.F.m, dtype=np.float64)
        return np.full(len(idx), float(m)) if m.ndim == 0 else m[idx]

    def _spacing(self):
        m = np.asarray(self.F.m, dtype=float).ravel()
        rho = np.asarray(self.F.rho, dtype=float).ravel()
        loc = math.sqrt(m[0] / rho[0]) if len(m) and len(rho) else math.inf
        return self.comm.allreduce(loc, op=MPI.MIN)

    def rest_fluid_on_surface(self) -> int:
        """Initial condition: fluid that starts against the structure rests on it.

        A block laid out on its lattice next to the structure has its first column half a
        spacing from the surface, outside the layer |d| (Eq. 21 gives |d| < dx/2 at the
        usual steps), so no contact would hold it at t = 0: the column would relax into the
        gap and then hit the structure.  The particles closer than 0.51 dx to the wetted
        surface but outside the layer are moved along the normal onto the layer's edge
        (φ = |d|), velocity, density and pressure unchanged, so the contact carries the
        load from the first steps: water at rest against a support removed at t = 0.
        Called once, on a fresh start (``coupling.rest_on_surface``).  Returns the number
        of particles moved on all ranks."""
        F, d = self.F, self.layer_depth
        reach = 0.51 * self._spacing()
        moved = 0
        if reach > d and len(F.x):
            con = self._detect_near(wetted(self.S.surface()), reach)[2]
            sel = con.phi > d
            idx = con.idx[sel]
            F.x[idx] -= (con.phi[sel] - d)[:, None] * con.n[sel]
            moved = len(idx)
        return int(allreduce(self.comm, moved, "sum"))

    def _warn_initial_layer(self, phi, target, dt):
        """Eq. 15 is made for particles that enter the layer a little per step.  Fluid that
        STARTS inside it (φ0 < |d|, e.g. |d| above half the spacing of a block touching the
        structure) is pushed out within the first steps at up to 2 newΔ/Δt: warn."""
        vmax = float(2.0 * target.max() / dt) if len(target) else 0.0
        phimin = float(phi.min()) if len(phi) else math.inf
        vmax = self.comm.allreduce(vmax, op=MPI.MAX)
        phimin = self.comm.allreduce(phimin, op=MPI.MIN)
        if vmax > 0.5 * self.v_max and self.comm.Get_rank() == 0:
            advice = (f"use a layer_depth below {phimin:.3g} m or start the fluid farther away" if phimin > 0
                      else "start the fluid at least half a spacing away from the structure")
            warnings.warn(f"fluid starts inside the contact layer (closest particle {phimin:.3g} m from "
                          f"the structure, |d| = {self.layer_depth:.3g} m): the first relocations give "
                          f"it up to {vmax:.3g} m/s; {advice}", stacklevel=3)

    # ------------------------------------------------------------------ load on the structure
    def _structure_load(self, fd, surf):
        """(F_x, F_y, M_z): the load the fluid puts on the structure this step, from the nodal
        contact forces fd = Ws^T λ: −fd at the surface nodes (each DOF once, clamped ones
        included: what the support takes is part of the load), and its moment about the
        origin Σ (x F_y − y F_x) at the nodes' positions at the start of the step.  Its force
        is the impulse of the momentum balance (÷ Δt); all three, integrated over time, are
        behind the fluid_force and fluid_moment probes (take_load)."""
        rows = self._surface_nodes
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

    # ------------------------------------------------------------------ restart
    def get_state(self):
        f0, x0 = self._work_prev
        t = self.totals
        return {"steps": np.array([t.steps, t.contacts, t.unsettled, t.capped], dtype=np.int64),
                "contact_work": np.array([self.contact_work_structure]), "work_force": f0, "work_points": x0,
                **self.newton.get_state(),
                "load_integral": self._load_int.copy(),
                "prev_points": (self._prev_points if self._prev_points is not None else np.zeros((0, 2)))}

    def set_state(self, state):
        counts = [int(v) for v in np.asarray(state["steps"]).ravel()] + [0, 0]
        self.totals = Totals(*counts[:4])
        self._segment_start = self.totals.steps
        self.newton.set_state(state)
        if "load_integral" in state:
            self._load_int = np.asarray(state["load_integral"], dtype=float).ravel()[:4].copy()
        pp = np.asarray(state.get("prev_points", np.zeros((0, 2))))
        self._prev_points = pp if len(pp) else None
        self._work_prev = self._work_start()          # the structure's state is restored first
        if "contact_work" in state:
            self.contact_work_structure = float(np.asarray(state["contact_work"]).ravel()[0])
            f0 = np.asarray(state["work_force"], dtype=float)
            if len(f0):
                self._work_prev = (f0, np.asarray(state["work_points"], dtype=float))
