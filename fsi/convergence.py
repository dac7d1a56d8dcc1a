"""Discretisation error from a family of runs at successive refinements: the observed order,
Richardson extrapolation and the grid convergence index (GCI).  Numerics only: no runs, no
files (``python -m fsi.refine`` and the report's convergence section call these).

Notation (Celik et al. 2008, "Procedure for estimation and reporting of uncertainty due to
discretization in CFD applications", J. Fluids Eng. 130, 078001; Roache 1998, "Verification
and Validation in Computational Science and Engineering", Hermosa, ch. 5; ASME V&V 20-2009
§5): levels 1 (finest), 2, 3 with representative spacings h1 < h2 < h3, ratios
r21 = h2/h1, r32 = h3/h2, values phi_k, differences eps21 = phi2 - phi1, eps32 = phi3 - phi2.
When u_h = u* + C h^p + ..., then

* the observed (apparent) order p solves (Celik Eq. 3a-c)
      p = [ln|eps32/eps21| + q(p)] / ln r21,   q(p) = ln[(r21^p - s) / (r32^p - s)],
      s = sign(eps32/eps21)
  (q = 0 and p = ln|eps32/eps21| / ln r for a constant ratio; Celik takes |.| of the whole
  right side, here p keeps its sign so that differences which grow under refinement, p < 0,
  are told apart from convergence);
* the Richardson estimate of u* (Celik Eq. 4)   phi_ext = (r21^p phi1 - phi2) / (r21^p - 1);
* the relative errors (Celik Eq. 5a-b)  e_a = |(phi1 - phi2)/phi1|, e_ext = |(phi_ext - phi1)/phi_ext|;
* the fine-grid convergence index (Celik Eq. 5c; Roache 1998 Eq. 5.6.1)
      GCI_fine = Fs e_a / (r21^p - 1),
  the relative half-width of the band around phi1 that holds u* with ~95 % confidence; its
  absolute form Fs |phi1 - phi2| / (r21^p - 1) is the error bar used here.  Safety factor
  Fs = 1.25 when three levels give the order, Fs = 3 when two levels and an assumed (formal)
  order are all there is (Roache 1998 §5.6).

The convergence is classified by R = eps21/eps32 (Stern et al. 2001, J. Fluids Eng. 123, 793):
0 < R < 1 monotone, -1 < R < 0 oscillatory (the order from |R|, flagged), |R| >= 1 the
differences do not shrink: not converged, no error bar.

Choices where the sources leave room:

* An observed order below ``MIN_ORDER`` is not in the asymptotic range: the Richardson
  correction 1/(r^p - 1) of the last difference is 1 at p = 1, 3 at p = 0.42, 17 at p = 0.08,
  and a correction above three times the last difference says more about the noise in p than
  about the limit.  No error bar is given then.
* An observed order above the scheme's formal order is used only up to the formal order
  (Oberkampf & Roy 2010, "Verification and Validation in Scientific Computing", §8.7.2: an
  order above the formal one is not expected to last under further refinement; the lower order
  gives the wider, safer band).
* A curve u(t) (a probe's time series) gets one observed order, from the RMS differences of
  successive levels over the curve, d_k = sqrt(mean_t (u_k - u_{k+1})^2): the differences of
  the curves shrink like h^p where u_h(t) = u*(t) + C(t) h^p, whatever C(t).  The band at each
  output time is then Fs |u1(t) - u2(t)| / (r21^p - 1) with that order: a global order with
  local differences (Celik 2008 report an average order for profiles; Phillips & Roy 2014,
  J. Fluids Eng. 136, 121401, find the globally averaged order more reliable than the local
  orders, which scatter and flip sign where the differences cross zero).
* That local band is never narrower than its own RMS over the curve (the curve's estimated RMS
  error, ``CurveResult.error_rms``): where the two finest curves cross, their difference is
  zero while the error is not, and the band would pinch to nothing there.  Measured on the
  Antoci gate (tip x): the local band of the 4/2/1 mm levels held the 0.5 mm run at 78 % of
  the output times of 0.02-0.40 s, with the floor at 100 %; the 8/4/2 mm band against a 1 mm
  run (0.02-0.20 s): 71 % and 99 %.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

WINDOW = (0.02, 0.40)     # s: the Antoci gate's comparison window (issue 12)
MIN_ORDER = math.log(4.0 / 3.0) / math.log(2.0)    # 0.415: the correction is at most 3x the last difference
SAFETY_THREE = 1.25       # Fs with the order observed from three levels (Celik 2008; Roache 1998)
SAFETY_TWO = 3.0          # Fs with two levels and an assumed order (Roache 1998 §5.6)


# ---------------------------------------------------------------------------- signals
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
    e = np.asarray(e, dtype=float)
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e * e))) if e.size else math.nan


def successive_differences(signals: list[np.ndarray]) -> list[float]:
    """d_k = RMS(u_k - u_{k+1}) of signals on a common grid, coarse to fine."""
    return [rms(a - b) for a, b in zip(signals[:-1], signals[1:])]


# ---------------------------------------------------------------------------- Celik's formulas
def observed_order(eps21: float, eps32: float, r21: float, r32: float,
                   tol: float = 1e-13, max_iter: int = 500) -> float:
    """The observed order p from the fine difference eps21 = phi2 - phi1 and the coarse one
    eps32 = phi3 - phi2 (Celik 2008 Eq. 3a-c, fixed-point iteration from q = 0; module
    docstring).  Negative when the differences grow under refinement; NaN when undefined
    (a zero difference, or no fixed point)."""
    if not (math.isfinite(eps21) and math.isfinite(eps32)) or eps21 == 0.0 or eps32 == 0.0:
        return math.nan
    ratio = eps32 / eps21
    s = 1.0 if ratio > 0 else -1.0
    lnr = math.log(abs(ratio))
    p = lnr / math.log(r21)
    if abs(r21 - r32) < 1e-12 * r21:
        return p
    for _ in range(max_iter):
        num, den = r21 ** p - s, r32 ** p - s
        if num <= 0 or den <= 0:
            return math.nan
        new = (lnr + math.log(num / den)) / math.log(r21)
        if abs(new - p) <= tol * max(1.0, abs(p)):
            return new
        p = new
    return math.nan


def extrapolate(phi1, phi2, r21: float, p: float):
    """The Richardson estimate of the limit, (r21^p phi1 - phi2) / (r21^p - 1) (Celik Eq. 4);
    phi1, phi2 numbers or arrays (point by point)."""
    a = r21 ** p
    return (a * phi1 - phi2) / (a - 1.0)


def approximate_relative_error(phi1: float, phi2: float) -> float:
    """e_a = |(phi1 - phi2) / phi1| (Celik Eq. 5a)."""
    return abs((phi1 - phi2) / phi1)


def extrapolated_relative_error(phi1: float, phi_ext: float) -> float:
    """e_ext = |(phi_ext - phi1) / phi_ext| (Celik Eq. 5b)."""
    return abs((phi_ext - phi1) / phi_ext)


def gci_fine(phi1: float, phi2: float, r21: float, p: float, safety: float = SAFETY_THREE) -> float:
    """GCI_fine = Fs e_a / (r21^p - 1), relative to phi1 (Celik Eq. 5c; Roache 1998 Eq. 5.6.1)."""
    return safety * approximate_relative_error(phi1, phi2) / (r21 ** p - 1.0)


def error_band(phi1, phi2, r21: float, p: float, safety: float):
    """The absolute half-width of the GCI band about phi1, Fs |phi1 - phi2| / (r21^p - 1)
    (GCI_fine times |phi1|); numbers or arrays."""
    return safety * np.abs(np.asarray(phi1) - np.asarray(phi2)) / (r21 ** p - 1.0)


def classify(eps21: float, eps32: float) -> str:
    """'monotone', 'oscillatory', 'diverging' (|eps21| >= |eps32|, the differences do not
    shrink) or 'unchanged' (both zero) from R = eps21/eps32 (Stern et al. 2001)."""
    if eps21 == 0.0 and eps32 == 0.0:
        return "unchanged"
    if eps21 == 0.0:
        return "monotone"
    if eps32 == 0.0 or abs(eps21) >= abs(eps32):
        return "diverging"
    return "monotone" if eps21 * eps32 > 0 else "oscillatory"


# ---------------------------------------------------------------------------- estimates
@dataclass
class Estimate:
    """The error estimate of one quantity (a scalar, or a curve in RMS form) of the finest
    level.  ``method``: 'richardson' (three levels, observed order, Fs 1.25), 'gci2' (two
    levels, formal order, Fs 3) or 'none' (not converged: ``reason`` says why).  ``order``:
    the observed order (NaN with two levels), ``order_used`` the order of the band."""
    method: str
    order: float
    order_used: float
    safety: float
    convergence: str
    reason: str = ""
    r21: float = math.nan
    notes: list = field(default_factory=list)

    @property
    def converged(self) -> bool:
        return self.method != "none"

    def describe(self) -> str:
        if self.method == "richardson":
            capped = f", used {self.order_used:.2f} (the formal order)" if self.order_used < self.order else ""
            return (f"Richardson with the observed order {self.order:.2f}{capped}, GCI Fs {self.safety:g}"
                    + (" (oscillatory convergence)" if self.convergence == "oscillatory" else ""))
        if self.method == "gci2":
            return f"two levels: GCI with the formal order {self.order_used:g}, Fs {self.safety:g}"
        return f"not converged: {self.reason}"


def assess(eps21: float, eps32: float | None, r21: float, r32: float | None, formal_order: float,
           min_order: float = MIN_ORDER) -> Estimate:
    """Which band the differences eps21 (fine pair) and eps32 (coarse pair, None with two
    levels) allow (module docstring): three levels -> the observed order, at most
    ``formal_order``, Fs 1.25, unless the convergence is not monotone or oscillatory or the
    order is below ``min_order``; two levels -> the formal order with Fs 3."""
    if eps32 is None:
        if not math.isfinite(eps21):
            return Estimate("none", math.nan, math.nan, math.nan, "undefined", "a level has no value", r21)
        return Estimate("gci2", math.nan, formal_order, SAFETY_TWO, "two levels", r21=r21)
    if not (math.isfinite(eps21) and math.isfinite(eps32)):
        return Estimate("none", math.nan, math.nan, math.nan, "undefined", "a level has no value", r21)
    kind = classify(eps21, eps32)
    if kind == "unchanged":
        return Estimate("richardson", math.inf, formal_order, SAFETY_THREE, kind, r21=r21,
                        notes=["the three levels agree exactly"])
    p = observed_order(eps21, eps32, r21, r32) if eps21 != 0.0 else math.inf
    if kind == "diverging":
        return Estimate("none", p, math.nan, math.nan, kind,
                        f"the differences grow under refinement ({abs(eps32):.3g} then {abs(eps21):.3g})", r21)
    if not p >= min_order:
        return Estimate("none", p, math.nan, math.nan, kind,
                        f"observed order {p:.2f} below {min_order:.2f}: not in the asymptotic range", r21)
    return Estimate("richardson", p, min(p, formal_order), SAFETY_THREE, kind, r21=r21)


@dataclass
class ScalarResult:
    """A scalar of the finest level with its error bar: ``value`` phi1, ``error`` the band's
    half-width (NaN when not converged), ``extrapolated`` the Richardson limit with the order
    used (None when not converged), ``estimate`` how."""
    value: float
    error: float
    extrapolated: float | None
    estimate: Estimate
    values: list = field(default_factory=list)     # coarse to fine


def scalar(values, spacings, formal_order: float, min_order: float = MIN_ORDER) -> ScalarResult:
    """The error bar of the finest of ``values`` (coarse to fine, at ``spacings``, >= 2 levels)
    from its three finest levels (Celik 2008 §2; two levels: Fs 3 and the formal order)."""
    v = [float(x) for x in values]
    h = [float(x) for x in spacings]
    phi1, phi2 = v[-1], v[-2]
    r21 = h[-2] / h[-1]
    if len(v) >= 3:
        est = assess(phi2 - phi1, v[-3] - phi2, r21, h[-3] / h[-2], formal_order, min_order)
    else:
        est = assess(phi2 - phi1, None, r21, None, formal_order, min_order)
    if not est.converged:
        return ScalarResult(phi1, math.nan, None, est, v)
    err = float(error_band(phi1, phi2, r21, est.order_used, est.safety))
    return ScalarResult(phi1, err, float(extrapolate(phi1, phi2, r21, est.order_used)), est, v)


@dataclass
class CurveResult:
    """A curve of the finest level (on ``grid``) with its band: ``band`` the half-width at each
    time (None when not converged), ``extrapolated`` the Richardson curve (None likewise),
    ``diffs`` the RMS differences of successive levels (coarse to fine), ``orders`` the RMS
    orders of each three successive levels, ``estimate`` how (from the three finest),
    ``to_limit`` each level's RMS distance to the extrapolated curve (to the finest when there
    is none: then the finest's own entry is NaN)."""
    grid: np.ndarray
    signals: list
    diffs: list
    orders: list
    estimate: Estimate
    band: np.ndarray | None
    extrapolated: np.ndarray | None
    to_limit: list
    error_rms: float = math.nan    # RMS of the local band Fs |u1 - u2| / (r21^p - 1): the finest
                                   # level's estimated error, one number (NaN when not converged)


def curve(signals: list[np.ndarray], spacings, formal_order: float, min_order: float = MIN_ORDER,
          grid: np.ndarray | None = None) -> CurveResult:
    """The band of the finest of ``signals`` (coarse to fine, on one grid, >= 2 levels): the
    order from the RMS differences of the three finest (module docstring), the band
    Fs |u1 - u2| / (r21^p - 1) at each time, floored by its RMS, and the Richardson curve."""
    h = [float(x) for x in spacings]
    diffs = successive_differences(signals)
    orders = [observed_order(d_f, d_c, h[k + 1] / h[k + 2], h[k] / h[k + 1])
              for k, (d_c, d_f) in enumerate(zip(diffs[:-1], diffs[1:]))]
    r21 = h[-2] / h[-1]
    if len(signals) >= 3:
        est = assess(diffs[-1], diffs[-2], r21, h[-3] / h[-2], formal_order, min_order)
    else:
        est = assess(diffs[-1], None, r21, None, formal_order, min_order)
    u1, u2 = signals[-1], signals[-2]
    band = ext = None
    err = math.nan
    if est.converged:
        local = error_band(u1, u2, r21, est.order_used, est.safety)
        err = rms(local)
        band = np.maximum(local, err)                 # never narrower than the RMS error (docstring)
        ext = extrapolate(u1, u2, r21, est.order_used)
        to_limit = [rms(s - ext) for s in signals]
    else:
        to_limit = [rms(s - u1) for s in signals[:-1]] + [math.nan]
    return CurveResult(grid if grid is not None else np.arange(len(u1)), list(signals), diffs, orders, est,
                       band, ext, to_limit, err)


def extreme(t: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(value, time) of the largest |u| of a sampled signal, refined by the parabola through
    the largest sample and its two neighbours (exact for a parabolic peak; the sample itself
    at the ends).  NaN when the signal has no finite value."""
    t, u = np.asarray(t, float), np.asarray(u, float)
    ok = np.isfinite(u)
    if not ok.any():
        return math.nan, math.nan
    i = int(np.argmax(np.where(ok, np.abs(u), -1.0)))
    if 0 < i < len(u) - 1 and ok[i - 1] and ok[i + 1]:
        (t0, t1, t2), (y0, y1, y2) = t[i - 1:i + 2], u[i - 1:i + 2]
        den = (t0 - t1) * (t0 - t2) * (t1 - t2)
        a = (t2 * (y1 - y0) + t1 * (y0 - y2) + t0 * (y2 - y1)) / den
        b = (t2 * t2 * (y0 - y1) + t1 * t1 * (y2 - y0) + t0 * t0 * (y1 - y2)) / den
        if a != 0.0:
            tv = -b / (2 * a)
            if t0 <= tv <= t2:
                c = y1 - a * t1 * t1 - b * t1
                return float(a * tv * tv + b * tv + c), float(tv)
    return float(u[i]), float(t[i])


def coverage(u1: np.ndarray, band: np.ndarray, reference: np.ndarray) -> tuple[int, int]:
    """(inside, n): at how many of the n times where all three are finite the reference (a
    finer run, an exact solution) lies within the band, |reference - u1| <= band: the honest
    test of an error bar (a 95 % band should hold it at about 95 % of the times)."""
    u1, band, reference = (np.asarray(a, float) for a in (u1, band, reference))
    ok = np.isfinite(u1) & np.isfinite(band) & np.isfinite(reference)
    return int(np.sum(np.abs(reference[ok] - u1[ok]) <= band[ok])), int(ok.sum())


# ---------------------------------------------------------------------------- predictions
def spacing_for(error: float, target: float, h1: float, order: float) -> float:
    """The spacing at which an error that is ``error`` at spacing h1 falls to ``target`` if it
    goes like h^order: h1 (target/error)^(1/order)."""
    return h1 * (target / error) ** (1.0 / order)


def cost_exponent(walls, spacings) -> float:
    """q in wall ~ h^-q from the two finest levels' wall times (NaN when undefined)."""
    w1, w2 = float(walls[-1]), float(walls[-2])
    r = float(spacings[-2]) / float(spacings[-1])
    return math.log(w1 / w2) / math.log(r) if w1 > 0 and w2 > 0 and r > 1 else math.nan
