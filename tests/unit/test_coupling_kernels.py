"""fsi.coupling.kernels against the dense products and loops they replace."""
import numpy as np
import pytest

from fsi.coupling.kernels import add_columns, capacitance


@pytest.mark.parametrize("c, t", [(5, 12), (12, 5)])
def test_capacitance_matches_dense_products(c, t):
    rng = np.random.default_rng(3)
    li = rng.integers(0, t, size=(c, 4))
    cs = rng.normal(size=(c, 4))
    ws = rng.normal(size=(c, 4))
    cs[0, 1] = ws[0, 1] = 0.0                       # a clamped / unwetted coefficient
    mu = rng.uniform(1.0, 2.0, size=c)
    A = rng.normal(size=(t, t))
    G = A @ A.T + t * np.eye(t)
    Cm = np.zeros((c, t))
    Wm = np.zeros((c, t))
    for p in range(c):
        for k in range(4):
            Cm[p, li[p, k]] += cs[p, k]
            Wm[p, li[p, k]] += ws[p, k]
    want_c = Cm @ G @ Wm.T + np.diag(1.0 / mu)
    want_t = np.eye(t) + (Wm.T * mu) @ (Cm @ G)
    assert np.allclose(capacitance(li, cs, ws, mu, G, True), want_c, rtol=1e-12, atol=1e-12)
    assert np.allclose(capacitance(li, cs, ws, mu, G, False), want_t, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("t", range(10))
def test_add_columns_is_the_column_by_column_sum_bit_for_bit(t):
    """out += Z[:, T] z, four columns per sweep, equals the plain loop over the columns of T
    in order, bit for bit (the runs' reproducibility does not depend on it), for every
    remainder of t modulo 4."""
    rng = np.random.default_rng(t)
    Z = np.asfortranarray(rng.normal(size=(37, 12)))
    T = np.sort(rng.choice(12, size=t, replace=False)).astype(np.int64)
    z = rng.normal(size=t)
    out0 = rng.normal(size=37)
    want = out0.copy()
    for b in range(t):
        for i in range(37):
            want[i] += Z[i, T[b]] * z[b]
    got = out0.copy()
    add_columns(got, Z, T, z)
    assert np.array_equal(got, want)
