"""Self-convergence measures of a family of runs at spacings dx, dx/2, dx/4, ... (the report's
convergence sections; no physics here).

For a probe signal u(t) computed at spacings h_1 > h_2 > ... (ratio r = h_k / h_{k+1}):

* the RMS difference of successive runs over a window [t0, t1] (each signal interpolated
  linearly on a common grid):  d_k = sqrt(mean_t (u_k - u_{k+1})^2);
* the observed order from three successive runs:  p_k = log(d_k / d_{k+1}) / log r, which
  estimates p where u_h = u + C h^p + ... (Roache 1998, "Verification and Validation in
  Computational Science and Engineering", §5.4; Oberkampf & Roy 2010, §8.6);
* the Richardson estimate of the limit from the two finest runs with that order,
  u* = u_fine + (u_fine - u_coarse) / (r^p - 1), point by point in t, and each run's
  distance to it (the discretisation error of that run, as far as the asymptotic form holds).

The Richardson estimate is formed only when the observed order is at least ``MIN_ORDER``: its
correction is 1/(r^p - 1) times the last difference, 1 at p = 1, 3 at p = 0.42, 17 at p = 0.08,
and an extrapolation by more than three times the last difference says more about the noise
in p than about the limit (Roache 1998 asks for an observed order near the formal one).  An
order below it (or not finite: differences that do not shrink) means the runs are not in the
asymptotic range; the estimate is then None.
"""
from __future__ import annotations

import math

import numpy as np

WINDOW = (0.02, 0.40)     # s: the Antoci gate's comparison window (issue 12)
MIN_ORDER = math.log(4.0 / 3.0) / math.log(2.0)    # 0.415: the correction is at most 3x the last difference


def common_grid(t0: float, t1: float, n: int = 381) -> np.ndarray:
    """The time grid the signals are compared on (1 ms steps over 0.02-0.40 s by default)."""
    return np.linspace(t0, t1, n)


def on_grid(t: np.ndarray, u: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """u(t) interpolated linearly at ``grid``; NaN beyond the signal's last time (a run that
    stopped early)."""
    out = np.interp(grid, t, u)
    out[grid > t[-1] + 1e-12] = np.nan
    return out


def rms(e: np.ndarray) -> float:
    """Root mean square over the finite entries (NaN when there are none)."""
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e * e))) if e.size else math.nan


def successive_differences(signals: list[np.ndarray]) -> list[float]:
    """d_k = RMS(u_k - u_{k+1}) of signals on a common grid, coarse to fine."""
    return [rms(a - b) for a, b in zip(signals[:-1], signals[1:])]


def observed_orders(diffs: list[float], ratio: float = 2.0) -> list[float]:
    """p_k = log(d_k / d_{k+1}) / log(ratio) for successive differences (NaN where undefined)."""
    out = []
    for a, b in zip(diffs[:-1], diffs[1:]):
        out.append(math.log(a / b) / math.log(ratio) if a > 0 and b > 0 and math.isfinite(a / b) else math.nan)
    return out


def richardson(coarse: np.ndarray, fine: np.ndarray, order: float, ratio: float = 2.0,
               min_order: float = MIN_ORDER):
    """u* = fine + (fine - coarse) / (ratio^p - 1), or None when p is not finite or below
    ``min_order`` (module docstring)."""
    if not (math.isfinite(order) and order >= min_order):
        return None
    return fine + (fine - coarse) / (ratio ** order - 1.0)


def study(runs: list[tuple[float, np.ndarray, np.ndarray]], window=WINDOW, ratio: float = 2.0) -> dict:
    """The self-convergence of runs [(spacing, t, u), ...] ordered coarse to fine: the
    successive differences, the observed orders, the Richardson limit from the two finest
    runs (with the finest observed order) and each run's RMS distance to the finest run and
    to the limit.  Returns dict(grid, signals, diffs, orders, limit, to_finest, to_limit)."""
    grid = common_grid(*window)
    sig = [on_grid(t, u, grid) for _, t, u in runs]
    diffs = successive_differences(sig)
    orders = observed_orders(diffs, ratio)
    p = orders[-1] if orders else math.nan
    limit = richardson(sig[-2], sig[-1], p, ratio) if len(sig) >= 2 else None
    return {"grid": grid, "signals": sig, "diffs": diffs, "orders": orders, "order": p, "limit": limit,
            "to_finest": [rms(s - sig[-1]) for s in sig],
            "to_limit": [rms(s - limit) if limit is not None else math.nan for s in sig]}
