"""The structure's checkpoint record (plain arrays) and its energy account."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass
class StructureState:
    """Everything a structure needs to continue a run bitwise: this rank's owned DOF values
    of u, v, a; time and step count; the accumulated damping and traction works; a moving
    clamp's record.  (The factorised tangent is the coupled Newton's, in its own state.)"""

    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    t: float = 0.0
    steps: int = 0
    works: np.ndarray = field(default_factory=lambda: np.zeros(2))
    clamp: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The record as named arrays (a checkpoint's .npz entries)."""
        d = asdict(self)
        d["t"] = np.array([self.t])
        d["steps"] = np.array([self.steps], dtype=np.int64)
        return d

    @classmethod
    def from_arrays(cls, d) -> "StructureState":
        return cls(u=np.asarray(d["u"]), v=np.asarray(d["v"]), a=np.asarray(d["a"]),
                   t=float(np.ravel(d["t"])[0]), steps=int(np.ravel(d["steps"])[0]),
                   works=np.asarray(d.get("works", np.zeros(2)), dtype=float),
                   clamp=np.asarray(d.get("clamp", np.zeros(0))))


class WorkAccount:
    """Work done over each solved step (midpoint in time):
    damping  D += dt v_m^T (b0 M v_m + b1 f_d(u_m, v_m)),  u_m, v_m the step's means (the
    scalar form ``forms.power``, at the Functions forms.ud, forms.vd);
    tractions W += f_t(t_m) . (u_{n+1} - u_n)  (gravity is in the potential energy)."""

    def __init__(self, forms, algebra, loads, comm):
        self.forms, self.algebra, self.loads, self.comm = forms, algebra, loads, comm
        self.damping = 0.0
        self.external = 0.0

    def add_step(self, dt: float, t: float, t_new: float, un, U, vn, V, n: int) -> None:
        if self.forms.power is not None:
            ud, vd = self.forms.ud.x.array, self.forms.vd.x.array
            np.add(un, U, out=ud)
            ud *= 0.5
            np.add(vn, V, out=vd)
            vd *= 0.5
            self.damping += dt * self.algebra.scalar(self.forms.power)
        if self.loads.loads:
            self.external += self.comm.allreduce(self.loads.traction_work(0.5 * (t + t_new), U[:n] - un[:n]))
