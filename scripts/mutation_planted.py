#!/usr/bin/env python3
"""Hand-planted mutations of the numba SPH modules (and a few of the structure and coupling),
where a mutation tool's hundreds of mutants each cost a numba recompilation (~1 min).

    python3 scripts/mutation_planted.py [--only ID[,ID...]] [--out DIR]

Each mutation replaces one exact snippet of a physics function by a plausible bug (a factor,
a sign, a branch, a dropped term).  It is applied to a copy of the committed tree (``git
archive HEAD`` under DIR/planted/src, DIR = --out, $MUT_OUT or /work/runs/tests/mut), the
module's fast test subset runs (``pytest -x``), the file is restored.  A mutation whose
snippet is no longer in the file (the code changed) is reported as "stale": update its entry.
Results: DIR/planted/report.txt (killed / survived / stale per module).  Run it under
``nice -n 15`` on a shared machine; about 1-2 minutes per mutation (recompilation).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PYTEST = ["/usr/bin/python3", "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-m", "not slow and not mpi",
          "-W", "ignore"]
SPH = ["tests/integration/test_sph.py"]
K_SPH = ("kernel or neighbours or initial or hydrostatic_tank or corner or safeguard or taylor or resume or time_step"
         " or sound_speed or continuity or xsph")

# (id, file, snippet, replacement, test files, -k expression)
MUTATIONS = [
    ("K1", "fsi/sph/kernel.py", "return 15.0 / (7.0 * math.pi * h * h)",
     "return 15.0 / (7.1 * math.pi * h * h)", SPH, K_SPH),
    ("K2", "fsi/sph/kernel.py", "w_near = 2.0 / 3.0 - q * q + 0.5 * q * q * q",
     "w_near = 2.0 / 3.0 - q * q + 0.55 * q * q * q", SPH, K_SPH),
    ("K3", "fsi/sph/kernel.py", "w_far = t * t * t / 6.0", "w_far = t * t * t / 6.5", SPH, K_SPH),
    ("K4", "fsi/sph/kernel.py", "    f_near = -2.0 + 1.5 * q\n    f_far = -0.5 * t * t * inv_qm",
     "    f_near = -2.0 + 1.4 * q\n    f_far = -0.5 * t * t * inv_qm", SPH, K_SPH),
    ("K5", "fsi/sph/kernel.py", "f_far = -0.5 * t * t * inv_qm", "f_far = -0.45 * t * t * inv_qm", SPH, K_SPH),
    ("K6", "fsi/sph/kernel.py", "return ad * w if q < 2.0 else 0.0", "return ad * w if q < 1.9 else 0.0", SPH, K_SPH),
    ("E1", "fsi/sph/equations.py", "return r2 * r2 * r2 * r\n", "return r2 * r2 * r2\n", SPH, K_SPH),
    ("E2", "fsi/sph/equations.py", "return b * (powg(rho / rho0, gamma) - 1.0)",
     "return b * (powg(rho / rho0, gamma) - 1.001)", SPH, K_SPH),
    ("E3", "fsi/sph/equations.py", "return rho0 * (1.0 + p / b) ** (1.0 / gamma)\n",
     "return rho0 * (1.0 + p / b) ** (1.1 / gamma)\n", SPH, K_SPH),
    ("E4", "fsi/sph/equations.py", "return c0 * powg(rho / rho0, 0.5 * (gamma - 1.0))",
     "return c0 * powg(rho / rho0, 0.5 * (gamma + 1.0))", SPH, K_SPH),
    ("E5", "fsi/sph/equations.py", "    mu = h * vr * inv_r2eta2\n    pi = (-alpha * cbar * mu + beta * mu * mu) * rhobar_inv\n"
     "    return pi if vr < 0.0 else 0.0", "    mu = h * vr * inv_r2eta2\n    pi = (-alpha * cbar * mu + beta * mu * mu)"
     " * rhobar_inv\n    return pi if vr > 0.0 else 0.0", SPH, K_SPH),
    ("E6", "fsi/sph/equations.py", "    mu = h * vr * inv_r2eta2\n    pi = (-alpha * cbar * mu",
     "    mu = h * vr * inv_r2eta2\n    pi = (alpha * cbar * mu", SPH, K_SPH),
    ("E7", "fsi/sph/equations.py", "return -m * (pr_i + pr_j + pi_ij) * f", "return -m * (pr_i - pr_j + pi_ij) * f",
     SPH, K_SPH),
    ("E8", "fsi/sph/equations.py", "return m * vr * f\n", "return 0.9 * m * vr * f\n", SPH, K_SPH),
    ("E9", "fsi/sph/equations.py", "return m * rhobar_inv * w\n", "return -m * rhobar_inv * w\n", SPH, K_SPH),
    ("W1", "fsi/sph/walls.py", "vx - 2.0 * vn * nx, vy - 2.0 * vn * ny", "vx - vn * nx, vy - vn * ny", SPH, K_SPH),
    ("W2", "fsi/sph/walls.py", "return x - 2.0 * d * nx, y - 2.0 * d * ny",
     "return x - 1.9 * d * nx, y - 1.9 * d * ny", SPH, K_SPH),
    ("W3", "fsi/sph/walls.py", "if abs(d) < R and t >= 0.0", "if abs(d) < 0.5 * R and t >= 0.0", SPH, K_SPH),
    ("W4", "fsi/sph/walls.py", "        if vn * side < 0.0:\n            vx -= 2.0 * vn * nx; vy -= 2.0 * vn * ny\n",
     "", SPH, K_SPH),
    ("W5", "fsi/sph/walls.py", "if side * dn < dmin:", "if side * dn < -dmin:", SPH, K_SPH),
    ("W6", "fsi/sph/walls.py", "            if adj[hits[p], hits[q]]:", "            if False and adj[hits[p], hits[q]]:",
     SPH, K_SPH),
    ("I1", "fsi/sph/integrate.py", "vh[i, 0] = v[i, 0] + hdt * a[i, 0]", "vh[i, 0] = v[i, 0] + dt * a[i, 0]", SPH, K_SPH),
    ("I2", "fsi/sph/integrate.py", "x[i, 0] += dt * (vh[i, 0] + eps * xs[i, 0])",
     "x[i, 0] += dt * (vh[i, 0] - eps * xs[i, 0])", SPH, K_SPH),
    ("I3", "fsi/sph/integrate.py", "rho[i] = rhoh[i] + hdt * d_r", "rho[i] = rhoh[i] + dt * d_r", SPH, K_SPH),
    ("I4", "fsi/sph/integrate.py", 'parts["viscous"] = h / (alpha * c0)', 'parts["viscous"] = 2.0 * h / (alpha * c0)',
     SPH, K_SPH),
    ("I5", "fsi/sph/integrate.py", "0.25 * math.sqrt(h / amax)", "0.5 * math.sqrt(h / amax)", SPH, K_SPH),
    ("I6", "fsi/sph/integrate.py", '{"acoustic": cfl * h / (c0 + vmax)}', '{"acoustic": cfl * h / c0}', SPH, K_SPH),
    ("I7", "fsi/sph/integrate.py", "a[i, 1] = a_y + gy", "a[i, 1] = a_y + 0.99 * gy", SPH, K_SPH),
    ("C1", "fsi/coupling/contact.py", "sgn = 1.0 if (vopen[v] or vx * dx + vy * dy >= 0.0) else -1.0",
     "sgn = 1.0 if (vx * dx + vy * dy >= 0.0) else -1.0", ["tests/integration/test_coupling.py"], "signed or open_end"),
    ("C2", "fsi/coupling/contact.py", "if phi >= depth:", "if phi > depth + 1e-4:", ["tests/integration/test_coupling.py"],
     "signed or open_end or deep or momentum"),
    ("S1", "fsi/sph/queries.py", "dpdrho = self.c0 ** 2 * (self.rho[idx] / self.rho0) ** (self.gamma - 1.0)",
     "dpdrho = 0.9 * self.c0 ** 2 * (self.rho[idx] / self.rho0) ** (self.gamma - 1.0)", SPH, "taylor"),
    ("M1", "fsi/structure/solver.py", "b0 = self.rayleigh[0]", "b0 = 0.9 * self.rayleigh[0]",
     ["tests/integration/test_structure.py"], "rayleigh"),
]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=os.environ.get("MUT_OUT", "/work/runs/tests/mut"))
    p.add_argument("--only", help="comma-separated ids")
    a = p.parse_args()
    base = Path(a.out) / "planted"
    src = base / "src"
    shutil.rmtree(src, ignore_errors=True)
    src.mkdir(parents=True)
    tar = subprocess.run(["git", "-C", str(REPO), "archive", "HEAD"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=tar, check=True)
    env = dict(os.environ, PYTHONPATH=str(src), OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    only = set(a.only.split(",")) if a.only else None
    lines, count = [], {}
    for mid, rel, old, new, files, k in MUTATIONS:
        if only and mid not in only:
            continue
        path = src / rel
        text = path.read_text()
        if text.count(old) != 1:
            kind, secs, failed = "stale", 0.0, f"snippet found {text.count(old)} times"
        else:
            path.write_text(text.replace(old, new))
            t0 = time.time()
            r = subprocess.run([*PYTEST, *files, "-k", k], cwd=src, env=env, capture_output=True, text=True)
            secs = time.time() - t0
            path.write_text(text)
            kind = "killed" if r.returncode != 0 else "survived"
            failed = next((ln for ln in r.stdout.splitlines() if ln.startswith("FAILED")), r.stdout.strip()[-120:])
        count.setdefault(rel, {}).setdefault(kind, 0)
        count[rel][kind] += 1
        line = f"{mid:4s} {kind:8s} {secs:6.0f} s  {rel}: {(new.strip().splitlines() or ['(deleted)'])[-1][:60]!r}  <- {failed}"
        print(line, flush=True)
        lines.append(line)
    head = [f"{rel}: " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())) for rel, c in count.items()]
    (base / "report.txt").write_text("\n".join(head + [""] + lines) + "\n")
    print("\n".join(head))
    return 0


if __name__ == "__main__":
    sys.exit(main())
