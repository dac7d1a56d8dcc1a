"""What the coupling needs of a fluid and of a structure, and the surface they share.

Neither part imports the other, and the coupling imports neither (docs/INTERFACES.md): they
meet in this module.  ``Surface`` is the one data type that crosses from the structure to the
coupling (the structure fills it, the coupling, the tests' stand-ins and the benchmark read
it); ``Fluid`` and ``Structure`` are the protocols the coupler is written against
(``typing.Protocol``: the real solvers and the stand-ins satisfy them by shape, nothing is
inherited).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class Surface:
    """The structure's wetted boundary, the same arrays on every rank.

    Segments A → B are oriented so that the outward normal is (dy, −dx)/l (the body on the
    left); a Q2 edge is two linear segments through its mid node.  The segment geometry the
    contact uses (tangents, normals, pseudo-normals) is derived from ``points`` in one place,
    ``fsi.coupling.surface.wetted``."""
    points_ref: np.ndarray              # (n, 2) reference coordinates
    points: np.ndarray                  # (n, 2) deformed coordinates (current iterate)
    segments: np.ndarray                # (m, 2) int64 indices into points
    dofs: np.ndarray                    # (n, 2) int64 global indices of each point's x, y DOF in K and r
    fixed: np.ndarray | None = None     # (n,) bool: the point's DOFs are clamped (zero increment)
    velocities: np.ndarray | None = None  # (n, 2) nodal velocities, where the structure gives them

    def __post_init__(self):
        if self.fixed is None:
            self.fixed = np.zeros(len(self.points), dtype=bool)


class Fluid(Protocol):
    """The fluid as the coupler sees it: this rank's particles (structure of arrays, the
    coupler overwrites x, v, p, rho of relocated ones in place), a cell-list query and the
    gradients of Eq. 22."""
    x: np.ndarray        # (n, 2)
    v: np.ndarray        # (n, 2)
    a: np.ndarray        # (n, 2)
    rho: np.ndarray      # (n,)
    p: np.ndarray        # (n,)
    m: np.ndarray        # (n,) or a scalar

    def neighbours_near(self, points: np.ndarray, radius: float) -> np.ndarray:
        """Local particle indices within ``radius`` of any of ``points`` (k, 2)."""

    def taylor_gradients(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(∇ρ, ∇p), each (k, 2), at local particles ``idx`` before they are moved (Eq. 22)."""


class Structure(Protocol):
    """One implicit step of the structure split in parts, so that the coupler can put the
    contact inside its Newton iterations (docs/INTERFACES.md).  Clamped DOFs have a zero
    increment in Newton (K has identity rows there, r is zero)."""

    def begin_step(self, dt: float, t_new: float) -> None:
        """Predictor of the integrator for the step to ``t_new``."""

    def assemble(self, matrix: bool = True):
        """(K, r) at the current iterate: the effective tangent (PETSc Mat, refilled in place)
        and r = −residual (PETSc Vec); ``matrix=False`` refreshes r only."""

    def apply_increment(self, dU) -> None:
        """U += dU (a PETSc Vec in r's layout)."""

    def end_step(self) -> None:
        """Velocities and accelerations of the converged step; time advances."""

    def surface(self) -> Surface:
        """The wetted boundary at the current iterate."""
