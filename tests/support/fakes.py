"""Stand-ins for the structure and the fluid: the protocols fsi.interfaces.Structure and
Fluid, nothing more (no tests here; imported as ``support.fakes`` by the coupling tests and
the MPI script beside it).

FakeStructure: N DOFs with a lumped mass M, a linear stiffness K0 (any SPD/PSD sparse
matrix, e.g. springs), an optional cubic ground spring k3·u³ on every DOF (nonlinearity for
Newton), a constant external force, and a polygonal surface whose points follow given DOFs
(a rigid body: every point on the same two DOFs).  Integrators: implicit Euler (the
momentum change of a free body is exactly Δt × the end-of-step force, so the coupled
momentum is conserved step by step) or Newmark average acceleration.
K_eff and r are PETSc objects created once and refilled; the matrix is dense-pattern
(small N), distributed over the ranks of ``comm``.

FakeFluid: free particles (no pressure forces), x += v dt after v += g dt; fields p, rho
linear in x (exact gradients), neighbours_near by brute force.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from petsc4py import PETSc

from fsi.interfaces import Surface  # noqa: F401  (the one Surface type; tests import it from here too)

# the stand-in scenes' particle spacing [m], particle mass (water, 1000 kg/m^3 x DX^2) [kg/m]
# and time step [s]
DX = 1e-3
M_P = 1000.0 * DX * DX
DT = 2e-5


class FakeStructure:
    def __init__(self, comm, M, K0, points_ref, segments, point_dofs, f_ext=None, k3=0.0,
                 integrator="euler"):
        self.comm = comm
        self.N = len(M)
        self.M = np.asarray(M, float)
        self.K0 = np.asarray(K0, float)
        self.k3 = k3
        self.f_ext = np.zeros(self.N) if f_ext is None else np.asarray(f_ext, float)
        self.X = np.asarray(points_ref, float)
        self.seg = np.asarray(segments, np.int64)
        self.pdofs = np.asarray(point_dofs, np.int64)
        self.integrator = integrator
        self.u = np.zeros(self.N)
        self.v = np.zeros(self.N)
        self.a = np.zeros(self.N)
        self.ndofs = self.N
        pc = PETSc.COMM_WORLD if comm.Get_size() > 1 else PETSc.COMM_SELF
        self.K = PETSc.Mat().createAIJ((self.N, self.N), nnz=self.N, comm=pc)
        self.K.setUp()
        self.lo, self.hi = self.K.getOwnershipRange()
        self.r = self.K.createVecLeft()
        self.scatter, self.full = PETSc.Scatter.toAll(self.r)
        self.n_assemble = 0

    # integrator pieces
    def _acc(self, u):
        dt = self.dt
        if self.integrator == "euler":
            return (u - self.un - dt * self.vn) / dt ** 2, 1.0 / dt ** 2
        return 4.0 / dt ** 2 * (u - self.un - dt * self.vn) - self.an, 4.0 / dt ** 2

    def residual(self, u):
        a, _ = self._acc(u)
        return self.M * a + self.K0 @ u + self.k3 * u ** 3 - self.f_ext

    def begin_step(self, dt, t_new):
        self.dt = dt
        self.un, self.vn, self.an = self.u.copy(), self.v.copy(), self.a.copy()
        if self.integrator == "euler":
            self.u = self.un + dt * self.vn
        else:
            self.u = self.un + dt * self.vn + 0.25 * dt ** 2 * self.an

    def assemble(self, matrix=True):
        """(K, r); K is refilled on every call (the stand-in has no cheaper residual-only path)."""
        self.n_assemble += 1
        _, c = self._acc(self.u)
        Kt = self.K0 + np.diag(c * self.M + 3 * self.k3 * self.u ** 2)
        rows = np.arange(self.lo, self.hi, dtype=PETSc.IntType)
        self.K.zeroEntries()
        self.K.setValues(rows, np.arange(self.N, dtype=PETSc.IntType), Kt[self.lo:self.hi])
        self.K.assemble()
        self.r.setArray(-self.residual(self.u)[self.lo:self.hi])
        return self.K, self.r

    def apply_increment(self, dU):
        self.scatter.scatter(dU, self.full, addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        self.u = self.u + self.full.getArray(readonly=True)

    def end_step(self):
        dt = self.dt
        a, _ = self._acc(self.u)
        if self.integrator == "euler":
            self.v = (self.u - self.un) / dt
        else:
            self.v = self.vn + 0.5 * dt * (self.an + a)
        self.a = a

    def surface(self):
        pts = self.X + self.u[self.pdofs]
        return Surface(self.X.copy(), pts, self.seg.copy(), self.pdofs.copy())

    def momentum(self):
        """(Px, Py) for a structure whose DOFs alternate x, y."""
        return np.array([(self.M * self.v)[0::2].sum(), (self.M * self.v)[1::2].sum()])


class FakeFluid:
    def __init__(self, comm, x, v, m, rho0=1000.0, gravity=(0.0, 0.0), grad_p=(0.0, 0.0),
                 grad_rho=(0.0, 0.0)):
        self.comm = comm
        self.x = np.array(x, float).reshape(-1, 2)
        self.v = np.array(v, float).reshape(-1, 2)
        self.a = np.zeros_like(self.x)
        self.m = np.full(len(self.x), float(m))
        self.gp, self.gr = np.asarray(grad_p, float), np.asarray(grad_rho, float)
        self.rho0 = rho0
        self.p = 1000.0 + self.x @ self.gp
        self.rho = rho0 + self.x @ self.gr
        self.gravity = gravity
        self.n_global = comm.allreduce(len(self.x))
        self.queried = 0

    def step(self, dt):
        """Free flight; p and ρ are the exact linear fields at the new positions."""
        self.v += np.asarray(self.gravity) * dt
        self.x += self.v * dt
        self.p = 1000.0 + self.x @ self.gp
        self.rho = self.rho0 + self.x @ self.gr

    def neighbours_near(self, points, radius):
        if len(self.x) == 0:
            return np.zeros(0, np.int64)
        d2 = ((self.x[:, None, :] - np.asarray(points)[None, :, :]) ** 2).sum(-1)
        out = np.flatnonzero((d2 <= radius ** 2).any(axis=1))
        self.queried = len(out)
        return out

    def gradient(self, idx, field):
        g = self.gp if field == "p" else self.gr
        return np.tile(g, (len(idx), 1))

    def taylor_gradients(self, idx):
        return self.gradient(idx, "rho"), self.gradient(idx, "p")

    def momentum(self):
        return self.comm.allreduce((self.m[:, None] * self.v).sum(axis=0))


def rectangle(x0, x1, y0, y1, nx):
    """Boundary points of a rectangle, counter-clockwise (outward normal (dy, -dx)/l),
    nx segments on the top and bottom faces, one on each side."""
    bot = [(x0 + (x1 - x0) * i / nx, y0) for i in range(nx + 1)]
    top = [(x1 - (x1 - x0) * i / nx, y1) for i in range(nx + 1)]
    pts = np.array(bot + top)
    n = len(pts)
    seg = np.array([(i, (i + 1) % n) for i in range(n)])
    return pts, seg


@dataclass
class Cfg:
    layer_depth: float | None = 1e-3
    friction: float = 0.0
    max_active_set_iter: int = 20
    taylor_correction: bool = True


def rigid_plate(comm, mass=1.0, k=0.0, integrator="euler", nx=20, L=0.1, thick=0.01):
    """A rigid rectangular plate [0, L] × [−thick, 0]: 2 DOFs, every point on them; an
    optional spring k to the ground."""
    pts, seg = rectangle(0.0, L, -thick, 0.0, nx)
    dofs = np.tile([0, 1], (len(pts), 1))
    K0 = np.diag([k, k])
    return FakeStructure(comm, [mass, mass], K0, pts, seg, dofs, integrator=integrator)


def particle_block(x0, x1, y0, y1, dx):
    xs = np.arange(x0 + dx / 2, x1, dx)
    ys = np.arange(y0 + dx / 2, y1, dx)
    X, Y = np.meshgrid(xs, ys)
    return np.column_stack((X.ravel(), Y.ravel()))


def membrane(comm, k3=0.0, n=24, L=0.1, kt=2e3):
    """A string of n + 1 nodes along y = 0 (ends held by stiff ground springs), tension springs
    kt between neighbours, a weak ground spring and an optional cubic one k3 u³; its wetted
    surface is a thin closed polygon (top and a bottom 1 mm below) on the node DOFs."""
    nn = n + 1
    X = np.column_stack((np.linspace(0, L, nn), np.zeros(nn)))
    N = 2 * nn
    K0 = np.zeros((N, N))
    for i in range(n):
        for c in (0, 1):
            a, b = 2 * i + c, 2 * (i + 1) + c
            K0[a, a] += kt; K0[b, b] += kt; K0[a, b] -= kt; K0[b, a] -= kt
    for c in (0, 1):
        K0[c, c] += 1e6
        K0[N - 2 + c, N - 2 + c] += 1e6
    K0 += 50.0 * np.eye(N)
    pts = np.vstack((X + [0, -1e-3], X[::-1]))
    order = np.concatenate((np.arange(nn), np.arange(nn)[::-1]))
    dofs = np.column_stack((2 * order, 2 * order + 1))
    m = len(pts)
    seg = np.array([(i, (i + 1) % m) for i in range(m)])
    return FakeStructure(comm, np.full(N, 2e-2), K0, pts, seg, dofs, k3=k3, integrator="newmark")
