"""The time loop, read as the paper's algorithm.

One coupled step (the README's "Layout and one coupled step"):

1. **SPH step** — the fluid particles move from t to t+Δt (Eq. 5–11, mirror walls);
2. **contact detection** — particles in the layer of depth |d| in front of the deformed
   wetted surface, or inside the structure (Eq. 15–21);
3. **coupled solve** — Eq. 14: structure tangent + particle masses 2m/Δt² + contact rows,
   Newton with an active set, one MUMPS factorisation per iteration;
4. **update** — structure state (Newmark / Wilson-θ), relocated particles (A13–A16, Eq. 22);
5. **output** — probes.csv, frames, checkpoint, progress.

A scene without a structure does 1 and 5; without fluid it steps the structure alone
(2–4 reduce to the coupled step's Newton with no contact rows, fsi.coupling.structure_step).
What a scene lacks is neither imported nor built: the solver modules are imported inside the
builders (fsi.build).  ``run`` is the loop: ``step`` (1–4), ``_output`` (5), then the ranks'
vote on a checkpoint and a stop.
"""
from __future__ import annotations

import math
import os
import signal
import sys
import time
import warnings

from fsi import build, health
from fsi.case import Case
from fsi.energy import ContactWork, EnergyLog
from fsi.errors import CaseError, RunFailure
from fsi.output import checkpoint
from fsi.output.console import Progress
from fsi.output.probes import ProbeWriter
from fsi.output.summary import phase_seconds, write_summary
from fsi.plumbing import any_rank, first_message
from fsi.runstats import RunStats
from fsi.timing import Timers


class Simulation:
    """Builds the scene's parts and runs the time loop, writing into ``outdir``."""

    def __init__(self, case: Case, comm, outdir: str):
        self.case, self.comm, self.outdir = case, comm, outdir
        self.rank, self.size = comm.Get_rank(), comm.Get_size()
        self.timers = Timers()            # the wall time by phase (summary.json's phases_seconds)
        self.fluid = build.fluid_solver(case, comm) if case.fluid is not None else None
        self.structure_comm = build.structure_comm(case, comm)
        self.replicated = self.structure_comm.Get_size() < self.size
        self.structure = (build.structure_solver(case, self.structure_comm, self.timers)
                          if case.structure is not None else None)
        # the step; shorten_last: the last step ends at run.end_time (fsi.build.time_step)
        self.dt, self.shorten_last = build.time_step(case, self.fluid, self.structure, self.rank == 0)
        self.coupler = (build.coupler(case, self.structure, self.fluid, comm, self.dt, self.timers)
                        if case.coupled else None)
        self.boundary = build.boundary(self.structure) if self.coupler is not None else None
        self.stepper = (build.stepper(case, self.structure) if self.coupler is None and self.structure is not None
                        and case.run.analysis == "dynamic" else None)
        self._check_probe_points()
        if self.coupler is not None and case.coupling.rest_on_surface:
            self.coupler.rest_fluid_on_surface()          # a resumed run's checkpoint overrides it
        self.t, self.steps = 0.0, 0
        self.n_out = self.n_frame = 0
        self.wall_before = 0.0            # wall seconds of earlier segments of a resumed run
        self.stats = RunStats()           # the figures over the steps (summary.json)
        self.stop_requested = False
        self._restored = None             # load_checkpoint's result, once it has run
        self.energy = EnergyLog()
        self.contact_work = ContactWork(case.fluid, case.gravity) if self.coupler is not None else None
        self.speed_bound = case.run.max_speed or (case.fluid.sound_speed if case.fluid else math.inf)

    # ------------------------------------------------------------------ set-up
    def _check_probe_points(self) -> None:
        """A structure probe must sit in the structure (checked before any output)."""
        for i, p in enumerate(self.case.probes):
            if p.quantity in ("displacement", "velocity") and not self.structure.contains(p.point):
                raise CaseError(f"probe[{i}].point", list(p.point), "a point inside the structure's reference shape")

    def probe_values(self) -> list[float]:
        """One value per probe.  fluid_force and fluid_moment are the means of the fluid's
        load on the structure over the interval since the previous row (the contact impulse
        over that time: a single step's load is impulsive, one particle entering the layer)."""
        vals = []
        load = None
        if any(p.quantity in ("fluid_force", "fluid_moment") for p in self.case.probes):
            load = self.coupler.take_load()
        for p in self.case.probes:
            if p.quantity in ("displacement", "velocity"):
                vals.append(self.structure.probe(p.point, p.quantity, p.component))
            elif p.quantity == "fluid_force":
                vals.append(load[0] if p.component == "x" else load[1])
            elif p.quantity == "fluid_moment":
                Fx, Fy, Mz = load
                vals.append(Mz - (p.point[0] * Fy - p.point[1] * Fx))
            else:
                vals.append(self.fluid.probe(p))
        return vals

    # ------------------------------------------------------------------ one step
    def step(self) -> None:
        dt, t_new = self.dt, self.t + self.dt
        end = self.case.run.end_time
        if t_new > end - 1e-6 * dt:            # the last step lands on end_time (build.time_step)
            if self.shorten_last:
                dt = end - self.t
            t_new = end
        try:
            self._advance(dt, t_new)
        except RuntimeError as err:          # Newton not converging, a solver failure
            if isinstance(err, RunFailure):
                raise
            raise RunFailure(f"{type(err).__name__}: {err}", time=t_new) from err
        self.t, self.steps = t_new, self.steps + 1
        with self.timers("health"):
            self._check_health()

    def _advance(self, dt: float, t_new: float) -> None:
        T = self.timers
        if self.fluid is not None:
            with T("sph"):
                self.fluid.step(dt)                           # 1. SPH step
        if self.coupler is not None:
            # 2.-4. detect, coupled solve (Eq. 14), structure and particle update
            rep = self.coupler.step(dt, t_new)
            with T("energy"):                                 # the contact's work (fsi.energy)
                self.contact_work.add(self.fluid, self.coupler.moved, rep.contact_work)
            with T("penetration"):                            # the independent measure
                inside = self.boundary.measure(self.fluid.x, self.comm)
            if self.stats.update(rep.iterations, rep, inside):
                self._warn_capped(self.coupler.newton_max_iter, t_new)
        elif self.structure is not None:
            with T("structure"):
                res = self.stepper.step(dt, t_new)            # structure alone: the same Newton
            if self.stats.update(res.iterations, capped=res.capped):
                self._warn_capped(self.stepper.newton_max_iter, t_new)

    def _warn_capped(self, cap: int, t_new: float) -> None:
        """A step that reached the Newton's cap is accepted, counted in summary.json
        (newton_capped_steps) and warned once (the first such step)."""
        if self.rank == 0:
            warnings.warn(f"Newton reached its {cap}-iteration cap at t = {t_new:.6g} s "
                          f"(counted as newton_capped_steps)", stacklevel=3)

    # read by tests and plots: the record's figures
    boundary_penetration = property(lambda self: self.stats.boundary_penetration)
    contact_penetration = property(lambda self: self.stats.contact_penetration)
    penetrating_particles = property(lambda self: self.stats.penetrating_particles)

    def _check_health(self) -> None:
        """Stop within one step of a blow-up (fsi.health) or of a particle deep inside the
        structure (more than half a spacing, the independent measure)."""
        health.check(self.fluid, self.structure, self.speed_bound, self.comm, self.t)
        if self.coupler is not None and self.case.fluid is not None:
            if self.stats.boundary_penetration > 0.5 * self.case.fluid.spacing:
                raise RunFailure(f"a fluid particle {self.stats.boundary_penetration:.3g} m inside the structure "
                                 f"(more than half a spacing)", time=self.t)

    # ------------------------------------------------------------------ output
    def _output(self, force: bool = False) -> None:
        """5. The probes and energy rows due at every output time up to t (``force``: one row
        now), and the frame when one is due."""
        run = self.case.run
        eps = 1e-9 * self.dt
        T = self.timers
        while self.t >= self.n_out * run.output_every - eps or force:
            with T("output.probes"):
                self.probes.write(self.t, self.probe_values())
            with T("output.energy"):
                e = self.energy.measure(self)
                self.energy_writer.write(self.t, [e[k] for k in EnergyLog.FIELDS])
            self.n_out = max(self.n_out + 1, int(math.floor((self.t + eps) / run.output_every)) + 1)
            force = False
        if run.frames_every and self.t >= self.n_frame * run.frames_every - eps:
            with T("output.frames"):
                self.write_frame()
            self.n_frame = int(math.floor((self.t + eps) / run.frames_every)) + 1

    def write_frame(self) -> None:
        fdir = os.path.join(self.outdir, "frames")
        try:
            self._write_frame(fdir)
        except OSError as err:
            raise RunFailure(f"cannot write the frame files in {fdir}: {err.strerror or err}", time=self.t) from None

    def _write_frame(self, fdir: str) -> None:
        if self.rank == 0:
            os.makedirs(fdir, exist_ok=True)
        self.comm.Barrier()
        if self.fluid is not None:
            self.fluid.write_frame(self.t, fdir)
        if self.structure is not None and (self.rank == 0 or not self.replicated):
            self.structure.write_frame(self.t, fdir, self.n_frame)
        try:
            from fsi.output.plots import snapshot_png
            snapshot_png(self, os.path.join(fdir, f"frame_{self.n_frame:05d}.png"))
        except ImportError:
            pass

    def summary(self, status: str, wall: float, error: str | None = None) -> dict:
        """The summary.json fields.  Collective: every rank must call it (the structure's
        natural frequencies, computed on first use, and the energies need all ranks)."""
        s = {
            "status": status,
            "steps": self.steps,
            "time": self.t,
            "dt": self.dt,
            "wall_seconds": wall,
            "fluid_particles": int(self.fluid.n_global) if self.fluid is not None else 0,
            "structure_dofs": int(self.structure.ndofs) if self.structure is not None else 0,
            "ranks": self.size,
        }
        s.update(self.stats.summary(self.steps, self.coupler is not None))
        s.update(phase_seconds(self.timers, wall, self.coupler is not None))
        if self.structure is not None:
            s["natural_frequencies_hz"] = list(self.structure.natural_frequencies)
            s["rayleigh"] = list(self.structure.rayleigh)
        if self.coupler is not None:
            c = self.coupler.summary()
            s["layer_depth"], s["solver_calls_per_step"] = c["layer_depth"], c["solver_calls_per_step"]
        s["energy"] = self.energy.summary()
        if error:
            s["error"] = error
        return s

    # ------------------------------------------------------------------ checkpoint
    def _solvers(self) -> dict:
        """The parts that keep a state, under their checkpoint prefixes."""
        parts = {"fluid": self.fluid, "structure": self.structure, "coupling": self.coupler,
                 "newton": self.stepper}
        return {name: part for name, part in parts.items() if part is not None}

    def save_checkpoint(self, wall: float) -> None:
        """This rank's checkpoint (collective: a failed write on one rank stops every rank)."""
        nbytes = self.comm.bcast((self.probes.flush(), self.energy_writer.flush()), root=0)
        meta = {"t": self.t, "steps": self.steps, "n_out": self.n_out, "n_frame": self.n_frame,
                "dt": self.dt, "probes_bytes": nbytes, "wall": wall, "energy": self.energy.state(),
                "stats": self.stats.state(), "ranks": self.size,
                "contact_work": self.contact_work.state() if self.contact_work else {},
                "phases_seconds": dict(self.timers.seconds)}
        parts = {name: part.get_state() for name, part in self._solvers().items()}
        error = None
        try:
            checkpoint.write(self.outdir, self.rank, meta, parts)
        except RunFailure as err:            # disk full, a read-only folder: every rank stops
            error = str(err)
        error = first_message(self.comm, error)
        if error:
            raise RunFailure(error, time=self.t)

    def load_checkpoint(self, step: int | None = None):
        """Restore the state of the last checkpoint (or of the one at ``step``, which every
        rank holds: fsi.run's choice); returns the probes.csv / energy.csv sizes it recorded.
        Called once (``fsi.run`` calls it before the run, so that a checkpoint that lacks a
        field is refused on every rank before any work; ``run`` reuses it)."""
        if self._restored is not None:
            return self._restored
        meta, parts = checkpoint.read(self.outdir, self.rank, step)
        if meta["ranks"] != self.size:
            raise CaseError("--resume", self.outdir, f"a resume on {meta['ranks']} rank(s), as the run was started")
        self.t, self.steps, self.n_out, self.n_frame = meta["t"], meta["steps"], meta["n_out"], meta["n_frame"]
        self.dt = meta["dt"]
        self.wall_before = meta["wall"]
        self.stats.restore(meta["stats"])
        if self.contact_work is not None:
            self.contact_work.restore(meta["contact_work"])
        self.timers.seconds.update(meta.get("phases_seconds", {}))
        self.energy.restore(meta["energy"])
        for name, part in self._solvers().items():
            # the fluid's and the structure's states are required; a checkpoint may lack
            # the coupler's and the Newton's
            if name in ("fluid", "structure") or name in parts:
                part.set_state(parts[name])
        self._restored = meta["probes_bytes"]
        return self._restored

    # ------------------------------------------------------------------ the loop
    def run(self, resume: bool = False) -> dict:
        """The run: open the outputs, load-step (static) or step to run.end_time, close them,
        write summary.json (rank 0).  A RunFailure ends the run with status "failed"; a
        SIGINT / SIGTERM after a step with "interrupted", after a checkpoint.  Returns the
        summary's fields."""
        self._open_outputs(resume)
        self._started = time.perf_counter()
        self._last_checkpoint = (self._started, self.steps)          # (wall clock, step)
        self._install_sigint()
        status, error = "ok", None
        try:
            if self.case.run.analysis == "static":
                self._run_static()
            else:
                status, error = self._time_loop(resume)
            self.probes.close()                  # the last rows on disk: a failure is the run's
            self.energy_writer.close()
        except RunFailure as err:
            status, error = "failed", str(err)
        finally:
            self.progress.close()
            self.probes.close(quiet=True)
            self.energy_writer.close(quiet=True)
        s = self.summary(status, self._wall(), error)
        if self.rank == 0:
            write_summary(self._summary_path, s)
        return s

    def _time_loop(self, resume: bool) -> tuple[str, str | None]:
        """The steps to run.end_time; after each: 5. output, then the ranks' vote on a
        checkpoint (due, or a stop asked for) and on a failed write.  Returns (status, error)."""
        if not resume:
            self._output(force=True)
        end = self.case.run.end_time - 1e-9 * self.dt
        io_error = None          # a write that failed on this rank, voted on with the flags
        while self.t < end:
            self.step()                                   # 1.-4.
            try:
                self._output()                            # 5.
            except RunFailure as err:
                io_error = io_error or str(err)
            with self.timers("output.progress"):
                self.progress.update(self.t, self.steps)
            with self.timers("loop"):
                due, stop, failed = any_rank(self.comm, self._checkpoint_due(), self.stop_requested,
                                             io_error is not None)
            if failed:                                    # every rank stops together
                raise RunFailure(first_message(self.comm, io_error))
            if due or stop:
                io_error = self._checkpoint()
            if stop:
                return "interrupted", f"stopped by the user at t = {self.t:.6g} s; resume with --resume"
        return "ok", None

    def _open_outputs(self, resume: bool) -> None:
        """probes.csv and energy.csv (a resumed run's cut back to its checkpoint), the
        progress line; rank 0 writes them."""
        run, root = self.case.run, self.rank == 0
        resume_bytes = self.load_checkpoint() if resume else None
        pb, eb = resume_bytes if resume_bytes is not None else (None, None)
        self.probes = ProbeWriter(os.path.join(self.outdir, "probes.csv"), [p.name for p in self.case.probes],
                                  active=root, resume_bytes=pb)
        self.energy_writer = ProbeWriter(os.path.join(self.outdir, "energy.csv"), list(EnergyLog.FIELDS),
                                         active=root and run.analysis != "static", resume_bytes=eb)
        self._summary_path = os.path.join(self.outdir, "summary.json")
        self.progress = Progress(run.end_time, active=root)

    def _wall(self) -> float:
        """Wall seconds of the run, earlier segments of a resumed run included."""
        return self.wall_before + time.perf_counter() - self._started

    def _checkpoint_due(self) -> bool:
        """run.checkpoint_every steps, or run.checkpoint_seconds of wall time, since the last."""
        run = self.case.run
        wall_then, step_then = self._last_checkpoint
        return bool((run.checkpoint_every and self.steps - step_then >= run.checkpoint_every)
                    or time.perf_counter() - wall_then >= run.checkpoint_seconds)

    def _checkpoint(self) -> str | None:
        """The checkpoint and the running summary.json; returns the summary's write error."""
        io_error = None
        with self.timers("checkpoint"):
            self.save_checkpoint(self._wall())
            running = self.summary("running", self._wall())     # collective (see summary)
            if self.rank == 0:
                try:
                    write_summary(self._summary_path, running)
                except OSError as err:
                    io_error = str(err)
        self._last_checkpoint = (time.perf_counter(), self.steps)
        return io_error

    def _run_static(self) -> None:
        """Static analysis: load stepping with Newton; a probes row per load step
        (the ``time`` column holds the load factor)."""
        info = self.structure.solve_static(self.case.run.load_steps,
                                           callback=lambda lam: self.probes.write(lam, self.probe_values()))
        self.steps = self.case.run.load_steps
        self.t = 1.0
        self.stats.update(info["newton_iterations"])

    def _install_sigint(self) -> None:
        """Ctrl-C (SIGINT) or SIGTERM: finish the step, write a checkpoint, stop cleanly.  Once
        stopping, further signals are ignored (a second Ctrl-C must not interrupt the checkpoint,
        the summary or probes.png; under mpirun a Ctrl-C reaches mpirun, which sends the ranks
        SIGTERM)."""
        if not hasattr(signal, "SIGINT") or sys.platform == "win32":
            return

        def handler(signum, frame):          # a repeated signal while stopping changes nothing
            self.stop_requested = True
        try:
            signal.signal(signal.SIGINT, handler)
            signal.signal(signal.SIGTERM, handler)
        except ValueError:                   # not the main thread
            pass
