"""Weakly compressible SPH fluid (numba).  See :mod:`fsi.sph.solver`.

numba's on-disk cache (``cache=True``) keys a compiled function on its own source file only:
a change in a function it inlines from another module (the kernel, the equations) would be
ignored and the stale machine code reused.  So on import the cache of this package is dropped
whenever any of its sources changed (a hash of all of them is kept next to the cache).

Threads: numba's "workqueue" threading layer is selected (unless NUMBA_THREADING_LAYER is set).
On this shared 2-core machine the OpenMP layer's spinning barriers collapsed to 1.5 M
particle-steps/s on 2 threads when another process competed for a core, against 3.2-4.5 M with
the workqueue layer, measured side by side; it must be chosen before the first parallel call.
"""
from __future__ import annotations

import fcntl
import hashlib
import os
from pathlib import Path


def _drop_stale_numba_cache() -> None:
    """Under an exclusive file lock, so that MPI ranks importing at the same moment do not
    delete cache files another rank is loading (the second rank finds the stamp current)."""
    here = Path(__file__).resolve().parent
    try:
        digest = hashlib.sha1(b"".join(p.read_bytes() for p in sorted(here.glob("*.py")))).hexdigest()
        cache = here / "__pycache__"
        stamp = cache / "numba_sources.sha1"
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return
        cache.mkdir(exist_ok=True)
        with open(cache / "numba_sources.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if stamp.is_file() and stamp.read_text().strip() == digest:
                return
            for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                f.unlink(missing_ok=True)
            tmp = stamp.with_suffix(".tmp")
            tmp.write_text(digest)
            os.replace(tmp, stamp)
    except OSError:          # read-only install: numba falls back to its own rules
        pass


_drop_stale_numba_cache()

if "NUMBA_THREADING_LAYER" not in os.environ:
    import numba
    numba.config.THREADING_LAYER = "workqueue"
