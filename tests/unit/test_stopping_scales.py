"""The coupled Newton's increment scale (newton.StoppingTest): the surface's deformation
apart from its clamp's rigid motion (newton.displacement_scale), bit for bit the largest
displacement while the clamp has not moved."""
import math

import numpy as np

from fsi.coupling.newton import displacement_scale, rigid_fit
from fsi.interfaces import Surface


def _plate(n=9, L=0.1):
    """A straight surface of n points on y = 0 whose first two points are clamped."""
    X = np.column_stack((np.linspace(0.0, L, n), np.zeros(n)))
    fixed = np.zeros(n, dtype=bool)
    fixed[:2] = True
    segs = np.column_stack((np.arange(n - 1), np.arange(1, n)))
    return X, fixed, segs


def _surface(X, x, fixed, segs):
    return Surface(X, x, segs, np.arange(2 * len(X)).reshape(-1, 2), fixed)


def _turned(X, th, c, shift):
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    return (X - c) @ R.T + c + shift


def test_rigid_fit_recovers_rotation_and_translation():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(6, 2))
    x = _turned(X, 1.1, np.array([0.3, -0.2]), np.array([0.05, 0.7]))
    R, c = rigid_fit(X, x)
    assert np.abs(X @ R.T + c - x).max() < 1e-14
    assert abs(math.atan2(R[1, 0], R[0, 0]) - 1.1) < 1e-14


def test_displacement_scale_leaves_the_clamps_rigid_motion_out():
    """A plate turned 90 degrees about a point 0.2 m away (0.28 m of travel) with a 1 mm tip
    deflection on top: the scale is the deflection (to round-off), not the travel."""
    X, fixed, segs = _plate()
    bend = np.zeros_like(X)
    bend[:, 1] = 1e-3 * ((X[:, 0] - X[1, 0]).clip(0.0) / (X[-1, 0] - X[1, 0])) ** 2
    x = _turned(X + bend, math.pi / 2, np.array([-0.2, 0.0]), np.zeros(2))
    s = displacement_scale(_surface(X, x, fixed, segs))
    assert abs(s - 1e-3) < 1e-12, s
    assert np.abs(x - X).max() > 0.2                  # what the plain maximum would have been


def test_displacement_scale_of_a_resting_clamp_is_the_largest_displacement():
    """The clamp has not moved: exactly max|x − X| (bit for bit the scale of a fixed gate)."""
    X, fixed, segs = _plate()
    rng = np.random.default_rng(5)
    x = X + 1e-3 * rng.normal(size=X.shape)
    x[fixed] = X[fixed]
    assert displacement_scale(_surface(X, x, fixed, segs)) == float(np.abs(x - X).max())
    none = np.zeros(len(X), dtype=bool)               # no clamped point on the surface
    x2 = X + 1e-3 * rng.normal(size=X.shape)
    assert displacement_scale(_surface(X, x2, none, segs)) == float(np.abs(x2 - X).max())
