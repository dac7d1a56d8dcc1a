"""The moving walls as the fluid sees them, a mixin of :class:`fsi.sph.solver.FluidSolver`:
their segments placed in the segment table for each step (:class:`fsi.sph.walls.MovingWalls`),
their power on this rank's fluid (:mod:`fsi.sph.wall_power`) and its work over the steps, the
walls' points at a time, and the check that the fluid stays within the walls' extent."""
from __future__ import annotations

import warnings

import numpy as np

from fsi.motion import wall_points
from fsi.plumbing import allreduce
from fsi.sph import walls as wallmod
from fsi.sph.wall_power import wall_power


class WallMotion:
    """The moving walls' placement, power and work (mixed into FluidSolver)."""

    def _place_walls(self, t_old: float, t_new: float) -> None:
        """The moving walls' segments at t_new (their velocity there) and t_old (walls.py)."""
        if self._moving:
            self._moving.place(self.seg, t_old, t_new)
            self._mseg = np.ascontiguousarray(self.seg[self.seg[:, wallmod.MOVES] != 0.0])

    def _power(self) -> float:
        """Power of the moving walls on this rank's fluid at the last evaluation (fsi.sph.wall_power)."""
        if not self._moving:
            return 0.0
        return wall_power(self._src(), self._swx, self._swy, self._nreal, self._nb, self._order, self._start,
                          self._grid.params(), self._mseg, self.consts, self.nu2)

    def wall_points(self, t: float | None = None) -> list:
        """Every wall's points at time t (default: the state's time)."""
        return wall_points(self.walls, self.t if t is None else t)

    def _check_inside_walls(self) -> None:
        """Moving walls: warn once when fluid has left the walls' extent (more than 2h beside
        or below all walls' points at this time): a motion that lets the fluid escape."""
        if not self._moving or self._fluid_outside_warned:
            return
        pts = np.concatenate(self.wall_points())
        x0, y0 = pts.min(axis=0) - 2.0 * self.h
        x1 = pts[:, 0].max() + 2.0 * self.h
        out = int(np.count_nonzero((self.x[:, 0] < x0) | (self.x[:, 0] > x1) | (self.x[:, 1] < y0)))
        out = int(allreduce(self.comm, out, "sum"))
        if out:
            self._fluid_outside_warned = True
            if self.rank == 0:
                warnings.warn(f"fluid: {out} particle(s) outside the walls' extent (x in [{x0:.4g}, {x1:.4g}] m, "
                              f"y above {y0:.4g} m) at t = {self.t:.4g} s: the walls' motion lets fluid escape",
                              RuntimeWarning, stacklevel=3)

    def _add_wall_work(self, dt: float) -> None:
        """The moving walls' work over the step, trapezoidal in time (fsi.sph.wall_power)."""
        if self._moving:
            power = self._power()
            self.wall_work += 0.5 * dt * (self._wall_power + power)
            self._wall_power = power
