"""fsi/convergence.py: the observed order, Richardson extrapolation and the GCI against a
synthetic family u_h = u* + C h^p (recovered to round-off) and against the published worked
example of Celik et al. (2008), Table 1 (validation/celik2008_gci/table1.csv)."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from conftest import REFERENCE
from fsi import convergence as conv

TABLE = REFERENCE / "celik2008_gci" / "table1.csv"


def _rows():
    with open(TABLE) as fh:
        return list(csv.DictReader(fh))


def _unit(text: str) -> float:
    """One unit of the last printed digit of ``text`` ("1.53" -> 0.01)."""
    return 10.0 ** -(len(text.split(".")[1]) if "." in text else 0)


@pytest.mark.parametrize("row", _rows(), ids=lambda r: f"column{r['column']}")
def test_celik_2008_table1(row):
    """Celik et al. 2008, Table 1: from the three values and the cell counts (2-D: h ~ N^-1/2,
    Eq. 2) the observed order, phi_ext21, e_a21, e_ext21 and GCI_fine21 as published, each
    within one unit of its last printed digit (column 2 prints e_ext21 = 0.9 % where the
    procedure gives 0.85 %: the table's own rounding, so half a unit would not do)."""
    n = [float(row[k]) for k in ("N1", "N2", "N3")]
    f1, f2, f3 = (float(row[k]) for k in ("phi1", "phi2", "phi3"))
    r21, r32 = math.sqrt(n[0] / n[1]), math.sqrt(n[1] / n[2])
    p = conv.observed_order(f2 - f1, f3 - f2, r21, r32)
    ext = conv.extrapolate(f1, f2, r21, p)
    got = {"p": p, "phi_ext21": ext,
           "e_a21_percent": 100 * conv.approximate_relative_error(f1, f2),
           "e_ext21_percent": 100 * conv.extrapolated_relative_error(f1, ext),
           "gci_fine21_percent": 100 * conv.gci_fine(f1, f2, r21, p, conv.SAFETY_THREE)}
    print(row["column"], {k: round(v, 5) for k, v in got.items()})
    for k, v in got.items():
        assert abs(v - float(row[k])) <= _unit(row[k]) * (1 + 1e-9), (k, v, row[k])
    # the same through the estimate the refinement tool uses (no cap: formal order inf)
    h = [1 / math.sqrt(x) for x in n[::-1]]                 # coarse to fine
    res = conv.scalar([f3, f2, f1], h, formal_order=math.inf)
    assert res.estimate.method == "richardson" and res.estimate.safety == 1.25
    assert res.estimate.convergence == ("oscillatory" if row["column"] == "3" else "monotone")
    assert res.error == pytest.approx(got["gci_fine21_percent"] / 100 * abs(f1), rel=1e-12)
    assert res.extrapolated == pytest.approx(ext, rel=1e-14)


@pytest.mark.parametrize("h", [(0.04, 0.02, 0.01), (0.05, 0.031, 0.017), (0.008, 0.004, 0.002, 0.001)])
@pytest.mark.parametrize("p", [0.9, 1.7, 2.0])
def test_synthetic_scalar_family_recovers_order_and_limit(h, p):
    """u_h = u* + C h^p: the observed order and the Richardson limit from the three finest
    levels are p and u* to round-off (1e-9 relative in p: the fixed point converges to 1e-13;
    1e-12 in u*)."""
    u_star, C = 0.37, -2.1
    vals = [u_star + C * x ** p for x in h]
    res = conv.scalar(vals, h, formal_order=math.inf)
    assert res.estimate.order == pytest.approx(p, rel=1e-9)
    assert res.extrapolated == pytest.approx(u_star, rel=1e-12)
    # the band holds the limit: |u1 - u*| = |u1 - u2| / (r^p - 1) < Fs times that
    assert abs(res.value - u_star) < res.error


@pytest.mark.parametrize("ratio", [2.0, 1.5])
def test_synthetic_curve_family_recovers_order_and_limit(ratio):
    """u_h(t) = u*(t) + C(t) h^p with C(t) changing sign along the curve: the RMS order is p
    and the Richardson curve is u*(t) to round-off; the band holds u*(t) at every time."""
    t = np.linspace(0.0, 1.0, 201)
    u_star = np.sin(4 * t)
    C = 0.3 + np.cos(7 * t)
    p = 1.3
    h = [0.004 / ratio ** k for k in range(3)]
    sig = [u_star + C * x ** p for x in h]
    res = conv.curve(sig, h, formal_order=math.inf, grid=t)
    assert res.estimate.method == "richardson"
    assert res.estimate.order == pytest.approx(p, rel=1e-9)
    assert np.max(np.abs(res.extrapolated - u_star)) < 1e-12
    assert np.all(np.abs(sig[-1] - u_star) <= res.band + 1e-15)
    for d, x in zip(res.to_limit, h):                  # each level's distance to the limit: RMS(C) h^p
        assert d == pytest.approx(conv.rms(C) * x ** p, rel=1e-9)


def test_curve_band_does_not_pinch_where_the_curves_cross():
    """Two finest curves that cross (u2 - u1 = 0.01 sin(9 t) changes sign): the local band
    Fs |u1 - u2| / (r^p - 1) vanishes at the crossings, where the error does not; the band is
    floored by its RMS, the estimated RMS error, and is the local band elsewhere.  Planted bug
    (the floor removed): the band's minimum is 0 and the first assertion fails."""
    t = np.linspace(0.0, 1.0, 401)
    u1 = np.sin(4 * t)
    u2 = u1 + 0.01 * np.sin(9 * t)
    u3 = u1 + 0.03 * np.sin(9 * t + 0.2)
    h = [0.004, 0.002, 0.001]
    res = conv.curve([u3, u2, u1], h, formal_order=1.0, grid=t)
    local = res.estimate.safety * np.abs(u1 - u2) / (2.0 ** res.estimate.order_used - 1.0)
    assert res.error_rms == pytest.approx(conv.rms(local), rel=1e-12)
    assert res.band.min() == pytest.approx(res.error_rms, rel=1e-12)
    wide = local > res.error_rms
    assert wide.any() and np.array_equal(res.band[wide], local[wide])


def test_verdicts():
    """Differences that grow, an order below MIN_ORDER: no error bar and a reason; two levels:
    Fs 3 with the formal order; an order above the formal one is used only up to it."""
    h = [0.004, 0.002, 0.001]
    grow = conv.scalar([1.0, 1.1, 1.3], h, formal_order=1.0)
    assert not grow.estimate.converged and math.isnan(grow.error) and "grow" in grow.estimate.reason
    slow = conv.scalar([1.0 + x ** 0.3 for x in h], h, formal_order=1.0)
    assert slow.estimate.order == pytest.approx(0.3, rel=1e-9)
    assert not slow.estimate.converged and "asymptotic" in slow.estimate.reason
    two = conv.scalar([1.0 + 2 * x for x in h[1:]], h[1:], formal_order=1.0)
    assert two.estimate.method == "gci2" and two.estimate.safety == 3.0
    assert two.error == pytest.approx(3.0 * 2 * (0.002 - 0.001) / (2 - 1), rel=1e-12)
    fast = conv.scalar([1.0 + x ** 3 for x in h], h, formal_order=2.0)
    assert fast.estimate.order == pytest.approx(3.0) and fast.estimate.order_used == 2.0
    assert fast.error == pytest.approx(1.25 * (0.002 ** 3 - 0.001 ** 3) / 3, rel=1e-12)


def test_extreme_refines_a_parabolic_peak():
    """The parabola through the largest sample and its neighbours: a parabolic peak between
    samples is found exactly (value and time)."""
    t = np.linspace(0, 1, 11)
    u = -3.0 * (t - 0.437) ** 2 + 0.8
    v, tv = conv.extreme(t, u)
    assert v == pytest.approx(0.8, abs=1e-13) and tv == pytest.approx(0.437, abs=1e-13)
    v, tv = conv.extreme(t, -u)                          # the largest |u|, with its sign
    assert v == pytest.approx(-0.8, abs=1e-13)
