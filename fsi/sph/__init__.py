"""Weakly compressible SPH fluid (numba).  See :mod:`fsi.sph.solver`.

numba's on-disk cache (``cache=True``) keys a compiled function on its own source file only:
a change in a function it inlines from another module (the kernel, the equations) would be
ignored and the stale machine code reused.  So on import the cache of this package is dropped
whenever any of its sources changed (a hash of all of them is kept next to the cache).
"""
from __future__ import annotations

import hashlib
from pathlib import Path


def _drop_stale_numba_cache() -> None:
    here = Path(__file__).resolve().parent
    try:
        digest = hashlib.sha1(b"".join(p.read_bytes() for p in sorted(here.glob("*.py")))).hexdigest()
        cache = here / "__pycache__"
        stamp = cache / "numba_sources.sha1"
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return
        cache.mkdir(exist_ok=True)
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        stamp.write_text(digest)
    except OSError:          # read-only install: numba falls back to its own rules
        pass


_drop_stale_numba_cache()
