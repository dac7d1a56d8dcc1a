"""FluidSolver: the WCSPH fluid behind the interface of docs/INTERFACES.md.

State is plain structure-of-arrays of the particles this rank owns: x, v, a (n, 2), rho, p, m
(n,), plus the density rate and the XSPH sum of the last evaluation.  ``step`` is the scheme
of :mod:`fsi.sph.integrate` (leap-frog or verlet); the rates (Eq. 5-10) come from the pair
loop of :mod:`fsi.sph.rates` over owned, halo (:mod:`fsi.sph.decomposition`) and mirror
(:mod:`fsi.sph.walls`) particles, counting-sorted by cell each step (:mod:`fsi.sph.neighbours`).

Local particle indices (and the arrays themselves) are valid from the end of one ``step`` to
the start of the next: a step may migrate particles between ranks and re-sorts them in cell
order every ``resort_every`` steps.  After a step the coupling may overwrite x, v, a, rho and p
of owned particles in place; the next step starts from those values.  rho is the state
variable, P = Tait(rho): a particle whose p was changed but whose rho was not gets rho from the
inverted Tait law, so an overwrite of either is honoured.

Here: the model's constants, the initial particles, the rate evaluation and the step as its
phases.  Mixed in: the source arrays, halo, migration and cell-order sorts
(:mod:`fsi.sph.sources`), the moving walls' placement and work (:mod:`fsi.sph.wall_motion`),
the coupling's neighbour search and gradients (:mod:`fsi.sph.queries`), the checkpoint record
(:mod:`fsi.sph.state`) and the probes, diagnostics and frames (:mod:`fsi.sph.probes`).
"""
from __future__ import annotations

import time
import warnings
from contextlib import contextmanager

import numpy as np

from fsi.plumbing import allreduce
from fsi.sph import decomposition, integrate, neighbours, parallel, pipeline, rates, walls as wallmod
from fsi.sph.constants import Constants
from fsi.sph.equations import tait_b, tait_density_np, tait_pressure_np
from fsi.sph.probes import FluidProbes
from fsi.sph.queries import FluidQueries
from fsi.sph.sources import SourceArrays
from fsi.sph.state import FluidState
from fsi.sph.wall_motion import WallMotion


def lattice(blocks, dx):
    """Particle centres at lower + (i + 1/2) dx in each block (i = 0 .. n - 1, n from
    :meth:`fsi.case.Block.lattice_shape`).  Returns
    (x (n, 2), top (n,)) with each particle's block top (for the hydrostatic start)."""
    xs, tops = [], []
    for b in blocks:
        nx, ny = b.lattice_shape(dx)
        gx = b.lower[0] + (np.arange(nx) + 0.5) * dx
        gy = b.lower[1] + (np.arange(ny) + 0.5) * dx
        X, Y = np.meshgrid(gx, gy)
        xs.append(np.column_stack([X.ravel(), Y.ravel()]))
        tops.append(np.full(nx * ny, float(b.upper[1])))
    return np.concatenate(xs), np.concatenate(tops)


class FluidSolver(SourceArrays, WallMotion, FluidQueries, FluidState, FluidProbes):
    """Weakly compressible SPH fluid (METHOD.md §1) with mirror walls, numba threads and MPI slabs.

    Parameters: fluid (FluidConfig), walls (list of Wall polylines), gravity (gx, gy), comm
    (an mpi4py communicator or None), threads (numba threads per rank; 0: the cores of the node
    shared among its ranks).  The pair-loop cells are h wide and 2h high (see
    :func:`fsi.sph.rates.pair_rows`; the measured optimum).
    """

    resort_every = 10          # steps between re-sorts of the owned arrays in cell order
    check_every = 20           # steps between in-run time-step checks

    def __init__(self, fluid, walls, gravity, comm=None, threads=0):
        self.cfg = fluid
        self.comm = comm if (comm is not None and comm.Get_size() > 1) else None
        self.rank = 0 if self.comm is None else self.comm.Get_rank()
        self.size = 1 if self.comm is None else self.comm.Get_size()
        self.threads = parallel.set_rank_threads(threads, self.comm)
        self._model(fluid, gravity)
        self.walls = list(walls)
        self.seg, self.adj = wallmod.segments(walls)
        self._moving = wallmod.MovingWalls(walls)     # walls with a [wall.motion]
        self.t = 0.0                                  # time of the state (the walls' clock)
        self.wall_work = 0.0                          # work of the moving walls on this rank's fluid
        self._wall_power = 0.0
        self._fluid_outside_warned = False
        self.csx, self.csy = self.h, 2.0 * self.h      # pair-loop cells (rates.pair_rows)
        self.dmin = 1e-3 * self.dx
        self.decomp = decomposition.Slabs(self.comm, halo_width=2.0 * self.h * 1.0001)
        self.steps = 0
        self.frames_written = 0
        self._t_sph = 0.0
        self._choice = parallel.ThreadChoice()   # threads per step: 1 or all, by timing
        self.timings_detail = {"integrate": 0.0, "migrate": 0.0, "halo": 0.0, "mirrors": 0.0,
                               "sort": 0.0, "density": 0.0, "rates": 0.0}
        self._cap = 0                          # capacity of the source arrays (owned, halo, mirrors)
        self._S = None                         # sources in cell order, built on demand
        self._vh = np.empty((0, 2)); self._rhoh = np.empty(0)
        self._warned_ratio = 0.0

        self._initial_particles(fluid)
        self._resort()
        # rates at t = 0 (the first kick needs a^0 and drho^0)
        self._place_walls(0.0, 0.0)
        self._evaluate(self.a, self.drho, self.xs)
        self._wall_power = self._power()
        self._mark()

    def _model(self, fluid, gravity) -> None:
        """The fluid model's constants from the FluidConfig (fsi.case.model) and gravity."""
        self.dx = float(fluid.spacing)
        self.h = float(fluid.h)
        self.rho0 = float(fluid.density)
        self.c0 = float(fluid.sound_speed)
        self.gamma = float(fluid.gamma)
        self.B = tait_b(self.rho0, self.c0, self.gamma)
        self.mass = float(fluid.particle_mass)
        self.alpha, self.beta, self.eps = float(fluid.alpha), float(fluid.beta), float(fluid.xsph)
        self.delta = float(getattr(fluid, "delta", 0.0))
        self.nu = float(getattr(fluid, "laminar_viscosity", 0.0))
        self.diffusion_form = getattr(fluid, "diffusion_form", "fourtakas")
        self.g = np.array([float(gravity[0]), float(gravity[1])])
        # the pair loop's coefficients of the density diffusion and the laminar viscosity
        # (fsi.sph.equations): 2 delta h c0, g/2 for the Fourtakas form's hydrostatic part
        # (zero for Molteni-Colagrossi), 2 nu; None when the term is off (rates._row_sums)
        self.kdiff = 2.0 * self.delta * self.h * self.c0 if self.delta > 0 else None
        self.gdiff = 0.5 * self.g if self.diffusion_form == "fourtakas" else np.zeros(2)
        self.nu2 = 2.0 * self.nu if self.nu > 0 else None
        self.consts = Constants(self.h, self.mass, self.rho0, self.B, self.c0, self.gamma, self.alpha,
                                self.beta, float(self.gdiff[0]), float(self.gdiff[1]), float(self.g[0]),
                                float(self.g[1]))
        self.hydrostatic_walls = getattr(fluid, "wall_pressure", "mirror") == "hydrostatic"
        self.integrator = getattr(fluid, "integrator", "leapfrog")
        if self.integrator not in integrate.INTEGRATORS:
            raise ValueError(f"fluid integrator {self.integrator!r}: expected one of {integrate.INTEGRATORS}")
        self.verlet = self.integrator == "verlet"
        self.warn_cfl = integrate.WARN_CFL[self.integrator]   # warn when dt exceeds stable_dt(warn_cfl)

    def _initial_particles(self, fluid) -> None:
        """The blocks' lattice at rest under hydrostatic pressure, this rank's slab of it."""
        x, top = lattice(fluid.blocks, self.dx)
        gy = max(-self.g[1], 0.0)              # hydrostatic along -y; no initial pressure for g_y >= 0
        p = self.rho0 * gy * (top - x[:, 1])
        rho = tait_density_np(p, self.rho0, self.c0, self.gamma)
        self.n_global = int(x.shape[0])
        self.decomp.set_cuts_from(x[:, 0])
        mine = self.decomp.owner(x[:, 0]) == self.rank
        self.x = np.ascontiguousarray(x[mine])
        self.rho = np.ascontiguousarray(rho[mine])
        self.v = np.zeros_like(self.x)
        self.a = np.zeros_like(self.x)
        self.drho = np.zeros_like(self.rho)
        self.xs = np.zeros_like(self.x)
        self.p = tait_pressure_np(self.rho, self.rho0, self.c0, self.gamma)

    # ------------------------------------------------------------------ properties
    @property
    def m(self):
        return np.full(self.x.shape[0], self.mass)

    @property
    def timings(self):
        return {"sph": self._t_sph}

    # ------------------------------------------------------------------ internals
    def _mark(self):
        self._p_last = self.p.copy()
        self._rho_last = self.rho.copy()

    def _honour_overwrites(self):
        if self._p_last.shape != self.p.shape:
            return
        integrate.honour_overwrites(self.p, self._p_last, self.rho, self._rho_last, self.rho0, self.B,
                                    self.gamma)

    def _rates(self, n, nb, box, cnt, kick, dt, vh, rhoh, out):
        """Mirrors, cell sort and pair loop over the n owned + (nb - n) halo sources already in
        the source arrays (box, cnt: bounding boxes and image counts per chunk).  With kick the
        final kick writes the state (out = v, a, rho, drho, p, xs, p_last, rho_last); without,
        out = (a, drho, xs) get the rates at rest (a with gravity)."""
        td = self.timings_detail
        t0 = time.perf_counter()
        nm = int(cnt.sum())
        ns = nb + nm
        self._src_capacity(ns, nb)
        if nb:
            xmin, ymin, xmax, ymax = pipeline.reduce_box(box)
        else:
            xmin = ymin = 0.0; xmax = ymax = 1.0
        grid = neighbours.Grid(xmin, ymin, xmax, ymax, self.csx, self.csy)
        moff = np.empty(cnt.size, np.int64)
        if cnt.size:
            moff[0] = nb
            np.cumsum(cnt[:-1], out=moff[1:])
            moff[1:] += nb
        T = parallel.nthreads()
        pipeline.place(self._sx, self._sy, self._svx, self._svy, self._srho, self._swx, self._swy, nb, self._nimg,
                       moff, self.seg,
                       self.adj, 2.0 * self.h, *grid.params(), self._scell, T, parallel.counter())
        if self.hydrostatic_walls and nm:
            rates.hydrostatic_images(self._sx, self._sy, self._srho, nb, self._nimg, self.consts)
        t1 = time.perf_counter()
        order, start = neighbours.counting_order(self._scell, ns, grid.ncells)
        t2 = time.perf_counter()
        kdiff = self.kdiff
        if kick:
            v, a, rho, drho, p, xs, p_last, rho_last = out
            kick = 1
            if self.verlet:
                self._density_pass(n, nb, order, start, grid, dt, rho, drho)
                kick = 2
                kdiff = None             # pass 2 needs no density rate
        else:
            a, drho, xs = out
            v = a; rho = p = p_last = rho_last = drho          # unused (same types)
        t25 = time.perf_counter()
        rates.pair_rows(self._src(), order, start, n, nb, grid.params(), self.consts, kdiff, self.nu2,
                        kick, float(dt), vh, rhoh, (v, a, rho, drho, p, xs, p_last, rho_last), T,
                        parallel.counter())
        t3 = time.perf_counter()
        td["density"] += t25 - t2
        self._order, self._start, self._grid, self._nreal, self._nb = order, start, grid, n, nb
        self._nmirror, self._nhalo = nm, nb - n
        self._S = None
        td["mirrors"] += t1 - t0; td["sort"] += t2 - t1; td["rates"] += t3 - t25

    def _density_pass(self, n, nb, order, start, grid, dt, rho, drho):
        """Pass 1 of the verlet scheme (fsi.sph.integrate): rho^{n+1} = rho^n + dt drho/dt of
        the owned particles into rho, drho, then the sources' densities brought to it: owned,
        halo (exchanged again: the same rows, x unchanged) and the wall images."""
        rates.density_rows(self._src(), order, start, n, nb, grid.params(), self.consts, self.kdiff,
                           float(dt), rho, drho, parallel.nthreads(), parallel.counter())
        self._srho[:n] = rho[:n]
        if nb > n:
            halo = self.decomp.halo(np.column_stack([self._sx[:n], self._srho[:n]]))
            self._srho[n:nb] = halo[:, 1]
        rates.image_densities(self._srho, nb, self._nimg, self.hydrostatic_walls, self._sx, self._sy,
                              self.consts)

    def _sources(self):
        """The sources of the last evaluation in cell order (rates.sorted_sources), cached."""
        if self._S is None:
            self._S = rates.sorted_sources(self._src(), self._order, self._nreal, self._nb, self.consts)
        return self._S

    def _evaluate(self, a, drho, xs):
        """Rates at owned particles from (x, v, rho) of owned + halo + mirror particles (no
        time integration): a (with gravity), drho and the XSPH sum xs written into the arrays
        given; keeps the neighbour data for gradient()."""
        n = self.x.shape[0]
        t0 = time.perf_counter()
        self._src_capacity(n, 0)
        self._sx[:n] = self.x[:, 0]; self._sy[:n] = self.x[:, 1]
        self._svx[:n] = self.v[:, 0]; self._svy[:n] = self.v[:, 1]; self._srho[:n] = self.rho
        nb = self._add_halo(n)
        t1 = time.perf_counter()
        box, cnt = self._count_mirrors(nb)
        self.timings_detail["halo"] += t1 - t0
        self.timings_detail["mirrors"] += time.perf_counter() - t1
        self._rates(n, nb, box, cnt, False, 0.0, self.v, self.rho, (a, drho, xs))

    # ------------------------------------------------------------------ time step
    def stable_dt(self, cfl: float) -> float:
        """min(acoustic, viscous, body force) of :mod:`fsi.sph.integrate`; collective."""
        return min(self.stable_dt_parts(cfl).values())

    def stable_dt_parts(self, cfl: float) -> dict:
        vmax = integrate.max_norm(self.v)
        amax = integrate.max_norm(self.a)
        vmax, amax = allreduce(self.comm, vmax, "max"), allreduce(self.comm, amax, "max")
        return integrate.stable_dt_parts(self.h, self.c0, self.alpha, vmax, amax, cfl, self.nu, self.delta)

    def _check_dt(self, dt):
        parts = self.stable_dt_parts(self.warn_cfl)
        stable = min(parts.values())
        ratio = dt / stable
        if ratio > 1.0 and ratio > 1.5 * self._warned_ratio:
            self._warned_ratio = ratio
            if self.rank == 0:
                which = min(parts, key=parts.get)
                warnings.warn(f"fluid: dt = {dt:.4g} s exceeds the stable step {stable:.4g} s "
                              f"({which} limit at CFL {self.warn_cfl}) after {self.steps} steps; "
                              f"the run may blow up", RuntimeWarning, stacklevel=3)

    def step(self, dt: float) -> None:
        """One step t -> t + dt of the scheme of :mod:`fsi.sph.integrate` (collective), on 1
        thread or on all of this rank's (parallel.ThreadChoice: whichever has recently been
        faster; results are bitwise the same either way, since every kernel is
        chunk-deterministic and the fastmath kernels always run their parallel build)."""
        T = parallel.nthreads()
        k = self._choice.pick(T)
        if k != T:
            parallel.set_threads(k)
        try:
            t_start = time.perf_counter()
            resort = self._step(float(dt))
            elapsed = time.perf_counter() - t_start
            self._t_sph += elapsed
            if not resort:               # (a re-sort step does extra work: not comparable)
                self._choice.record(k, elapsed)
        finally:
            if k != T:
                parallel.set_threads(T)

    def _step(self, dt: float) -> bool:
        """The step as its phases (integrate's docstring): kick and drift, particles to their
        ranks, halo, wall images, (the verlet's density pass,) rates and kick, the walls' work.
        Returns whether the owned arrays were re-sorted in cell order this step."""
        if self.steps % self.check_every == 0:
            self._check_dt(dt)
            self._check_inside_walls()
        self._place_walls(self.t, self.t + dt)
        resort = (self.steps + 1) % self.resort_every == 0
        count = self.size == 1 and not resort       # mirrors counted in the kick-drift pass
        with self._timed("integrate"):
            vh, rhoh, box, cnt = self._kick_drift(dt, count)
        with self._timed("migrate"):
            x, vh, rhoh = self._migrate(vh, rhoh, resort)
        n = x.shape[0]
        with self._timed("halo"):
            nb = self._add_halo(n)
        if not count:
            with self._timed("mirrors"):
                box, cnt = self._count_mirrors(nb)
        self._owned_arrays(n)
        self.x = x
        self._rates(n, nb, box, cnt, True, dt, vh, rhoh,
                    (self.v, self.a, self.rho, self.drho, self.p, self.xs, self._p_last, self._rho_last))
        self._add_wall_work(dt)
        self.t += dt
        self.steps += 1
        return resort

    @contextmanager
    def _timed(self, phase: str):
        """Adds the wall time of the block to timings_detail[phase]."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings_detail[phase] += time.perf_counter() - t0

    def _kick_drift(self, dt: float, count: bool):
        """Kick, drift, the walls' safeguard and (leap-frog) the prediction, in place on x and
        the sources [0, n); with ``count`` the wall images are counted in the same pass.
        Returns (v^{1/2}, rho^{1/2}, the chunks' bounding boxes, their image counts)."""
        n = self.x.shape[0]
        if self._vh.shape[0] != n:
            self._vh = np.empty((n, 2)); self._rhoh = np.empty(n)
        self._src_capacity(n, 0)
        nch = parallel.nchunks(n)
        box = pipeline.fresh_box(nch)
        cnt = np.zeros(nch, np.int64)
        honour = self._p_last.shape == self.p.shape
        pipeline.advance(self.x, self.v, self.a, self.rho, self.drho, self.xs, self.p, self._p_last,
                         self._rho_last, honour, self.rho0, self.B, self.gamma, self.eps, dt, self.seg,
                         self.dmin, self._vh, self._rhoh, self._sx, self._sy, self._svx, self._svy, self._srho,
                         count, self.adj, 2.0 * self.h, self._nimg, box, cnt, self.verlet,
                         parallel.nthreads(), parallel.counter())
        return self._vh, self._rhoh, box, cnt
