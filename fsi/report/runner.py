"""Running the report's cases: one ``python -m fsi.run`` subprocess per run.

Each run lives in ``RUNS/<case>/<label>/``; a finished run (``summary.json`` with
``status`` "ok" or "failed" and the same overrides) is reused, an unfinished one with a
checkpoint is resumed (``fsi.run --resume``), anything else is started afresh.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fsi.plumbing import REPO as _TREE, child_env

REPO = Path(_TREE)
CASES = REPO / "cases"

# Element meshes to match the particle spacing: the gate's 30 x 4 at 1 mm (the paper), coarser
# with the fluid (Q2: about two wetted segments per element edge).
GATE_CELLS = {0.004: (1, 8), 0.002: (2, 15), 0.001: (4, 30), 0.0005: (8, 60)}


@dataclass
class RunSpec:
    case: str                     # file stem in cases/
    label: str                    # sub-folder name
    overrides: list[str] = field(default_factory=list)
    ranks: int = 2
    timeout: float = 6 * 3600.0

    def outdir(self, runs: Path) -> Path:
        return runs / self.case / self.label


def _command(spec: RunSpec, out: Path, resume: bool) -> list[str]:
    py = [sys.executable, "-m", "fsi.run"]
    if resume:
        args = ["--resume", str(out)]
    else:
        args = [str(CASES / f"{spec.case}.toml"), "--out", str(out), "--overwrite"]   # a run that stopped before its first checkpoint
        for o in spec.overrides:
            args += ["--set", o]
    if spec.ranks > 1:
        return ["mpirun", "-n", str(spec.ranks), "--oversubscribe", *py, *args]
    return [*py, *args]


def run(spec: RunSpec, runs: Path, log=print) -> dict:
    """Run, resume or reuse one case; return its summary (status "ok", "failed", ...)."""
    out = spec.outdir(runs)
    tag = out / "report_spec.json"
    want = {"case": spec.case, "overrides": spec.overrides, "ranks": spec.ranks}
    summary = out / "summary.json"
    same = tag.is_file() and json.loads(tag.read_text()) == want
    if same and summary.is_file():
        s = json.loads(summary.read_text())
        if s.get("status") in ("ok", "failed"):
            log(f"  reuse  {out} ({s['status']})")
            return s
    resume = same and (out / "checkpoint" / "rank0000.npz").is_file()
    if not same and out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    tag.write_text(json.dumps(want))
    log(f"  {'resume' if resume else 'run   '} {out}  {' '.join(spec.overrides)}")
    t0 = time.perf_counter()
    with open(out / "run.log", "a") as fh:
        r = subprocess.run(_command(spec, out, resume), cwd=REPO, env=child_env(), stdout=fh, stderr=fh,
                           timeout=spec.timeout)
    if summary.is_file():
        s = json.loads(summary.read_text())
    else:
        s = {"status": "failed", "error": f"exit code {r.returncode}, no summary (see {out / 'run.log'})"}
    s.setdefault("wall_seconds", time.perf_counter() - t0)
    log(f"         -> {s['status']} in {s.get('wall_seconds', 0):.1f} s")
    return s


def run_all(specs, runs: Path, log=print):
    """Run (or reuse, resume) each spec; yield (spec, summary, probes), probes None when the
    run wrote none."""
    for sp in specs:
        s = run(sp, runs, log)
        pr = probes(sp, runs) if (sp.outdir(runs) / "probes.csv").is_file() else None
        yield sp, s, pr


def probes(spec: RunSpec, runs: Path) -> dict[str, np.ndarray]:
    from fsi.output.probes import read_probes
    names, data = read_probes(str(spec.outdir(runs) / "probes.csv"))
    return {n: data[:, i] for i, n in enumerate(names)}


# ---------------------------------------------------------------------------- specs
def dt_override(case: str, spacing: float) -> list[str]:
    """Cases that fix run.dt at their spacing get it scaled with the spacing (same Courant
    number)."""
    from fsi.case import read_case
    tree = read_case(str(CASES / f"{case}.toml"))
    dt = tree.get("run", {}).get("dt")
    sp = tree["fluid"]["spacing"]
    return [f"run.dt={dt * spacing / sp:.6g}"] if dt else []


def resolution_specs(case: str, spacings, ranks: int, extra=(), end_time: float | None = None) -> list[RunSpec]:
    """One run of ``case`` per spacing [m], with the gate mesh and time step to match;
    ``end_time`` shortens every run (the report's ``--end-time``, for smoke tests)."""
    specs = []
    for sp in spacings:
        cells = GATE_CELLS.get(round(sp, 6))
        ov = [f"fluid.spacing={sp}"] + dt_override(case, sp)
        if cells:
            nx = cells[0] if case != "long_gate" else max(1, round(cells[0] * 3 / 4))
            ov.append(f"structure.geometry.cells=[{nx}, {cells[1]}]")
        ov += list(extra)
        if end_time is not None:
            ov.append(f"run.end_time={end_time}")
        specs.append(RunSpec(case, f"dx{sp * 1e3:g}mm", ov, ranks))
    return specs


def cfl_step(case: str, spacing: float) -> float:
    """The step the runner takes without run.dt at t = 0 (fluid at rest): the smallest of
    the acoustic, viscous and body-force limits of fsi.sph.integrate at the case's CFL."""
    from fsi import case as fcase
    from fsi.sph.integrate import stable_dt_parts
    c = fcase.load(str(CASES / f"{case}.toml"), [f"fluid.spacing={spacing}"])
    g = float(np.hypot(*c.gravity))
    return min(stable_dt_parts(c.fluid.h, c.fluid.sound_speed, c.fluid.alpha, 0.0, g, c.run.cfl,
                               c.fluid.laminar_viscosity, c.fluid.delta).values())


@dataclass
class Context:
    """What every section gets: the command line, where runs and the report go, a log, and
    what sections hand on to later ones (``work_precision``: case -> [(wall s, RMS m)];
    ``convergence``: the convergence section's two errors)."""
    args: object
    runs: Path
    out: Path
    log: object = print
    work_precision: dict = field(default_factory=dict)
    convergence: dict = field(default_factory=dict)     # case -> scheme -> [(wall s, RMS to limit, RMS to reference)]

    def mm_list(self, text: str) -> list[float]:
        """'4,2,1' (mm) -> [0.004, 0.002, 0.001] (m)."""
        return [float(s) * 1e-3 for s in text.split(",")]

    def specs(self, case: str, spacings, ranks: int | None = None, extra=()) -> list[RunSpec]:
        """resolution_specs with the report's ranks and --end-time."""
        return resolution_specs(case, spacings, self.args.ranks if ranks is None else ranks, extra,
                                end_time=self.args.end_time)

    def run(self, spec: RunSpec) -> dict:
        return run(spec, self.runs, self.log)

    def run_all(self, specs):
        return run_all(specs, self.runs, self.log)
