"""The validated case as dataclasses: what the time loop, the solvers and the outputs read.

Plain data with no imports from the rest of fsi (a wall's or a clamp's motion is an
``fsi.motion.RigidMotion`` held as ``Any``), so any module may import the model without
importing the reader, the schema or a solver.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any


@dataclass
class RunConfig:
    end_time: float
    dt: float | None
    output_every: float
    frames_every: float | None
    analysis: str
    load_steps: int
    cfl: float
    checkpoint_every: int
    checkpoint_seconds: float
    max_speed: float | None
    threads: int


@dataclass
class Block:
    lower: tuple[float, float]
    upper: tuple[float, float]

    def lattice_shape(self, dx: float) -> tuple[int, int]:
        """(nx, ny): the particles of the block's lattice at spacing dx along x and y,
        floor(size/dx) with a tolerance of 1e-9 dx (a block of exactly k spacings has k)."""
        return (int(math.floor((self.upper[0] - self.lower[0]) / dx + 1e-9)),
                int(math.floor((self.upper[1] - self.lower[1]) / dx + 1e-9)))


# fluid.scheme: the defaults of the fluid model's keys, by the case's key names (a key given
# in the case wins).  "paper": the paper's Eq. 5-11 (alpha = 1, beta = 0.2, no density
# diffusion, no laminar viscosity, the leap-frog).  "delta_sph": density diffusion (Fourtakas et
# al. 2019, delta = 0.1) with a small artificial viscosity, water's kinematic viscosity and the
# Stormer-Verlet integrator (symplectic for the acoustics: fsi.sph.integrate); why these values:
# README, Choices.
FLUID_SCHEMES = {
    "paper": {"alpha": 1.0, "beta": 0.2, "delta": 0.0, "form": "fourtakas", "laminar_viscosity": 0.0,
              "wall_pressure": "mirror", "integrator": "leapfrog"},
    "delta_sph": {"alpha": 0.01, "beta": 0.0, "delta": 0.1, "form": "fourtakas", "laminar_viscosity": 1.0e-6,
                  "wall_pressure": "hydrostatic", "integrator": "verlet"},
}
DEFAULT_SCHEME = "delta_sph"       # fluid.scheme when the case names none
_DEFAULT = FLUID_SCHEMES[DEFAULT_SCHEME]


@dataclass
class FluidConfig:
    """The fluid: water's constants, the particle lattice and the fluid model's coefficients.

    The defaults are the case format's (``fsi.case.schema`` reads them from here): water at
    1000 kg/m^3, h = 1.3 spacing, Tait gamma = 7, XSPH 0.05 and the model of
    ``DEFAULT_SCHEME``; ``FluidConfig.for_scheme`` gives another scheme's coefficients."""
    sound_speed: float
    spacing: float
    blocks: list[Block]
    density: float = 1000.0
    smoothing_ratio: float = 1.3
    gamma: float = 7.0
    xsph: float = 0.05
    alpha: float = _DEFAULT["alpha"]                       # artificial viscosity (paper Eq. 9)
    beta: float = _DEFAULT["beta"]
    delta: float = _DEFAULT["delta"]                       # density diffusion coefficient (0: off)
    diffusion_form: str = _DEFAULT["form"]                 # "fourtakas" or "molteni" (fsi.sph.equations)
    laminar_viscosity: float = _DEFAULT["laminar_viscosity"]   # kinematic viscosity nu [m^2/s] (0: off)
    wall_pressure: str = _DEFAULT["wall_pressure"]         # wall images: "mirror" (same rho) or "hydrostatic"
    integrator: str = _DEFAULT["integrator"]               # "leapfrog" or "verlet" (fsi.sph.integrate)

    @classmethod
    def for_scheme(cls, scheme: str, **fields) -> "FluidConfig":
        """The fluid with the coefficients of ``scheme`` (a key of FLUID_SCHEMES); ``fields``
        (any FluidConfig field) win over the scheme's."""
        m = FLUID_SCHEMES[scheme]
        model = {"alpha": m["alpha"], "beta": m["beta"], "delta": m["delta"], "diffusion_form": m["form"],
                 "laminar_viscosity": m["laminar_viscosity"], "wall_pressure": m["wall_pressure"],
                 "integrator": m["integrator"]}
        return cls(**{**model, **fields})

    @property
    def h(self) -> float:
        """Smoothing length h = smoothing_ratio * spacing."""
        return self.smoothing_ratio * self.spacing

    @property
    def particle_count(self) -> int:
        """Particles of the initial lattice, summed over the blocks (no allocation)."""
        return sum(nx * ny for nx, ny in (b.lattice_shape(self.spacing) for b in self.blocks))

    @property
    def particle_mass(self) -> float:
        """m = rho0 dx^2 per unit width (2D)."""
        return self.density * self.spacing ** 2


@dataclass
class Wall:
    points: list[tuple[float, float]]
    name: str | None = None
    motion: Any = None           # fsi.motion.RigidMotion, or None for a fixed wall


@dataclass
class Load:
    edge: str
    traction: tuple[float, float]
    ramp_time: float


@dataclass
class Geometry:
    lower: tuple[float, float] | None
    upper: tuple[float, float] | None
    cells: tuple[int, int]
    degree: int
    clamped: tuple[str, ...]
    mesh: str | None             # absolute path to a .geo/.msh file, or None for the rectangle
    clamped_to: str | None = None   # name of the wall whose motion the clamped edges follow
    clamp_motion: Any = None        # that wall's fsi.motion.RigidMotion (set by validate)


@dataclass
class StructureConfig:
    material: str
    density: float
    youngs_modulus: float
    poisson_ratio: float
    damping_ratio: float
    integrator: str
    wilson_theta: float
    newton_tol: float
    newton_max_iter: int
    geometry: Geometry
    loads: list[Load]


@dataclass
class CouplingConfig:
    layer_depth: float | None    # None: the default of Eq. 21, chosen by fsi.coupling.ssosd
    friction: float
    max_active_set_iter: int
    taylor_correction: bool
    structure_partition: str = "replicated"   # on several ranks: a copy of the structure on each
    rest_on_surface: bool = True              # fluid starting next to the structure rests on it
    factor: str = "mumps"                     # LU of the structure's K in the coupled solve
    relocation_limit: str = "approach"        # Eq. 15's target limited by the step's approach (ssosd)


@dataclass
class Probe:
    name: str
    quantity: str
    point: tuple[float, ...] | None   # (x, y), (x,) for water_level, None for fluid_force, surge_front
    component: str
    reference: tuple[str, ...] = ()   # absolute paths of reference curves (time, value) for probes.png


@dataclass
class Case:
    run: RunConfig
    gravity: tuple[float, float]
    fluid: FluidConfig | None
    walls: list[Wall]
    structure: StructureConfig | None
    coupling: CouplingConfig | None
    probes: list[Probe]
    source: str = ""             # path of the TOML file
    raw: dict = field(default_factory=dict)   # the validated TOML tree, overrides applied

    @property
    def coupled(self) -> bool:
        return self.fluid is not None and self.structure is not None

    def as_run(self) -> dict:
        """The validated tree with its file paths (mesh, probe references) made absolute:
        what ``case.toml`` in the output folder holds, runnable from anywhere."""
        tree = dict(self.raw)
        if self.structure is not None and self.structure.geometry.mesh:
            tree["structure"] = {**tree["structure"], "geometry": {**tree["structure"]["geometry"],
                                                                   "mesh": self.structure.geometry.mesh}}
        if self.probes and any(p.reference for p in self.probes):
            raw = tree["probe"] if isinstance(tree["probe"], list) else [tree["probe"]]
            tree["probe"] = [{**r, "reference": list(p.reference)} if p.reference else r
                             for r, p in zip(raw, self.probes)]
        return tree
