"""Compile fsi's numba kernels into their on-disk cache once, after an install or a change of
the sources, so that the first run and the first test session do not pay numba's
compilation (several minutes on 2 cores: the pair loop alone compiles for ~1 min per variant).

    /usr/bin/python3 -m fsi.warmup [--force]

Runs a few steps of the cases that call each family of kernels, one after another, into a
temporary folder: the Antoci gate coupled at 4 mm (the default fluid: verlet, hydrostatic
images, density diffusion, laminar viscosity; the contact, the active set and the Woodbury
kernels; the structure's cell kernels), the dam break with the paper's fluid (leap-frog,
mirror images, neither diffusion nor laminar viscosity) and with the default fluid on the
leap-frog, the lifting gate (moving walls, their power), the rolling tank (a rolling tank, a
clamp that moves with it), a structure alone in dynamics and in statics.  A stamp of the
sources (each file's size and modification time, as numba's cache index keys them) in
``fsi/__pycache__`` makes a second call with nothing changed return at once.
``scripts/install.sh`` calls it.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fsi.plumbing import REPO as _TREE, child_env

FSI = Path(__file__).resolve().parent
REPO = Path(_TREE)
STAMP = FSI / "__pycache__" / "warmup.stamp"

# (case, end time, overrides): a few steps each, output at the end only
RUNS = [
    ("antoci_gate", 0.0004, ["fluid.spacing=0.004", "structure.geometry.cells=[2, 15]", "run.dt=4e-5"]),
    ("dam_break", 0.0005, ["fluid.scheme=\"paper\""]),
    ("dam_break", 0.0005, ["fluid.integrator=\"leapfrog\""]),
    # the pair loop is compiled per combination of the terms that are off (None): diffusion
    # without laminar viscosity, laminar viscosity without diffusion, the verlet's density
    # pass without diffusion
    ("dam_break", 0.0005, ["fluid.laminar_viscosity=0.0"]),
    ("dam_break", 0.0005, ["fluid.density_diffusion.delta=0.0"]),
    ("dam_break", 0.0005, ["fluid.density_diffusion.delta=0.0", "fluid.laminar_viscosity=0.0"]),
    ("lifting_gate", 0.0004, []),
    ("rolling_tank_baffle", 0.0004, []),
    ("cantilever_vibration", 0.00222, []),
    ("cantilever_static", None, []),          # statics: the case's own load steps
]


def sources_stamp() -> str:
    """A digest of every source file's path, size and modification time under fsi/."""
    h = hashlib.sha256()
    for p in sorted(FSI.rglob("*.py")):
        st = p.stat()
        h.update(f"{p.relative_to(FSI)}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fsi.warmup")
    ap.add_argument("--force", action="store_true", help="run even when the stamp says nothing changed")
    a = ap.parse_args(argv)
    stamp = sources_stamp()
    if not a.force and STAMP.is_file() and STAMP.read_text().strip() == stamp:
        return 0
    env = child_env()
    t0 = time.perf_counter()
    failed = []
    with tempfile.TemporaryDirectory(prefix="fsi_warmup_") as tmp:
        for k, (case, end, overrides) in enumerate(RUNS):
            sets = overrides + ([f"run.end_time={end}", f"run.output_every={end}"] if end else [])
            cmd = [sys.executable, "-m", "fsi.run", str(REPO / "cases" / f"{case}.toml"), "--out",
                   os.path.join(tmp, f"run{k}")]
            for s in sets:
                cmd += ["--set", s]
            r = subprocess.run(cmd, env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True)
            if r.returncode != 0:
                failed.append(f"{case} {' '.join(sets)}: exit {r.returncode}: {r.stderr.strip()[-300:]}")
    took = time.perf_counter() - t0
    if failed:
        print("fsi.warmup: some runs failed (the kernels they call compile at first use):\n  "
              + "\n  ".join(failed), file=sys.stderr)
        return 1
    STAMP.parent.mkdir(exist_ok=True)
    STAMP.write_text(stamp + "\n")
    print(f"fsi.warmup: numba kernels compiled and cached in {took:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
