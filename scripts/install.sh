#!/usr/bin/env bash
# Installs what fsi needs from Debian 12's packages (idempotent; quick when all is there).
# Run as root (or with sudo available).  Everything runs with Debian's /usr/bin/python3.
set -euo pipefail
# libopenblas0-serial: Debian's numpy, scipy and PETSc reach BLAS/LAPACK through the
# libblas.so.3 alternative, which is otherwise the reference (netlib) BLAS.  Measured here:
# a 1098 x 262 matrix-vector product 221 -> 38 us, an 80 x 80 LU 93 -> 32 us (the coupled
# solve's dense parts).  The serial build starts no threads of its own (numba's are enough).
PKGS="python3-dolfinx python3-petsc4py python3-mpi4py python3-numba python3-gmsh python3-meshio
python3-pytest python3-matplotlib python3-scipy openmpi-bin libopenblas0-serial"
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "fsi: installing$missing" >&2
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends $missing
fi
/usr/bin/python3 -c "import dolfinx, petsc4py, mpi4py, numba, gmsh, meshio, scipy, matplotlib" \
  || { echo "fsi: the Debian packages are installed but do not import" >&2; exit 1; }
