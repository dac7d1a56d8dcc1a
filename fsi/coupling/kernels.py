"""Numba loops of the Woodbury coupled system (fsi.coupling.woodbury): plumbing, no physics.

The contact rows touch 4 DOFs each; the dense matrices of woodbury.py (C_T, W_T: c × t) are
never formed: every product with them is a loop over the rows' 4 coefficients.  The small
dense matrix of an active set is factorised by LAPACK (dgetrf / dgetrs of scipy's
cython_lapack, called from numba through ctypes pointers).
"""
from __future__ import annotations

import ctypes

import numba
import numpy as np
from numba.extending import get_cython_function_address

_vp = ctypes.c_void_p
DGETRF = ctypes.CFUNCTYPE(None, _vp, _vp, _vp, _vp, _vp, _vp)(
    get_cython_function_address("scipy.linalg.cython_lapack", "dgetrf"))
DGETRS = ctypes.CFUNCTYPE(None, _vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp)(
    get_cython_function_address("scipy.linalg.cython_lapack", "dgetrs"))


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


@numba.njit(cache=True)
def small_system(getrf, cols, cs, ws, mu, G):
    """The small system of an active set.  cols (c, 4): each coefficient's column in the
    wetted set S (−1: not wetted or clamped).  Returns T (the touched columns of S, sorted),
    li (c, 4) their positions in T, cs, ws zeroed where no column, G_TT, the LU factors
    (column-major) and pivots of the c- or t-form capacitance, and whether it is the c-form."""
    c = cols.shape[0]
    s = G.shape[0]
    pos = np.full(s, -1, np.int64)
    for p in range(c):
        for k in range(4):
            j = cols[p, k]
            if j >= 0 and (cs[p, k] != 0.0 or ws[p, k] != 0.0):
                pos[j] = 0
    t = 0
    for j in range(s):
        if pos[j] == 0:
            pos[j] = t
            t += 1
    T = np.empty(t, np.int64)
    for j in range(s):
        if pos[j] >= 0:
            T[pos[j]] = j
    li = np.zeros((c, 4), np.int64)
    csz = np.zeros((c, 4))
    wsz = np.zeros((c, 4))
    for p in range(c):
        for k in range(4):
            j = cols[p, k]
            if j >= 0 and (cs[p, k] != 0.0 or ws[p, k] != 0.0):
                li[p, k] = pos[j]
                csz[p, k] = cs[p, k]
                wsz[p, k] = ws[p, k]
    GTT = np.empty((t, t))
    for a in range(t):
        for b in range(t):
            GTT[a, b] = G[T[a], T[b]]
    cform = c < t
    n = c if cform else t
    lu = np.asfortranarray(capacitance(li, csz, wsz, mu, GTT, cform)) if t else np.zeros((0, 0)).T
    piv = np.zeros(max(n, 1), np.int32)
    if t:
        nn = np.array([n], np.int32)
        info = np.zeros(1, np.int32)
        getrf(nn.ctypes, nn.ctypes, lu.ctypes, nn.ctypes, piv.ctypes, info.ctypes)
        if info[0] < 0:
            raise ValueError("dgetrf: illegal argument")
    return T, li, csz, wsz, GTT, lu, piv, cform


@numba.njit(cache=True)
def woodbury_pass(getrs, yr, S, T, li, csz, wsz, GTT, lu, piv, cform, mu, coef, G, colD):
    """One solve for the active rows (see woodbury.py): returns z (t,), the correction on the
    columns T (δU = y_r + Z_T z), and δU at the step's contact DOFs (colD (C·4,): their
    columns in S, −1 outside; y_r at them is added by the caller)."""
    c = li.shape[0]
    t = T.shape[0]
    q = np.zeros(t)                            # W_T^T coef
    for p in range(c):
        for k in range(4):
            if wsz[p, k] != 0.0:
                q[li[p, k]] += wsz[p, k] * coef[p]
    yT = np.empty(t)                           # y_T = (K^-1 r)_T + G_TT q
    for a in range(t):
        s_ = yr[S[T[a]]]
        for b in range(t):
            s_ += GTT[a, b] * q[b]
        yT[a] = s_
    cy = np.zeros(c)                           # C_T y_T
    for p in range(c):
        for k in range(4):
            if csz[p, k] != 0.0:
                cy[p] += csz[p, k] * yT[li[p, k]]
    n = c if cform else t
    rhs = np.empty(n)
    if cform:
        rhs[:] = cy
    else:
        rhs[:] = 0.0
        for p in range(c):
            for k in range(4):
                if wsz[p, k] != 0.0:
                    rhs[li[p, k]] += wsz[p, k] * mu[p] * cy[p]
    nn = np.array([n], np.int32)
    one = np.array([1], np.int32)
    info = np.zeros(1, np.int32)
    trans = np.array([78], np.uint8)          # 'N'
    getrs(trans.ctypes, nn.ctypes, one.ctypes, lu.ctypes, nn.ctypes, piv.ctypes, rhs.ctypes, nn.ctypes,
          info.ctypes)
    z = q.copy()                               # z = q − x
    if cform:                                  # x = W_T^T rhs
        for p in range(c):
            for k in range(4):
                if wsz[p, k] != 0.0:
                    z[li[p, k]] -= wsz[p, k] * rhs[p]
    else:
        for a in range(t):
            z[a] -= rhs[a]
    g = np.zeros(colD.shape[0])                # (G z) at the contact DOFs, each column once
    done = np.full(G.shape[0], np.nan)
    for i in range(colD.shape[0]):
        j = colD[i]
        if j >= 0:
            if np.isnan(done[j]):
                s_ = 0.0
                for b in range(t):
                    s_ += G[j, T[b]] * z[b]
                done[j] = s_
            g[i] = done[j]
    return z, g


@numba.njit(cache=True)
def add_columns(out, Z, T, z):
    """out += Z[:, T] z  (Z column-major, N × s: reads only the t columns T), four columns
    per sweep of ``out``; each out[i] takes the columns' terms one after another, in the
    order of T (the sum of a column-by-column loop, bit for bit)."""
    N = Z.shape[0]
    t = T.shape[0]
    b = 0
    while b + 4 <= t:
        c0, c1, c2, c3 = Z[:, T[b]], Z[:, T[b + 1]], Z[:, T[b + 2]], Z[:, T[b + 3]]
        z0, z1, z2, z3 = z[b], z[b + 1], z[b + 2], z[b + 3]
        for i in range(N):
            o = out[i] + c0[i] * z0
            o = o + c1[i] * z1
            o = o + c2[i] * z2
            out[i] = o + c3[i] * z3
        b += 4
    for k in range(b, t):
        col = Z[:, T[k]]
        zk = z[k]
        for i in range(N):
            out[i] += col[i] * zk


@numba.njit(cache=True)
def contact_residual(r, dofs, ws, lam, lo):
    """[‖f_c‖², ‖r − f_c‖²] over the owned rows lo : lo + len(r), f_c = Ws^T λ (the contact
    forces at the structure's DOFs)."""
    fc = np.zeros(r.shape[0])
    for p in range(lam.shape[0]):
        if lam[p] != 0.0:
            for k in range(4):
                i = dofs[p, k] - lo
                if 0 <= i < r.shape[0]:
                    fc[i] += ws[p, k] * lam[p]
    out = np.zeros(2)
    for i in range(r.shape[0]):
        out[0] += fc[i] * fc[i]
        d = r[i] - fc[i]
        out[1] += d * d
    return out


@numba.njit(cache=True)
def active_set(getrf, getrs, yr, S, G, col, dofs, cs, n, mu, tgt, uacc, UaccD, active, max_passes, gap_tol,
               factor, have_factor):
    """The active-set passes of one Newton iteration without friction through the Woodbury
    system (newton.ContactNewton._active_set's rule, woodbury.WoodburySystem.solve's algebra):
    release a contact whose λ < 0, engage a released one whose gap falls below its target −
    gap_tol, at most max_passes passes.  col (C, 4): each contact coefficient's column in S
    (−1 outside); ``factor`` the small system (small_system) of the initial active set when
    ``have_factor``.  Updates ``active`` in place; returns (λ (C,), δu_p (C, 2), δU at the
    contact DOFs (C, 4), z and T of the last solve, passes, 1 if the set did not settle,
    the small system of the last pass)."""
    C = dofs.shape[0]
    UC = np.zeros(C)
    r_p = np.empty((C, 2))
    r_l = np.empty(C)
    for p in range(C):
        UC[p] = cs[p, 0] * UaccD[p, 0] + cs[p, 1] * UaccD[p, 1] + cs[p, 2] * UaccD[p, 2] + cs[p, 3] * UaccD[p, 3]
        r_p[p, 0] = -mu[p] * uacc[p, 0]
        r_p[p, 1] = -mu[p] * uacc[p, 1]
        r_l[p] = -tgt[p] + (n[p, 0] * uacc[p, 0] + n[p, 1] * uacc[p, 1]) - UC[p]
    colD = col.ravel().copy()
    dflat = dofs.ravel()
    f = factor
    lam = np.zeros(C)
    dup = np.zeros((C, 2))
    dUd = np.zeros((C, 4))
    z = np.zeros(0)
    T = np.zeros(0, np.int64)
    passes = 0
    unsettled = 0
    for pas in range(max_passes):
        passes += 1
        act = np.flatnonzero(active)
        c = act.shape[0]
        if not (have_factor and pas == 0):
            f = small_system(getrf, col[act], cs[act], cs[act], mu[act], G)
        dv = np.empty(C * 4)
        for i in range(C * 4):
            dv[i] = yr[dflat[i]]
        z = np.zeros(0)
        T = np.zeros(0, np.int64)
        if c > 0 and f[0].shape[0] > 0:
            coef = np.empty(c)
            for a in range(c):
                p = act[a]
                coef[a] = mu[p] * r_l[p] + (n[p, 0] * r_p[p, 0] + n[p, 1] * r_p[p, 1])
            z, g = woodbury_pass(getrs, yr, S, f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7], mu[act], coef, G,
                                 colD)
            T = f[0]
            for i in range(C * 4):
                dv[i] = dv[i] + g[i]
        dUd = dv.reshape((C, 4))
        lam_new = np.zeros(C)
        dup_new = np.empty((C, 2))
        for p in range(C):
            dup_new[p, 0] = -uacc[p, 0]
            dup_new[p, 1] = -uacc[p, 1]
        for a in range(c):
            p = act[a]
            cdu = cs[p, 0] * dUd[p, 0] + cs[p, 1] * dUd[p, 1] + cs[p, 2] * dUd[p, 2] + cs[p, 3] * dUd[p, 3]
            lp = mu[p] * (cdu - r_l[p]) - (n[p, 0] * r_p[p, 0] + n[p, 1] * r_p[p, 1])
            lam_new[p] = lp
            dup_new[p, 0] = (r_p[p, 0] + lp * n[p, 0]) / mu[p]
            dup_new[p, 1] = (r_p[p, 1] + lp * n[p, 1]) / mu[p]
        change = False
        nxt = active.copy()
        for p in range(C):
            if active[p]:
                lam[p] = lam_new[p]
                if lam_new[p] < 0.0:
                    nxt[p] = False
                    change = True
            else:
                lam[p] = 0.0
                x0 = uacc[p, 0] + dup_new[p, 0]
                x1 = uacc[p, 1] + dup_new[p, 1]
                gap = (n[p, 0] * x0 + n[p, 1] * x1) - (
                    cs[p, 0] * (UaccD[p, 0] + dUd[p, 0]) + cs[p, 1] * (UaccD[p, 1] + dUd[p, 1])
                    + cs[p, 2] * (UaccD[p, 2] + dUd[p, 2]) + cs[p, 3] * (UaccD[p, 3] + dUd[p, 3]))
                if gap < tgt[p] - gap_tol:
                    nxt[p] = True
                    change = True
        dup = dup_new
        if not change:
            break
        if pas == max_passes - 1:
            unsettled = 1
            break
        active[:] = nxt
    return lam, dup, dUd, z, T, passes, unsettled, f
