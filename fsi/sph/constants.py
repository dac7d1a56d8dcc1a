"""The fluid model's constants as the numba kernels take them: one immutable record.

A kernel that needs the model (the pair loop, the verlet scheme's density pass, the walls'
power) takes a :class:`Constants` instead of a dozen scalar arguments; numba passes a
``NamedTuple`` by value and reads its fields as scalars, so the record costs nothing in the
loop.  The terms that can be switched off (the density diffusion's 2 δ h c0, the laminar
viscosity's 2 ν) are not in it: they stay arguments that are ``None`` when off, so that numba
compiles a loop without them (:func:`fsi.sph.rates._row_sums`).  Built once per solver from
its model (:meth:`fsi.sph.solver.FluidSolver._model`); no physics here beyond the names.
"""
from __future__ import annotations

from typing import NamedTuple


class Constants(NamedTuple):
    """The model's constants (SI units)."""
    h: float        # smoothing length
    m: float        # particle mass (per unit width)
    rho0: float     # reference density of the Tait law (Eq. 11)
    b: float        # Tait B = rho0 c0^2 / gamma (fsi.sph.equations.tait_b)
    c0: float       # reference sound speed
    gamma: float    # Tait exponent
    alpha: float    # artificial viscosity, linear (Eq. 8)
    beta: float     # artificial viscosity, quadratic (Eq. 8)
    gdx: float      # g/2 of the Fourtakas density diffusion's hydrostatic part (0: Molteni-Colagrossi)
    gdy: float
    gx: float       # gravity
    gy: float
