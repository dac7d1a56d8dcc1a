"""One environment for a ``python -m fsi...`` child process: fsi.plumbing.child_env puts this
tree first on PYTHONPATH and keeps what was there after it (a user's own path, or a test's),
and allows OpenMPI to run as root unless the user set otherwise; the modules that start
children (the report's runner, the benches, the refinement, the warm-up) use it rather than
building their own.  fsi.structure.bench is the one exception: its --vs mode runs another
tree's code on purpose (PYTHONPATH = that tree)."""
from __future__ import annotations

import os
import re
from pathlib import Path

from fsi import plumbing

FSI = Path(plumbing.__file__).resolve().parent


def test_child_env_puts_this_tree_first_and_keeps_the_rest(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", "/somewhere/else")
    monkeypatch.setenv("OMPI_ALLOW_RUN_AS_ROOT", "0")
    env = plumbing.child_env()
    assert env["PYTHONPATH"].split(os.pathsep) == [plumbing.REPO, "/somewhere/else"]
    assert Path(plumbing.REPO, "fsi", "plumbing.py").is_file()
    assert env["OMPI_ALLOW_RUN_AS_ROOT"] == "0"               # the user's choice is kept
    monkeypatch.delenv("PYTHONPATH")
    assert plumbing.child_env()["PYTHONPATH"] == plumbing.REPO


def test_no_module_builds_its_own_child_environment():
    own = re.compile(r"PYTHONPATH\s*=|\[\s*[\"']PYTHONPATH[\"']\s*\]\s*=")
    found = [str(p.relative_to(FSI.parent)) for p in FSI.rglob("*.py")
             if own.search(p.read_text()) and p.name != "plumbing.py"]
    assert found == ["fsi/structure/bench.py"], found
