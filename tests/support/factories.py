"""The case's dataclasses built for a test without a case file, and the step of a structure
alone as a run takes it."""
from __future__ import annotations

from fsi.case import Block, FluidConfig, Wall


def fluid_config(spacing: float, blocks, sound_speed: float = 20.0, scheme: str = "paper", **over) -> FluidConfig:
    """Water (FluidConfig's defaults: 1000 kg/m^3, Tait gamma = 7, h = 1.3 spacing, XSPH 0.05)
    on the lattice ``blocks`` [(lower, upper), ...], with the fluid model of ``scheme``
    (FluidConfig.for_scheme); ``over`` replaces any FluidConfig field."""
    return FluidConfig.for_scheme(scheme, sound_speed=sound_speed, spacing=spacing,
                                  blocks=[Block(*b) for b in blocks], **over)


def tank(width: float, height: float) -> list[Wall]:
    """An open tank: the floor [0, width] at y = 0 and two side walls up to ``height``, one
    polyline."""
    return [Wall([(0.0, height), (0.0, 0.0), (width, 0.0), (width, height)])]


def structure_step(S, tol: float | None = None):
    """The step of a structure alone as a run takes it (fsi.build.stepper): the coupled
    Newton on no contact rows (fsi.coupling.structure_step.StructureStep) with the case's
    ``structure.newton_tol`` and ``newton_max_iter`` (S.cfg), or ``tol`` in its place;
    ``.step(dt, t_new)``.  On S's communicator (COMM_SELF for a serial structure)."""
    from fsi.coupling.structure_step import StructureStep
    return StructureStep(S, S.comm, S.cfg.newton_tol if tol is None else tol, S.cfg.newton_max_iter)
