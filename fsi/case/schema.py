"""The case schema: one declarative table of keys per section, and the fluid models' defaults.

The key names are the public contract of ``docs/CASE_FORMAT.md``; the extensions made here
are documented in the README ("Case format").  :mod:`fsi.case.values` converts and checks a
table against its entry here.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Callable

from fsi.case.model import DEFAULT_SCHEME, FLUID_SCHEMES, FluidConfig


@dataclass(frozen=True)
class Key:
    kind: str                    # "float", "int", "str", "bool", "vec2", "points", "strlist", "table",
                                 # "raw" (passed on as read, checked by the section's own code)
    default: Any = None
    required: bool = False
    check: Callable[[Any], bool] | None = None
    expected: str = ""           # human text for the check
    choices: tuple = ()


def _pos(x):
    return x > 0


def _nonneg(x):
    return x >= 0


# the defaults of [fluid]: the FluidConfig dataclass's, so that the two cannot differ
_FLUID = {f.name: f.default for f in fields(FluidConfig)}

SCHEMA: dict[str, dict[str, Key]] = {
    "run": {
        "end_time": Key("float", required=True, check=_pos, expected="a positive time in s"),
        "dt": Key("float", check=_pos, expected="a positive time step in s"),
        "output_every": Key("float", check=_pos, expected="a positive interval in s"),
        "frames_every": Key("float", check=_pos, expected="a positive interval in s"),
        "analysis": Key("str", "dynamic", choices=("dynamic", "static")),
        "load_steps": Key("int", 10, check=lambda n: n >= 1, expected="an integer >= 1"),
        "cfl": Key("float", check=lambda c: 0 < c <= 1, expected="a Courant number in (0, 1]"),
        "checkpoint_every": Key("int", 2000, check=lambda n: n >= 0,
                                expected="a number of steps >= 0 (0: none)"),
        "checkpoint_seconds": Key("float", 60.0, check=_pos, expected="a positive wall time in s"),
        "max_speed": Key("float", check=_pos, expected="a positive speed bound in m/s"),
        "threads": Key("int", 0, check=_nonneg, expected="a thread count >= 0 (0: all cores)"),
    },
    "gravity": {
        "g": Key("vec2", (0.0, -9.81)),
    },
    "fluid": {
        "density": Key("float", _FLUID["density"], check=_pos, expected="a positive density in kg/m^3"),
        "sound_speed": Key("float", required=True, check=_pos, expected="a positive speed in m/s"),
        "spacing": Key("float", required=True, check=_pos, expected="a positive spacing in m"),
        "smoothing_ratio": Key("float", _FLUID["smoothing_ratio"], check=lambda r: 1.0 <= r <= 2.5,
                               expected="h/spacing between 1.0 and 2.5"),
        "gamma": Key("float", _FLUID["gamma"], check=_pos, expected="a positive Tait exponent"),
        "scheme": Key("str", DEFAULT_SCHEME, choices=tuple(FLUID_SCHEMES)),
        "viscosity": Key("table"),
        "density_diffusion": Key("table"),
        "laminar_viscosity": Key("float", check=_nonneg, expected="a kinematic viscosity >= 0 in m^2/s"),
        "wall_pressure": Key("str", choices=("mirror", "hydrostatic")),
        "integrator": Key("str", choices=("leapfrog", "verlet")),
        "xsph": Key("float", _FLUID["xsph"], check=lambda e: 0 <= e <= 1, expected="XSPH epsilon in [0, 1]"),
        "block": Key("table"),
    },
    # the defaults of these keys (None here) come from fluid.scheme: FLUID_SCHEMES
    "fluid.viscosity": {
        "alpha": Key("float", check=_nonneg, expected="a coefficient >= 0"),
        "beta": Key("float", check=_nonneg, expected="a coefficient >= 0"),
    },
    "fluid.density_diffusion": {
        "delta": Key("float", check=lambda d: 0 <= d <= 1, expected="a coefficient in [0, 1] (0: off)"),
        "form": Key("str", choices=("fourtakas", "molteni")),
    },
    "fluid.block": {
        "lower": Key("vec2", required=True),
        "upper": Key("vec2", required=True),
    },
    "wall": {
        "points": Key("points", required=True),
        "name": Key("str"),
        "motion": Key("table"),
    },
    "wall.motion": {                 # checked by _motion (tables or sines)
        "time": Key("raw"),
        "translation": Key("raw"),
        "centre": Key("vec2"),
        "angle": Key("raw"),
    },
    "wall.motion.sine": {
        "amplitude": Key("raw", required=True),
        "frequency": Key("float", required=True, check=_pos, expected="a positive frequency in Hz"),
        "phase": Key("float", 0.0),
    },
    "structure": {
        "material": Key("str", "saint_venant_kirchhoff",
                        choices=("saint_venant_kirchhoff", "neo_hookean", "linear")),
        "density": Key("float", required=True, check=_pos, expected="a positive density in kg/m^3"),
        "youngs_modulus": Key("float", required=True, check=_pos, expected="a positive modulus in Pa"),
        "poisson_ratio": Key("float", required=True, check=lambda n: -1.0 < n < 0.5,
                             expected="a Poisson ratio in (-1, 0.5)"),
        "damping_ratio": Key("float", 0.0, check=lambda z: 0 <= z < 1, expected="a ratio in [0, 1)"),
        "integrator": Key("str", "newmark", choices=("newmark", "wilson")),
        "wilson_theta": Key("float", 1.4, check=lambda t: 1.37 <= t <= 2.0,
                            expected="theta in [1.37, 2] (unconditionally stable range)"),
        "newton_tol": Key("float", 1e-9, check=_pos, expected="a positive relative tolerance"),
        "newton_max_iter": Key("int", 25, check=lambda n: n >= 1, expected="an integer >= 1"),
        "geometry": Key("table"),
        "load": Key("table"),
    },
    "structure.geometry": {
        "lower": Key("vec2"),
        "upper": Key("vec2"),
        "cells": Key("intvec2", (4, 30)),
        "degree": Key("int", 2, choices=(1, 2)),
        "clamped": Key("strlist", ("top",)),   # sides (EDGES), or named curves of the mesh file
        "clamped_to": Key("str"),    # the name of a [[wall]] whose motion the clamped edges follow
        "mesh": Key("str"),
    },
    "structure.load": {
        "edge": Key("str", required=True),   # a side of the rectangle, or a named curve of the mesh file
        "traction": Key("vec2", required=True),
        "ramp_time": Key("float", 0.0, check=_nonneg, expected="a time >= 0 in s"),
    },
    "coupling": {
        "layer_depth": Key("float", check=_pos, expected="a positive depth in m"),
        "friction": Key("float", 0.0, check=_nonneg, expected="a friction constant >= 0"),
        "max_active_set_iter": Key("int", 20, check=lambda n: n >= 1, expected="an integer >= 1"),
        "taylor_correction": Key("bool", True),
        "relocation_limit": Key("str", "approach", choices=("approach", "none")),
        "structure_partition": Key("str", "replicated", choices=("replicated", "distributed")),
        "rest_on_surface": Key("bool", True),
        "factor": Key("str", "mumps", choices=("mumps", "petsc", "superlu")),
    },
    "probe": {
        "name": Key("str", required=True),
        "quantity": Key("str", required=True,
                        choices=("displacement", "velocity", "water_level", "pressure", "surge_front",
                                 "fluid_force", "fluid_moment")),
        "point": Key("points1"),     # required by all but fluid_force, surge_front (checked in validate)
        "component": Key("str", "x", choices=("x", "y")),
        "reference": Key("strlist", ()),   # CSV files (time, value) drawn with the probe in probes.png
    },
}

# run.cfl absent: the Courant number c0 dt/h of the automatic step, by fluid.integrator
# (fsi.sph.integrate; kept here because fsi.case imports no numba).  Each with a margin of 1.5-2
# under the largest it held on every case of cases/ (scripts/courant_sweep.py at 4 mm: the
# leap-frog blows up at 0.45 on the elastic obstacle, the verlet holds 0.6 there and blows up
# at 0.675; README, Numerical methods)
INTEGRATOR_CFL = {"leapfrog": 0.2, "verlet": 0.4}

TOP_LEVEL = ("run", "gravity", "fluid", "wall", "structure", "coupling", "probe")
EDGES = ("left", "right", "top", "bottom")   # the sides of the rectangle (and of any mesh's bounding box)
