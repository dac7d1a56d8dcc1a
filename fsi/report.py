"""``python -m fsi.report`` — the validation report: error against run time.

    python -m fsi.report [validation] [--spacings 4,2,1] [--gate-spacings 4,2,1] [--ranks 2]
                         [--runs runs] [--out report]
    python -m fsi.report studies      # damping study (zeta = 0, 2, 5, 8 %), what limits the Antoci
                                      # comparison, the load on the gate, cost vs |d| (Fig. 15)
    python -m fsi.report stability    # the stability envelope (issue 5)
    python -m fsi.report all

Each run lives in ``RUNS/<case>/<label>/``; a finished run (``summary.json`` with
``status = "ok"`` and the same overrides) is reused, an unfinished one with a
checkpoint is resumed (``fsi.run --resume``), anything else is started afresh.
The report is Markdown with PNG plots in ``OUT/``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fsi import validation as val

REPO = Path(__file__).resolve().parents[1]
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


def _env():
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    return env


def _command(spec: RunSpec, out: Path, resume: bool) -> list[str]:
    py = [sys.executable, "-m", "fsi.run"]
    args = ["--resume", str(out)] if resume else [str(CASES / f"{spec.case}.toml"), "--out", str(out)]
    if not resume:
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
        r = subprocess.run(_command(spec, out, resume), cwd=REPO, env=_env(), stdout=fh, stderr=fh,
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
def _dt_override(case: str, spacing: float) -> list[str]:
    """Cases that fix run.dt at 1 mm get it scaled with the spacing (same Courant number)."""
    import tomllib
    tree = tomllib.loads((CASES / f"{case}.toml").read_text())
    dt = tree.get("run", {}).get("dt")
    sp = tree["fluid"]["spacing"]
    return [f"run.dt={dt * spacing / sp:.6g}"] if dt else []


END_TIME: float | None = None      # --end-time: every run shortened (smoke tests of the report)


def resolution_specs(case: str, spacings, ranks: int, extra=()) -> list[RunSpec]:
    specs = []
    for sp in spacings:
        cells = GATE_CELLS.get(round(sp, 6))
        ov = [f"fluid.spacing={sp}"] + _dt_override(case, sp)
        if cells:
            nx = cells[0] if case != "long_gate" else max(1, round(cells[0] * 3 / 4))
            ov.append(f"structure.geometry.cells=[{nx}, {cells[1]}]")
        ov += list(extra)
        if END_TIME is not None:
            ov.append(f"run.end_time={END_TIME}")
        specs.append(RunSpec(case, f"dx{sp * 1e3:g}mm", ov, ranks))
    return specs


# ---------------------------------------------------------------------------- plots
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, out: Path, name: str) -> str:
    """Write ``OUT/name.png``, close the figure, return the file name for the Markdown."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(out / f"{name}.png")
    plt.close(fig)
    return f"{name}.png"


def plot_antoci(results, out: Path, name: str) -> str:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    for ax, comp in zip(axes, ("x", "y")):
        for c in val.antoci_curves(comp):
            if c.kind == "experiment":
                ax.plot(c.t, c.u * 1e3, "ko" if "fsi_etvf" in c.source else "ks", mfc="none", label=c.label)
            else:
                ax.plot(c.t, c.u * 1e3, "--", lw=0.9, label=c.label)
        for label, pr in results:
            ax.plot(pr["time"], pr[f"tip_{comp}"] * 1e3, lw=1.8, label=f"fsi {label}")
        ax.set_xlim(0, 0.4)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"tip {comp} displacement [mm]")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=6, loc="lower right")
    return _save(fig, out, name)


def plot_obstacle(results, out: Path, name: str = "elastic_obstacle_tip") -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for c in val.obstacle_curves():
        ax.plot(c.t, c.u * 1e3, "--", lw=0.9, label=c.label)
    g, m = val.obstacle_mean()
    ax.plot(g, m * 1e3, "k-", lw=1.2, label="mean of the four (0-0.7 s)")
    for label, pr in results:
        ax.plot(pr["time"], pr["tip_x"] * 1e3, lw=1.8, label=f"fsi {label}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tip x displacement [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, out, name)


def plot_series(results, key: str, out: Path, name: str, ylabel: str, marks=()) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for label, pr in results:
        ax.plot(pr["time"], pr[key] * 1e3, lw=1.5, label=f"fsi {label}")
    for t, text in marks:
        ax.axvline(t, color="k", ls=":", lw=1)
        ax.text(t, ax.get_ylim()[1] * 0.95, text, fontsize=7)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, out, name)


def plot_work_precision(lines: dict[str, list[tuple[float, float]]], out: Path, ranks: int = 2) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.5), dpi=110)
    for case, pts in lines.items():
        pts = [(w, e) for w, e in pts if w > 0 and e > 0 and math.isfinite(e)]
        if pts:
            w, e = zip(*sorted(pts))
            ax.loglog(w, np.array(e) * 1e3, "o-", label=case)
    ax.set_xlabel(f"wall time [s] ({ranks} rank{'s' if ranks > 1 else ''})")
    ax.set_ylabel("tip x RMS error [mm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("work-precision")
    return _save(fig, out, "work_precision")


# ---------------------------------------------------------------------------- reports
def _mm(x):
    return "—" if x is None or not math.isfinite(x) else f"{x * 1e3:.2f}"


def validation_report(args, runs: Path, out: Path, log=print) -> list[str]:
    md = ["## Validation against experiments and published results", ""]
    spacings = [float(s) * 1e-3 for s in args.spacings.split(",")]
    wp: dict[str, list] = {}

    # --- Antoci gate, with and without gap
    gate_spacings = ([float(s) * 1e-3 for s in args.gate_spacings.split(",")] if args.gate_spacings
                     else spacings)
    for case in ("antoci_gate", "antoci_gate_gap"):
        log(f"[{case}]")
        specs = resolution_specs(case, gate_spacings, args.ranks, extra=["run.frames_every=0.04"])
        rows, curves = [], []
        for sp, s, pr in run_all(specs, runs, log):
            if pr is None:
                rows.append((sp.label, s, None, None))
                continue
            e = val.antoci_errors(pr["time"], pr["tip_x"], pr["tip_y"])
            ec = val.antoci_errors(pr["time"], pr["tip_x"], pr["tip_y"], "chrono")
            rows.append((sp.label, s, e, ec))
            curves.append((sp.label, pr))
            if s.get("status") == "ok":
                wp.setdefault(case, []).append((s.get("wall_seconds", 0), e["x"]["rms"]))
        md += [f"### {case}", "",
               "| run | status | particles | steps | wall [s] | RMS x [mm] | RMS y [mm] | peak err x [mm] | peak err y [mm] | RMS x / y vs Chrono digitisation [mm] | max penetration [m] |",
               "|---|---|---|---|---|---|---|---|---|---|---|"]
        for label, s, e, ec in rows:
            if e is None:
                md.append(f"| {label} | {s.get('status')} | | | | | | | | | |")
                continue
            md.append(f"| {label} | {s.get('status')} | {s.get('fluid_particles')} | {s.get('steps')} | "
                      f"{s.get('wall_seconds', 0):.0f} | {_mm(e['x']['rms'])} | {_mm(e['y']['rms'])} | "
                      f"{_mm(e['x']['peak'])} | {_mm(e['y']['peak'])} | {_mm(ec['x']['rms'])} / {_mm(ec['y']['rms'])} | "
                      f"{s.get('max_penetration', float('nan')):.2g} |")
        if curves:
            md += ["", f"![{case} tip displacement]({plot_antoci(curves, out, case + '_tip')})", ""]
            fdir = specs[-1].outdir(runs) / "frames"
            pngs = sorted(fdir.glob("frame_*.png")) if fdir.is_dir() else []
            if pngs:
                sdir = out / f"{case}_frames"
                sdir.mkdir(exist_ok=True)
                md.append(f"Snapshots every 0.04 s ({specs[-1].label}; the paper's Fig. 5):")
                md.append("")
                for p in pngs:
                    shutil.copy(p, sdir / p.name)
                    md.append(f"![]({sdir.name}/{p.name})")
                md.append("")
    md += ["Published results on the same experimental points (same measure, for comparison):", "",
           "| result | component | RMS [mm] | peak error [mm] |", "|---|---|---|---|"]
    for r in val.published_antoci_errors():
        md.append(f"| {r['label']} | {r['component']} | {_mm(r['rms'])} | {_mm(r['peak'])} |")
    md.append("")

    # --- elastic obstacle
    log("[elastic_obstacle]")
    specs = resolution_specs("elastic_obstacle", spacings[-1:] if args.quick else spacings,
                             args.ranks, extra=["run.frames_every=0.1"])
    md += ["### elastic_obstacle", "", "| run | status | particles | wall [s] | RMS vs mean of 4 (t <= 0.7 s) [mm] | peak error [mm] |",
           "|---|---|---|---|---|---|"]
    curves = []
    for sp, s, pr in run_all(specs, runs, log):
        if pr is not None:
            e = val.obstacle_errors(pr["time"], pr["tip_x"])
            curves.append((sp.label, pr))
            md.append(f"| {sp.label} | {s.get('status')} | {s.get('fluid_particles')} | {s.get('wall_seconds', 0):.0f} | "
                      f"{_mm(e['rms'])} | {_mm(e['peak'])} |")
            if s.get("status") == "ok":
                wp.setdefault("elastic_obstacle", []).append((s.get("wall_seconds", 0), e["rms"]))
    if curves:
        md += ["", f"![elastic obstacle]({plot_obstacle(curves, out)})", ""]

    # --- long gate
    log("[long_gate]")
    specs = resolution_specs("long_gate", spacings[-1:] if args.quick else spacings, args.ranks,
                             extra=["run.frames_every=0.04"])
    md += ["### long_gate (the paper's own experiment; rubber density assumed 1100 kg/m³)", "",
           "| run | status | wall [s] | t of peak tip x [s] (paper: ≈ 0.15) | peak tip x [mm] | water run-up at the gate after the peak [mm] |",
           "|---|---|---|---|---|---|"]
    curves = []
    for sp, s, pr in run_all(specs, runs, log):
        if pr is not None:
            st = val.long_gate_statements(pr["time"], pr["tip_x"], pr.get("level_at_gate"))
            curves.append((sp.label, pr))
            md.append(f"| {sp.label} | {s.get('status')} | {s.get('wall_seconds', 0):.0f} | {st['t_peak']:.3f} | "
                      f"{_mm(st['peak_tip_x'])} | {_mm(st.get('run_up', float('nan')))} |")
    if curves:
        md += ["", f"![long gate]({plot_series(curves, 'tip_x', out, 'long_gate_tip', 'tip x [mm]', [(0.15, 'paper: peak')])})", ""]

    md += [f"### Work-precision (error against wall time, {args.ranks} rank(s))", "",
           f"![work-precision]({plot_work_precision(wp, out, args.ranks)})", ""]
    return md


def studies_report(args, runs: Path, out: Path, log=print) -> list[str]:
    md = ["## Studies", ""]
    sp = float(args.study_spacing) * 1e-3
    # damping: the paper's Fig. 10 (elastic obstacle)
    log("[damping study]")
    md += ["### Damping (elastic obstacle, the paper's Fig. 10)", "",
           "| ζ | status | RMS vs mean of 4 [mm] | peak tip x [mm] |", "|---|---|---|---|"]
    curves = []
    zetas = (0.0, 0.02, 0.05, 0.08)
    specs = []
    for z in zetas:
        spec = resolution_specs("elastic_obstacle", [sp], args.ranks,
                                extra=[f"structure.damping_ratio={z}"])[0]
        spec.label += f"_zeta{int(round(z * 100))}"
        specs.append(spec)
    for z, (spec, s, pr) in zip(zetas, run_all(specs, runs, log)):
        if pr is not None:
            e = val.obstacle_errors(pr["time"], pr["tip_x"])
            curves.append((f"ζ = {z:.0%}", pr))
            md.append(f"| {z:.0%} | {s.get('status')} | {_mm(e['rms'])} | {_mm(np.max(pr['tip_x']))} |")
    if curves:
        md += ["", f"![damping]({plot_obstacle(curves, out, 'damping_study')})", ""]
    md += error_sources(args, runs, out, log)
    md += gate_load(args, runs, out, log)
    # cost vs |d|: the paper's Fig. 15, 2000 steps of the Antoci gate
    log("[cost vs |d|]")
    md += ["### Cost against the layer depth |d| (Antoci gate, 2000 steps; the paper's Fig. 15)", "",
           "| |d| [mm] | status | wall [s] | coupling [s] | mean particles in the layer |", "|---|---|---|---|---|"]
    pts = []
    dto = _dt_override("antoci_gate", sp)             # the case's step at this spacing
    dt = float(dto[0].split("=")[1]) if dto else cfl_step("antoci_gate", sp)
    for d in args.depths.split(","):
        dd = float(d) * 1e-3
        spec = resolution_specs("antoci_gate", [sp], 1, extra=[f"coupling.layer_depth={dd}", f"run.end_time={2000 * dt:.6g}",
                                                            "run.output_every=0.001"])[0]
        spec.label += f"_d{d}mm"
        s = run(spec, runs, log)
        md.append(f"| {d} | {s.get('status')} | {s.get('wall_seconds', 0):.1f} | {s.get('coupling_seconds', 0):.2f} | "
                  f"{s.get('contacts_mean') or 0:.0f} |")
        pts.append((dd, s.get("wall_seconds", 0), s.get("coupling_seconds", 0), s.get("contacts_mean") or 0))
    if pts:
        plt = _plt()
        fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
        d, w, c, n = map(np.array, zip(*pts))
        ax.plot(d * 1e3, w, "o-", label="total wall [s]")
        ax.plot(d * 1e3, c, "s-", label="coupling [s]")
        ax2 = ax.twinx()
        ax2.plot(d * 1e3, n, "k^--", label="particles in layer")
        ax.set_xlabel("|d| [mm]")
        ax.set_ylabel("seconds for 2000 steps")
        ax2.set_ylabel("mean particles in the layer")
        ax.legend(loc="upper left", fontsize=8)
        md += ["", f"![cost vs |d|]({_save(fig, out, 'cost_vs_depth')})", ""]
    return md


ERROR_SOURCES = [
    ("reference: E = 10 MPa, ν = 0.4 (the paper)", "antoci_gate", []),
    ("E = 8.4 MPa (10 MPa × (1 − ν²): plane-stress bending stiffness)", "antoci_gate",
     ["structure.youngs_modulus=8.4e6"]),
    ("E = 12 MPa (fsi_etvf's 11.96 MPa, other tables)", "antoci_gate", ["structure.youngs_modulus=12e6"]),
    ("ν = 0.49 (CoCoNuT)", "antoci_gate", ["structure.poisson_ratio=0.49"]),
    ("2 mm gap under the gate", "antoci_gate_gap", []),
    ("h/dx = 1.5 (wider kernel)", "antoci_gate", ["fluid.smoothing_ratio=1.5"]),
    ("artificial viscosity α = 0.1 (the paper: 1)", "antoci_gate", ["fluid.viscosity.alpha=0.1"]),
]


def error_sources(args, runs: Path, out: Path, log=print) -> list[str]:
    """What limits the Antoci comparison: the rubber's E and ν (sources disagree), the gap
    (leakage in the experiment), the kernel's reach; one change at a time."""
    sp = float(args.study_spacing) * 1e-3
    log("[error sources]")
    md = [f"### What limits the Antoci comparison (spacing {sp * 1e3:g} mm, one change at a time)", "",
          "| variant | status | RMS x [mm] | RMS y [mm] | peak err x [mm] | tip x at 0.16 s [mm] (experiment 46.4) |",
          "|---|---|---|---|---|---|"]
    curves = []
    specs = []
    for i, (label, case, extra) in enumerate(ERROR_SOURCES):
        spec = resolution_specs(case, [sp], args.ranks, extra=extra)[0]
        spec.label += f"_src{i}"
        specs.append(spec)
    for (label, _, _), (spec, s, pr) in zip(ERROR_SOURCES, run_all(specs, runs, log)):
        if pr is None:
            md.append(f"| {label} | {s.get('status')} | | | | |")
            continue
        e = val.antoci_errors(pr["time"], pr["tip_x"], pr["tip_y"])
        x16 = float(np.interp(0.16, pr["time"], pr["tip_x"]))
        md.append(f"| {label} | {s.get('status')} | {_mm(e['x']['rms'])} | {_mm(e['y']['rms'])} | "
                  f"{_mm(e['x']['peak'])} | {_mm(x16)} |")
        curves.append((label.split(" (")[0], pr))
    if curves:
        md += ["", f"![error sources]({plot_antoci(curves, out, 'error_sources_tip')})", ""]
    return md


def hydrostatic_gate_load(H: float, L: float = 0.079, rho: float = 1000.0, g: float = 9.81):
    """Force and moment about the clamp of the hydrostatic pressure ρg(H − y) on a vertical
    gate 0 ≤ y ≤ L under water of depth H ≥ L (per unit width): ρg(HL − L²/2) and
    ρg(HL²/2 − L³/6)."""
    return rho * g * (H * L - L * L / 2), rho * g * (H * L * L / 2 - L ** 3 / 6)


LOAD_WINDOWS = ((0.0, 0.04), (0.04, 0.08), (0.08, 0.12), (0.12, 0.16), (0.16, 0.2), (0.2, 0.28), (0.28, 0.36))


def gate_load(args, runs: Path, out: Path, log=print) -> list[str]:
    """The fluid's load on the Antoci gate (the fluid_force / fluid_moment probes):
    (1) a stiff gate (E = 1 GPa) against the column at rest, at several spacings, against
    hydrostatics — what the kernel truncated at the gate costs; (2) the real gate at the
    study spacing with α = 0.5, 1, 2 — where the artificial viscosity changes the load."""
    log("[load on the gate]")
    sp = float(args.study_spacing) * 1e-3
    md = ["### The load on the gate (probes `load_x`, `load_moment`: the contact impulse per output interval)", "",
          "A stiff gate (E = 1 GPa, tip < 1.5 mm) against the column released at rest, to 0.2 s: the load "
          "averaged over 0.1–0.2 s against the hydrostatic force and moment about the clamp of the measured "
          "upstream level (the kernel is truncated at the gate: no particles behind it).", "",
          "| spacing | status | first load at [ms] | peak load / hydrostatic, t < 0.04 s | F / F_hydro | M / M_hydro | lever arm / hydrostatic |",
          "|---|---|---|---|---|---|---|"]
    specs = []
    for d in args.load_spacings.split(","):
        spec = resolution_specs("antoci_gate", [float(d) * 1e-3], args.ranks,
                                extra=["structure.youngs_modulus=1e9", "run.end_time=0.2"])[0]
        spec.label += "_stiff"
        specs.append(spec)
    for spec, s, pr in run_all(specs, runs, log):
        lab = spec.label.split("_")[0]
        if pr is None or "load_x" not in pr:
            md.append(f"| {lab} | {s.get('status')} | | | | | |")
            continue
        t, F, M, H = pr["time"], pr["load_x"], pr["load_moment"], pr["water_level"]
        w = t > 0.1
        Fh, Mh = hydrostatic_gate_load(float(H[w].mean()))
        first = t[np.argmax(F > 0.01 * Fh)] if np.any(F > 0.01 * Fh) else math.nan
        early = t < 0.04
        md.append(f"| {lab} | {s.get('status')} | {first * 1e3:.0f} | {F[early].max() / hydrostatic_gate_load(H[0])[0]:.2f} | "
                  f"{F[w].mean() / Fh:.3f} | {M[w].mean() / Mh:.3f} | {M[w].mean() / F[w].mean() / (Mh / Fh):.3f} |")
    md += ["", f"The real gate at {sp * 1e3:g} mm with the artificial viscosity α = 0.5, 1, 2: means over time windows "
           "of the horizontal force F [N/m], the moment about the clamp M [N m/m], the lever arm M/F [mm] and tip x [mm].", "",
           "| α | tip RMS x / y [mm] | " + " | ".join(f"{a:g}–{b:g} s: F / M / M/F / tip" for a, b in LOAD_WINDOWS[1:]) + " |",
           "|---|---|" + "---|" * (len(LOAD_WINDOWS) - 1)]
    alphas = (0.5, 1.0, 2.0)
    specs = []
    for a in alphas:
        spec = resolution_specs("antoci_gate", [sp], args.ranks, extra=[f"fluid.viscosity.alpha={a}"])[0]
        spec.label += f"_alpha{a:g}"
        specs.append(spec)
    curves = []
    for a, (spec, s, pr) in zip(alphas, run_all(specs, runs, log)):
        if pr is None or "load_x" not in pr:
            md.append(f"| {a:g} | {s.get('status')} |" + " |" * len(LOAD_WINDOWS))
            continue
        t = pr["time"]
        cells = []
        for lo, hi in LOAD_WINDOWS[1:]:
            w = (t > lo) & (t <= hi)
            F, M, x = (float(pr[k][w].mean()) if w.any() else math.nan for k in ("load_x", "load_moment", "tip_x"))
            cells.append(f"{F:.1f} / {M:.2f} / {M / F * 1e3:.1f} / {x * 1e3:.1f}")
        e = val.antoci_errors(t, pr["tip_x"], pr["tip_y"])
        md.append(f"| {a:g} | {_mm(e['x']['rms'])} / {_mm(e['y']['rms'])} | " + " | ".join(cells) + " |")
        curves.append((a, pr))
    if curves:
        plt = _plt()
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), dpi=110)
        for a, pr in curves:
            t = pr["time"]
            k = max(1, int(round(0.005 / max(t[1] - t[0], 1e-12))))       # 5 ms running mean
            tk = t[k // 2: k // 2 + len(t) - k + 1]

            def sm(y):
                return np.convolve(y, np.ones(k) / k, mode="valid")
            F, M = sm(pr["load_x"]), sm(pr["load_moment"])
            axes[0].plot(tk, F, label=f"α = {a:g}")
            axes[1].plot(tk, M / np.where(F > 1.0, F, np.nan) * 1e3, label=f"α = {a:g}")
            axes[2].plot(t, pr["tip_x"] * 1e3, label=f"α = {a:g}")
        ex = val.antoci_experiment("x")
        axes[2].plot(ex.t, ex.u * 1e3, "ko", mfc="none", label="experiment")
        for ax, yl in zip(axes, ("F [N/m] (5 ms mean)", "lever arm M/F [mm]", "tip x [mm]")):
            ax.set_xlabel("t [s]")
            ax.set_ylabel(yl)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        axes[1].set_ylim(30, 80)
        md += ["", f"![load and viscosity]({_save(fig, out, 'gate_load_alpha')})", ""]
    return md


def stability_specs(spacing: float, end_time: float) -> list[tuple[str, RunSpec]]:
    """One thing varied at a time on the Antoci set-up (issue 5)."""
    base = resolution_specs("antoci_gate", [spacing], 1)[0].overrides
    base = [o for o in base if not o.startswith("run.end_time")] + [f"run.end_time={end_time}"]
    base_nodt = [o for o in base if not o.startswith("run.dt=")]
    cells = GATE_CELLS.get(round(spacing, 6), (2, 15))
    variants = [("reference (E = 10 MPa)", [])]
    variants += [(f"E = {e:g} Pa", [f"structure.youngs_modulus={e}"]) for e in (1e6, 1e9, 2e11)]
    variants += [(f"rho_s/rho_f = {r:g}", [f"structure.density={1000 * r}"]) for r in (0.1, 1.0, 10.0)]
    for n in (1, 2):
        variants.append((f"gate {n} spacing(s) thick", [f"structure.geometry.upper=[{0.1 + n * spacing:.6g}, 0.079]",
                                                        f"structure.geometry.cells=[{max(1, n)}, {cells[1]}]",
                                                        f"probe.0.point=[{0.1 + n * spacing / 2:.6g}, 0.0]",
                                                        f"probe.1.point=[{0.1 + n * spacing / 2:.6g}, 0.0]"]))
    variants.append(("water column 4x higher", ["fluid.block.0.upper=[0.1, 0.56]",
                                                "wall.0.points=[[0.0, 0.7], [0.0, 0.0], [0.5, 0.0], [0.5, 0.7]]",
                                                "wall.1.points=[[0.1, 0.079], [0.1, 0.7]]", "fluid.sound_speed=60.0"]))
    dt_cfl = cfl_step("antoci_gate", spacing)
    variants.append((f"dt = 1x CFL step ({dt_cfl:.3g} s)", [f"run.dt={dt_cfl:.6g}"]))
    variants.append((f"dt = 2x CFL step ({2 * dt_cfl:.3g} s)", [f"run.dt={2 * dt_cfl:.6g}"]))
    variants += [("Q1 elements", ["structure.geometry.degree=1"]), ("Q2 elements", ["structure.geometry.degree=2"])]
    variants += [("Newmark", ["structure.integrator='newmark'"]), ("Wilson-theta", ["structure.integrator='wilson'"])]
    out = []
    for i, (label, ov) in enumerate(variants):
        # the dt variants and the faster (higher c0) impact take their step from the CFL condition
        spec_ov = (base_nodt if label.startswith(("dt =", "water column")) else base) + ov
        out.append((label, RunSpec("antoci_gate", f"stability_{i:02d}", spec_ov, 1)))
    return out


def cfl_step(case: str, spacing: float) -> float:
    """The step the runner takes without run.dt at t = 0 (fluid at rest): the smallest of
    the acoustic, viscous and body-force limits of fsi.sph.integrate at the case's CFL."""
    from fsi import case as fcase
    from fsi.sph.integrate import stable_dt_parts
    c = fcase.load(str(CASES / f"{case}.toml"), [f"fluid.spacing={spacing}"])
    g = float(np.hypot(*c.gravity))
    return min(stable_dt_parts(c.fluid.h, c.fluid.sound_speed, c.fluid.alpha, 0.0, g, c.run.cfl).values())


def stability_report(args, runs: Path, out: Path, log=print) -> list[str]:
    sp = float(args.study_spacing) * 1e-3
    md = ["## Stability envelope (Antoci set-up, one change at a time)", "",
          f"Spacing {sp * 1e3:g} mm, to t = {args.stability_end} s, 1 rank.", "",
          "| variant | ran to the end | status / error | max penetration [m] | energy: initial → final [J/m] | damping dissipated [J/m] | viscosity + numerical [J/m] | Newton its / step | steps at the Newton cap | wall [s] |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for label, spec in stability_specs(sp, float(args.stability_end)):
        s = run(spec, runs, log)
        en = s.get("energy", {})
        md.append(f"| {label} | {'yes' if s.get('status') == 'ok' else 'no'} | {s.get('status')} {s.get('error', '')} | "
                  f"{s.get('max_penetration', float('nan')):.2g} | "
                  f"{en.get('initial', float('nan')):.4g} → {en.get('final', float('nan')):.4g} | "
                  f"{en.get('damping_dissipated', float('nan')):.3g} | {en.get('other_dissipated', float('nan')):.3g} | "
                  f"{s.get('newton_iterations_per_step', float('nan')):.2f} | {s.get('newton_capped_steps', '—')} | "
                  f"{s.get('wall_seconds', 0):.0f} |")
    md.append("")
    return md


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m fsi.report", description=__doc__.split("\n\n")[0])
    p.add_argument("what", nargs="?", default="validation", choices=("validation", "studies", "stability", "all"))
    p.add_argument("--spacings", default="4,2,1", help="particle spacings in mm (default 4,2,1)")
    p.add_argument("--gate-spacings", default=None,
                   help="spacings in mm for the two Antoci cases only (default: --spacings)")
    p.add_argument("--study-spacing", default="2", help="spacing in mm for the studies and stability runs")
    p.add_argument("--load-spacings", default="4,2,1", help="spacings in mm of the stiff-gate load runs")
    p.add_argument("--depths", default="0.2,0.5,1,2", help="layer depths |d| in mm for the cost study")
    p.add_argument("--stability-end", default="0.2", help="end time of the stability runs [s]")
    p.add_argument("--ranks", type=int, default=2)
    p.add_argument("--runs", default=str(REPO / "runs"))
    p.add_argument("--out", default=str(REPO / "report"))
    p.add_argument("--quick", action="store_true", help="the finest spacing only for the obstacle and long gate")
    p.add_argument("--end-time", type=float, default=None, help="shorten every run (smoke test)")
    args = p.parse_args(argv)
    global END_TIME
    END_TIME = args.end_time
    runs, out = Path(args.runs), Path(args.out)
    runs.mkdir(parents=True, exist_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    given = list(sys.argv[1:] if argv is None else argv)
    md = ["# fsi validation report", "", f"Generated by `python -m fsi.report {' '.join(given) or args.what}` "
          f"on {time.strftime('%Y-%m-%d %H:%M')}; runs in `{runs}`.", ""]
    if args.what in ("validation", "all"):
        md += validation_report(args, runs, out)
    if args.what in ("studies", "all"):
        md += studies_report(args, runs, out)
    if args.what in ("stability", "all"):
        md += stability_report(args, runs, out)
    name = "report.md" if args.what in ("validation", "all") else f"{args.what}.md"
    (out / name).write_text("\n".join(md) + "\n")
    print(f"report written: {out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
