"""fsi.warmup: the stamp of the sources decides whether the kernels need compiling again."""
import os

import pytest

from fsi import warmup


def test_a_matching_stamp_runs_nothing_and_a_changed_source_changes_the_stamp(tmp_path, monkeypatch):
    stamp = tmp_path / "warmup.stamp"
    monkeypatch.setattr(warmup, "STAMP", stamp)

    def no_run(*a, **k):
        raise AssertionError("a run was started although the stamp matched")
    monkeypatch.setattr(warmup.subprocess, "run", no_run)
    stamp.write_text(warmup.sources_stamp() + "\n")
    assert warmup.main([]) == 0
    # a source whose modification time changes (as numba's cache index sees it) changes the stamp
    src = warmup.FSI / "warmup.py"
    st = src.stat()
    before = warmup.sources_stamp()
    try:
        os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
        assert warmup.sources_stamp() != before
        with pytest.raises(AssertionError, match="a run was started"):
            warmup.main([])
    finally:
        os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert warmup.sources_stamp() == before
