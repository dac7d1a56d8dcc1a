"""Running the levels: each an ordinary run folder ``DIR/level_k`` made by ``python -m fsi.run``
in a subprocess (under ``mpirun -n N`` with N ranks), its output in ``DIR/level_k.log``.

A level folder is

* reused when it holds a finished run (``summary.json`` status "ok") of the same case: its
  ``case.toml`` (the case as run) equals the case this level would run;
* resumed (``fsi.run --resume``) when it holds a run of the same case that stopped before its
  end and left a checkpoint;
* started afresh when it holds nothing, or a run of the same case that stopped before its
  first checkpoint;
* refused when it holds a run of another case or other settings, or one that failed.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from fsi.errors import CaseError
from fsi.plumbing import child_env



def folder(out: str, k: int) -> Path:
    return Path(out) / f"level_{k}"


def expected_tree(case) -> dict:
    """What ``case.toml`` of a run of the validated ``case`` holds (fsi.run.write_case)."""
    return tomllib.loads(_dumps(case.as_run()))


def _dumps(tree: dict) -> str:
    import tomli_w
    return tomli_w.dumps(tree)


def summary(path: Path) -> dict | None:
    try:
        return json.loads((path / "summary.json").read_text())
    except (OSError, ValueError):
        return None


@dataclass
class State:
    action: str                  # "reuse", "resume", "run"
    summary: dict | None


def state(path: Path, case) -> State:
    """What to do with the level folder ``path`` for the validated ``case`` (module docstring);
    raises CaseError for a folder that holds another run."""
    if not path.exists():
        return State("run", None)
    if not path.is_dir():
        raise CaseError("--out", str(path), "a folder (a level of the refinement)", "this is a file")
    held = path / "case.toml"
    if not held.is_file():
        if any(path.iterdir()):
            raise CaseError("--out", str(path), "a level folder made by fsi.refine", "it holds other files")
        return State("run", None)
    try:
        tree = tomllib.loads(held.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        tree = None
    if tree != expected_tree(case):
        raise CaseError("--out", str(path), "a level of this refinement",
                        "it holds a run of another case or other settings (its case.toml differs): "
                        "choose another --out, or the settings it was made with")
    s = summary(path)
    if s is not None and s.get("status") == "ok":
        return State("reuse", s)
    if s is not None and s.get("status") == "failed":
        raise CaseError("--out", str(path), "a level that did not fail",
                        f"its run failed: {s.get('error')} (remove the folder to run it again)")
    if (path / "checkpoint").is_dir() and any((path / "checkpoint").iterdir()):
        return State("resume", s)
    return State("run", s)


def last_error(log_path: Path) -> str | None:
    """The last 'fsi: error:' or 'fsi: run failed:' line of a level's log, if any."""
    try:
        lines = log_path.read_text(errors="replace").splitlines()
    except OSError:
        return None
    for ln in reversed(lines):
        if ln.startswith(("fsi: error:", "fsi: run failed:")):
            return ln.split(":", 2)[2].strip()
    return None


def command(case_path: str, sets: list[str], path: Path, ranks: int, resume: bool) -> list[str]:
    py = [sys.executable, "-m", "fsi.run"]
    if resume:
        args = ["--resume", str(path)]
    else:
        args = [os.path.abspath(case_path), "--out", str(path), "--overwrite"]
        for s in sets:
            args += ["--set", s]
    if ranks > 1:
        return ["mpirun", "-n", str(ranks), "--oversubscribe", *py, *args]
    return [*py, *args]


def run(case_path: str, sets: list[str], path: Path, ranks: int, resume: bool, log_path: Path) -> tuple[int, float]:
    """Run (or resume) one level; returns (exit code, wall seconds).  The run's own output goes
    to ``log_path``.  The run has its own session: a Ctrl-C (or SIGTERM, see cli) of this
    process is handed to it as one SIGINT, on which fsi.run writes a checkpoint and stops (exit
    130); then KeyboardInterrupt goes on up."""
    t0 = time.perf_counter()
    cmd = command(case_path, sets, path, ranks, resume)
    with open(log_path, "a") as fh:
        fh.write(f"# {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(cmd)}\n")
        fh.flush()
        p = subprocess.Popen(cmd, stdout=fh, stderr=fh, env=child_env(), start_new_session=True)
        try:
            rc = p.wait()
        except KeyboardInterrupt:
            p.send_signal(signal.SIGINT)
            while True:
                try:
                    p.wait()
                    break
                except KeyboardInterrupt:     # a second Ctrl-C: the run is checkpointing; keep waiting
                    continue
            raise
    return rc, time.perf_counter() - t0
