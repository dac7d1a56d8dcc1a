"""Energy balance of a run (per unit width, J/m): what is stored, and what was dissipated.

Fluid (sums over particles, m_i = ρ0 dx²):

* kinetic          K_f = ½ Σ m_i |v_i|²
* gravitational    G_f = −Σ m_i g·x_i
* internal         U_f = Σ m_i e(ρ_i), with the Tait law (Eq. 11), P = B((ρ/ρ0)^γ − 1),
  B = ρ0 c0²/γ, the specific energy of compression e(ρ) = ∫_{ρ0}^{ρ} P/ρ'² dρ'
  = B [ (ρ^{γ−1} − ρ0^{γ−1}) / ((γ−1) ρ0^γ) + 1/ρ − 1/ρ0 ].

Structure (from the structure solver's ``energy()``): kinetic ½ u̇ᵀ M u̇, elastic ∫ ψ(F) dX,
gravitational −∫ ρ_s g·(X + u) dX, and the work dissipated by Rayleigh damping
∫ u̇ᵀ C u̇ dt.

Moving walls: the work W_wall = ∫ Σ F_ik·w_k dt the walls' images do on the fluid (F_ik the
force of image k on particle i, w_k the wall's velocity where k was reflected;
fsi.sph.wall_power), summed over the steps by the fluid solver.

Contact (SSOSD relocations): the work it does on the fluid, W_cf = the energy (kinetic +
gravitational + internal) the coupler's update adds to the particles it moves, measured from
their states before and after it (:class:`ContactWork`); on the structure, W_cs = the work of
the contact's nodal forces f = −Ws^T λ on the surface nodes' displacement, trapezoidal in time
(Newmark's energy rule), ½ (f_n + f_{n+1})·(x_{n+1} − x_n) (the coupler's
``StepReport.contact_work``).  Both are kept in :class:`ContactWork`.  Their sum
W_c = W_cf + W_cs is what the contact puts in (the relocation is dissipative: W_c ≤ 0;
reported as contact_dissipated = −W_c).

What artificial viscosity, XSPH and the SPH time discretisation dissipate is the remainder:
E(0) + W_ext + W_c + W_wall − E(t) − D_damping (reported as "other_dissipated": viscosity +
numerical).
"""
from __future__ import annotations

import numpy as np

from fsi.plumbing import allreduce


def tait_specific_energy(rho, rho0: float, c0: float, gamma: float):
    """e(ρ) = ∫_{ρ0}^{ρ} P(ρ')/ρ'² dρ' for the Tait equation of state (Eq. 11)."""
    B = rho0 * c0 ** 2 / gamma
    return B * ((rho ** (gamma - 1) - rho0 ** (gamma - 1)) / ((gamma - 1) * rho0 ** gamma)
                + 1.0 / rho - 1.0 / rho0)


def fluid_energy(fluid, fluid_cfg, gravity, comm) -> dict:
    """Kinetic, gravitational and internal energy of all particles (collective over
    ``comm``; None: this process's particles)."""
    m = np.broadcast_to(np.asarray(fluid.m, dtype=float), (len(fluid.x),))
    g = np.asarray(gravity, dtype=float)
    local = np.array([
        0.5 * float(np.sum(m * np.einsum("ij,ij->i", fluid.v, fluid.v))),
        -float(np.sum(m * (fluid.x @ g))),
        float(np.sum(m * tait_specific_energy(np.asarray(fluid.rho), fluid_cfg.density,
                                              fluid_cfg.sound_speed, fluid_cfg.gamma))),
        float(getattr(fluid, "wall_work", 0.0)),
    ])
    tot = allreduce(comm, local, "sum")
    return {"fluid_kinetic": tot[0], "fluid_gravitational": tot[1], "fluid_internal": tot[2],
            "wall_work": tot[3]}


def particle_energy(x, v, rho, m, fluid_cfg, gravity) -> float:
    """K + G + U of the given particles (this rank's, no reduction)."""
    m = np.broadcast_to(np.asarray(m, dtype=float), (len(x),))
    g = np.asarray(gravity, dtype=float)
    return float(np.sum(m * (0.5 * np.einsum("ij,ij->i", v, v) - x @ g
                             + tait_specific_energy(np.asarray(rho), fluid_cfg.density,
                                                    fluid_cfg.sound_speed, fluid_cfg.gamma))))


class ContactWork:
    """W_c = W_cf + W_cs, the contact's work, kept in one place.  ``add()`` after each coupled
    step: W_cf += the energy change of the particles the coupler's update moved on this rank
    (their state before the update and their indices, ``Coupler.moved``), W_cs += the
    contact's work on the structure over the step (the coupler's step report; the same on
    every rank: all contacts are gathered)."""

    def __init__(self, fluid_cfg, gravity):
        self.cfg, self.g = fluid_cfg, gravity
        self.fluid = 0.0
        self.structure = 0.0

    def add(self, fluid, moved, structure_work: float) -> None:
        idx, x0, v0, rho0 = moved
        if len(idx):
            m = np.broadcast_to(np.asarray(fluid.m, dtype=float), (len(fluid.x),))[idx]
            self.fluid += (particle_energy(fluid.x[idx], fluid.v[idx], fluid.rho[idx], m, self.cfg, self.g)
                           - particle_energy(x0, v0, rho0, m, self.cfg, self.g))
        self.structure += structure_work

    def total(self, comm) -> float:
        """W_c over all ranks (collective)."""
        return allreduce(comm, self.fluid, "sum") + self.structure

    def state(self) -> dict:
        return {"fluid": self.fluid, "structure": self.structure}

    def restore(self, st: dict) -> None:
        self.fluid, self.structure = float(st["fluid"]), float(st["structure"])


class EnergyLog:
    """Collects the energy balance at output times; ``summary()`` for summary.json."""

    FIELDS = ("fluid_kinetic", "fluid_gravitational", "fluid_internal", "structure_kinetic",
              "structure_elastic", "structure_gravitational", "damping_dissipated", "external_work",
              "contact_work", "wall_work")

    def __init__(self):
        self.initial: dict | None = None
        self.last: dict | None = None

    def measure(self, sim) -> dict:
        e = dict.fromkeys(self.FIELDS, 0.0)
        if sim.fluid is not None:
            e.update(fluid_energy(sim.fluid, sim.case.fluid, sim.case.gravity, sim.comm))
        if sim.structure is not None and hasattr(sim.structure, "energy"):
            e.update({k: float(v) for k, v in sim.structure.energy().items() if k in self.FIELDS})
        if getattr(sim, "contact_work", None) is not None:
            e["contact_work"] = sim.contact_work.total(sim.comm)
        e["stored"] = sum(e[k] for k in self.FIELDS[:6])
        if self.initial is None:
            self.initial = dict(e)
        self.last = e
        return e

    def summary(self) -> dict:
        if self.initial is None or self.last is None:
            return {}
        i, f = self.initial, self.last
        damping = f["damping_dissipated"] - i["damping_dissipated"]
        ext = f["external_work"] - i["external_work"]
        contact = f.get("contact_work", 0.0) - i.get("contact_work", 0.0)
        wall = f.get("wall_work", 0.0) - i.get("wall_work", 0.0)
        return {"initial": i["stored"], "final": f["stored"], "damping_dissipated": damping,
                "external_work": ext, "contact_dissipated": -contact, "wall_work": wall,
                "other_dissipated": i["stored"] + ext + contact + wall - f["stored"] - damping,
                "final_parts": {k: f.get(k, 0.0) for k in self.FIELDS}}

    def state(self) -> dict:
        return {"initial": self.initial, "last": self.last}

    def restore(self, st: dict) -> None:
        self.initial, self.last = st.get("initial"), st.get("last")
