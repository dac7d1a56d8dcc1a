"""Numba loops of the Woodbury coupled system (fsi.coupling.system): plumbing, no physics.

The small dense matrix of an active set is a product of contact rows that touch 4 DOFs each
(C_T, W_T: c × t with 4 non-zeros per row) with the dense surface compliance G_TT (t × t).
As dense BLAS products that is c·t² + c²·t multiply-adds (1.9 M at 96 contacts); row by row
it is 4·c·t + 4·c² (75 k).
"""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def capacitance(li, cs, ws, mu, GTT, cform):
    """c-form  D^-1 + C_T G_TT W_T^T  (c × c), or t-form  I + W_T^T D C_T G_TT  (t × t).

    li (c, 4): column in T of each contact coefficient; cs, ws (c, 4) the constraint and force
    coefficients (0 where a DOF is clamped or outside the wetted set); mu (c,) = 2 m / dt^2."""
    c = li.shape[0]
    t = GTT.shape[0]
    A = np.zeros((c, t))                      # C_T G_TT, row by row
    for p in range(c):
        for k in range(4):
            a = cs[p, k]
            if a != 0.0:
                row = GTT[li[p, k]]
                for j in range(t):
                    A[p, j] += a * row[j]
    if cform:
        cap = np.zeros((c, c))
        for p in range(c):
            for q in range(c):
                s = 0.0
                for l in range(4):
                    s += A[p, li[q, l]] * ws[q, l]
                cap[p, q] = s
            cap[p, p] += 1.0 / mu[p]
    else:
        cap = np.zeros((t, t))
        for p in range(c):
            for k in range(4):
                w = mu[p] * ws[p, k]
                if w != 0.0:
                    r = li[p, k]
                    for j in range(t):
                        cap[r, j] += w * A[p, j]
        for j in range(t):
            cap[j, j] += 1.0
    return cap
