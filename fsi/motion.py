"""Prescribed rigid motion of a wall (``[wall.motion]``): a translation and/or a rotation in time.

A point drawn at x0 (its position at t = 0) is at

    x(t) = c + T(t) + R(theta(t)) (x0 - c),      R(theta) = [[cos, -sin], [sin, cos]],

c the centre of rotation (carried by the translation), and moves with the rigid-body velocity

    v(x, t) = T'(t) + theta'(t) e_z x (x - c - T(t)),
    a(x, t) = T''(t) + theta''(t) e_z x r - theta'(t)^2 r,     r = x - c - T(t).

Each of T (m, two components) and theta (rad, counter-clockwise) is a *profile* in time:

* a table (``time``, values): linear in between the rows, held at the last row after it;
  its first row is at t = 0 with the value 0 (the wall starts where it is drawn);
* a sine (``amplitude``, ``frequency`` f in Hz, ``phase`` phi in rad):
  A [sin(2 pi f t + phi) - sin(phi)], which is 0 at t = 0 (the wall starts where it is drawn)
  and moves with the velocity 2 pi f A cos(phi) at t = 0.

The rate of a table is the slope of the row interval that holds t (the interval [t_k, t_k+1)
containing t; 0 after the last row) and its second rate is 0 (the velocity jumps at the rows).  Pure numpy, no solver imports: the case reader, the SPH
walls and the structure's clamp use the same object.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Table:
    """Piecewise linear profile: ``time`` (k,) increasing from 0, ``values`` (k, m)."""
    time: np.ndarray
    values: np.ndarray

    def _interval(self, t: float) -> int:
        return int(np.searchsorted(self.time, t, side="right")) - 1

    def value(self, t: float) -> np.ndarray:
        k = self._interval(t)
        if k >= len(self.time) - 1:
            return self.values[-1].copy()
        if k < 0:
            return self.values[0].copy()
        s = (t - self.time[k]) / (self.time[k + 1] - self.time[k])
        return (1.0 - s) * self.values[k] + s * self.values[k + 1]

    def rate(self, t: float) -> np.ndarray:
        k = self._interval(t)
        if k < 0 or k >= len(self.time) - 1:
            return np.zeros(self.values.shape[1])
        return (self.values[k + 1] - self.values[k]) / (self.time[k + 1] - self.time[k])

    def rate2(self, t: float) -> np.ndarray:
        return np.zeros(self.values.shape[1])


@dataclass(frozen=True)
class Sine:
    """A [sin(2 pi f t + phi) - sin(phi)] with amplitude A (m,), frequency f (Hz), phase phi."""
    amplitude: np.ndarray
    frequency: float
    phase: float

    def value(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * (math.sin(w * t + self.phase) - math.sin(self.phase))

    def rate(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * (w * math.cos(w * t + self.phase))

    def rate2(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * (-w * w * math.sin(w * t + self.phase))


class RigidMotion:
    """The rigid motion of the module docstring: translation and angle profiles (either may be
    None: no translation, no rotation) and the centre of rotation."""

    def __init__(self, translation=None, angle=None, centre=(0.0, 0.0)):
        self.translation = translation
        self.angle = angle
        self.centre = np.asarray(centre, dtype=float).reshape(2)

    def state(self, t: float):
        """(T (2,), theta, T' (2,), theta') at time t."""
        if self.translation is None:
            T = np.zeros(2); dT = np.zeros(2)
        else:
            T = np.asarray(self.translation.value(t), dtype=float).reshape(2)
            dT = np.asarray(self.translation.rate(t), dtype=float).reshape(2)
        if self.angle is None:
            th = dth = 0.0
        else:
            th = float(np.asarray(self.angle.value(t)).reshape(-1)[0])
            dth = float(np.asarray(self.angle.rate(t)).reshape(-1)[0])
        return T, th, dT, dth

    def position(self, x0, t: float) -> np.ndarray:
        """x(t) of points drawn at x0 (n, 2)."""
        x0 = np.asarray(x0, dtype=float).reshape(-1, 2)
        T, th, _, _ = self.state(t)
        c, s = math.cos(th), math.sin(th)
        r = x0 - self.centre
        return self.centre + T + np.column_stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]])

    def _rates2(self, t: float):
        ddT = np.zeros(2) if self.translation is None else \
            np.asarray(self.translation.rate2(t), dtype=float).reshape(2)
        ddth = 0.0 if self.angle is None else float(np.asarray(self.angle.rate2(t)).reshape(-1)[0])
        return ddT, ddth

    def acceleration(self, x, t: float) -> np.ndarray:
        """Acceleration (n, 2) of the wall's material points now at x (n, 2)."""
        x = np.asarray(x, dtype=float).reshape(-1, 2)
        T, _, _, dth = self.state(t)
        ddT, ddth = self._rates2(t)
        r = x - self.centre - T
        return ddT + ddth * np.column_stack([-r[:, 1], r[:, 0]]) - dth * dth * r

    def velocity(self, x, t: float) -> np.ndarray:
        """Velocity (n, 2) of the wall's material points now at x (n, 2)."""
        x = np.asarray(x, dtype=float).reshape(-1, 2)
        T, _, dT, dth = self.state(t)
        r = x - self.centre - T
        return dT + dth * np.column_stack([-r[:, 1], r[:, 0]])

    @property
    def moves(self) -> bool:
        """Whether the motion is not identically zero (a table of zeros does not move)."""
        for p in (self.translation, self.angle):
            if isinstance(p, Sine) and np.any(p.amplitude != 0.0):
                return True
            if isinstance(p, Table) and np.any(p.values != 0.0):
                return True
        return False


def wall_points(walls, t: float) -> list[np.ndarray]:
    """Every wall's points (k, 2) at time t: as drawn for a fixed wall, moved by its motion."""
    return [np.asarray(w.points, dtype=float) if getattr(w, "motion", None) is None
            else w.motion.position(w.points, t) for w in walls]
