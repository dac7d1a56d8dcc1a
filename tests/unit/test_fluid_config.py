"""One mapping from ``fluid.scheme`` to the fluid model's coefficients: the case reader, the
tests' factory and the bench all build the fluid through ``FluidConfig.for_scheme``, and the
dataclass's defaults are the case format's (a case that names no model gets the fluid a
``FluidConfig`` built from the lattice alone has)."""
import dataclasses

import pytest

from fsi.case import FLUID_SCHEMES, SCHEMA, Block, FluidConfig, validate

LATTICE = dict(sound_speed=20.0, spacing=0.01, blocks=[Block((0.0, 0.0), (0.1, 0.1))])


def _case(**fluid):
    return validate({"run": {"end_time": 0.01},
                     "fluid": {"sound_speed": 20.0, "spacing": 0.01, **fluid,
                               "block": [{"lower": [0.0, 0.0], "upper": [0.1, 0.1]}]},
                     "wall": [{"points": [[0.0, 0.3], [0.0, 0.0], [0.5, 0.0], [0.5, 0.3]]}]})


def test_a_case_without_a_model_is_the_dataclass_default():
    assert _case().fluid == FluidConfig(**LATTICE)


@pytest.mark.parametrize("scheme", sorted(FLUID_SCHEMES))
def test_a_case_naming_a_scheme_is_for_scheme(scheme):
    assert _case(scheme=scheme).fluid == FluidConfig.for_scheme(scheme, **LATTICE)


def test_the_default_scheme_is_the_schemas():
    default = SCHEMA["fluid"]["scheme"].default
    assert FluidConfig.for_scheme(default, **LATTICE) == FluidConfig(**LATTICE)


def test_a_key_given_wins_over_the_scheme():
    f = _case(scheme="paper", integrator="verlet", density_diffusion={"delta": 0.05, "form": "molteni"}).fluid
    assert (f.integrator, f.delta, f.diffusion_form, f.alpha) == ("verlet", 0.05, "molteni", 1.0)
    assert f == dataclasses.replace(FluidConfig.for_scheme("paper", **LATTICE), integrator="verlet",
                                    delta=0.05, diffusion_form="molteni")


def test_integrator_names_agree_between_the_case_format_and_the_fluid():
    """The case package names the integrators without importing the fluid (its model imports
    nothing of fsi): its choices, its automatic Courant numbers (INTEGRATOR_CFL) and the
    fluid's own list and in-run warning thresholds (fsi.sph.integrate) name the same set,
    and each automatic step sits below its warning."""
    from fsi.case.schema import INTEGRATOR_CFL
    from fsi.sph import integrate
    choices = set(SCHEMA["fluid"]["integrator"].choices)
    assert choices == set(integrate.INTEGRATORS) == set(INTEGRATOR_CFL) == set(integrate.WARN_CFL)
    assert {s["integrator"] for s in FLUID_SCHEMES.values()} <= choices
    for name in choices:
        assert 0.0 < INTEGRATOR_CFL[name] < integrate.WARN_CFL[name], name
