#!/usr/bin/env bash
# Installs what fsi needs from Debian 12's packages (idempotent; quick when all is there).
# Run as root (or with sudo available).  Everything runs with Debian's /usr/bin/python3.
set -euo pipefail
# meshio writes the particle frames and, with h5py, reads the structure's XDMF/HDF5 frames;
# tomli-w writes the case as run (case.toml); pytest and vulture (the dead-code check) are
# what .ci/run uses
PKGS="python3-dolfinx python3-petsc4py python3-mpi4py python3-numba python3-gmsh python3-meshio
python3-h5py python3-tomli-w python3-pytest python3-matplotlib python3-scipy openmpi-bin vulture"
# Speed only, so best effort (a failure is reported and the install goes on):
# libopenblas0-serial.  Debian's numpy, scipy and PETSc reach BLAS/LAPACK through the
# libblas.so.3 alternative, which is otherwise the reference (netlib) BLAS.  Measured here:
# a 1098 x 262 matrix-vector product 221 -> 38 us, an 80 x 80 LU 93 -> 32 us (the coupled
# solve's dense parts).  The serial build starts no threads of its own (numba's are enough).
OPTIONAL="libopenblas0-serial"
missing_of() {
  local out=""
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || out="$out $p"
  done
  echo "$out"
}
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
missing=$(missing_of $PKGS)
optional=$(missing_of $OPTIONAL)
if [ -n "$missing$optional" ]; then
  echo "fsi: installing$missing$optional" >&2
  $SUDO apt-get update -q || [ -z "$missing" ]
fi
if [ -n "$missing" ]; then
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends $missing
fi
if [ -n "$optional" ]; then
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends $optional \
    || echo "fsi: warning: could not install$optional (optional: faster dense linear algebra)" >&2
fi
/usr/bin/python3 -c "import dolfinx, petsc4py, mpi4py, numba, gmsh, meshio, h5py, tomli_w, scipy, matplotlib" \
  || { echo "fsi: the Debian packages are installed but do not import" >&2; exit 1; }
# numba's kernels compiled once into their on-disk cache (skipped when the sources have not
# changed since the last warm-up): the first run and the first test session then start warm
(cd "$(dirname "$0")/.." && /usr/bin/python3 -m fsi.warmup) || echo "fsi: warning: the warm-up of the numba kernels did not finish (they compile at first use)" >&2
