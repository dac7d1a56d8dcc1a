"""``python -m fsi.report validation``: the cases against experiments and published results,
and the work-precision diagram built from what the other sections measured."""
from __future__ import annotations

import shutil

from fsi.report import plots
from fsi.report import reference as ref
from fsi.report.markdown import mm, table_head
from fsi.report.runner import Context

HEADING = ["## Validation against experiments and published results", ""]


def add_options(p) -> None:
    p.add_argument("--spacings", default="4,2,1", help="particle spacings in mm (default 4,2,1)")
    p.add_argument("--gate-spacings", default=None,
                   help="spacings in mm for the two Antoci cases only (default: --spacings)")
    p.add_argument("--quick", action="store_true", help="the finest spacing only for the obstacle and long gate")


def _spacings(ctx: Context) -> list[float]:
    sp = ctx.mm_list(ctx.args.spacings)
    return sp[-1:] if ctx.args.quick else sp


def antoci(ctx: Context) -> list[str]:
    """The Antoci gate with and without the gap: tip against the experiment, snapshots."""
    args, md = ctx.args, []
    gate_spacings = ctx.mm_list(args.gate_spacings or args.spacings)
    for case in ("antoci_gate", "antoci_gate_gap"):
        ctx.log(f"[{case}]")
        specs = ctx.specs(case, gate_spacings, extra=["run.frames_every=0.04"])
        rows, curves = [], []
        for sp, s, pr in ctx.run_all(specs):
            if pr is None:
                rows.append((sp.label, s, None, None))
                continue
            e = ref.antoci_errors(pr["time"], pr["tip_x"], pr["tip_y"])
            ec = ref.antoci_errors(pr["time"], pr["tip_x"], pr["tip_y"], "chrono")
            rows.append((sp.label, s, e, ec))
            curves.append((sp.label, pr))
            if s.get("status") == "ok":
                ctx.work_precision.setdefault(case, []).append((s.get("wall_seconds", 0), e["x"]["rms"]))
        md += [f"### {case}", ""]
        md += table_head("run", "status", "particles", "steps", "wall [s]", "RMS x [mm]", "RMS y [mm]",
                         "peak err x [mm]", "peak err y [mm]", "RMS x / y vs Chrono digitisation [mm]",
                         "max penetration [m]")
        for label, s, e, ec in rows:
            if e is None:
                md.append(f"| {label} | {s.get('status')} | | | | | | | | | |")
                continue
            md.append(f"| {label} | {s.get('status')} | {s.get('fluid_particles')} | {s.get('steps')} | "
                      f"{s.get('wall_seconds', 0):.0f} | {mm(e['x']['rms'])} | {mm(e['y']['rms'])} | "
                      f"{mm(e['x']['peak'])} | {mm(e['y']['peak'])} | {mm(ec['x']['rms'])} / {mm(ec['y']['rms'])} | "
                      f"{s.get('max_penetration', float('nan')):.2g} |")
        if curves:
            md += ["", f"![{case} tip displacement]({plots.plot_antoci(curves, ctx.out, case + '_tip')})", ""]
            md += _snapshots(ctx, case, specs[-1])
    md += ["Published results on the same experimental points (same measure, for comparison):", ""]
    md += table_head("result", "component", "RMS [mm]", "peak error [mm]")
    for r in ref.published_antoci_errors():
        md.append(f"| {r['label']} | {r['component']} | {mm(r['rms'])} | {mm(r['peak'])} |")
    md.append("")
    return md


def _snapshots(ctx: Context, case: str, spec,
               caption: str = "Snapshots every 0.04 s ({label}; the paper's Fig. 5):") -> list[str]:
    """The finest run's frame pictures, copied beside the report (``caption``: the line above
    them, {label} the run's)."""
    fdir = spec.outdir(ctx.runs) / "frames"
    pngs = sorted(fdir.glob("frame_*.png")) if fdir.is_dir() else []
    if not pngs:
        return []
    sdir = ctx.out / f"{case}_frames"
    sdir.mkdir(exist_ok=True)
    md = [caption.format(label=spec.label), ""]
    for p in pngs:
        shutil.copy(p, sdir / p.name)
        md.append(f"![]({sdir.name}/{p.name})")
    return md + [""]


def elastic_obstacle(ctx: Context) -> list[str]:
    """The water column on an elastic obstacle against the mean of four published curves."""
    ctx.log("[elastic_obstacle]")
    specs = ctx.specs("elastic_obstacle", _spacings(ctx), extra=["run.frames_every=0.1"])
    md = ["### elastic_obstacle", ""]
    md += table_head("run", "status", "particles", "wall [s]", "RMS vs mean of 4 (t <= 0.7 s) [mm]", "peak error [mm]")
    curves = []
    for sp, s, pr in ctx.run_all(specs):
        if pr is not None:
            e = ref.obstacle_errors(pr["time"], pr["tip_x"])
            curves.append((sp.label, pr))
            md.append(f"| {sp.label} | {s.get('status')} | {s.get('fluid_particles')} | {s.get('wall_seconds', 0):.0f} | "
                      f"{mm(e['rms'])} | {mm(e['peak'])} |")
            if s.get("status") == "ok":
                ctx.work_precision.setdefault("elastic_obstacle", []).append((s.get("wall_seconds", 0), e["rms"]))
    if curves:
        md += ["", f"![elastic obstacle]({plots.plot_obstacle(curves, ctx.out)})", ""]
    return md


def long_gate(ctx: Context) -> list[str]:
    """The paper's own experiment: the time of the peak and the run-up along the gate."""
    ctx.log("[long_gate]")
    specs = ctx.specs("long_gate", _spacings(ctx), extra=["run.frames_every=0.04"])
    md = ["### long_gate (the paper's own experiment; rubber density assumed 1100 kg/m³)", ""]
    md += table_head("run", "status", "wall [s]", "t of peak tip x [s] (paper: ≈ 0.15)", "peak tip x [mm]",
                     "water run-up at the gate after the peak [mm]")
    curves = []
    for sp, s, pr in ctx.run_all(specs):
        if pr is not None:
            st = ref.long_gate_statements(pr["time"], pr["tip_x"], pr.get("level_at_gate"))
            curves.append((sp.label, pr))
            md.append(f"| {sp.label} | {s.get('status')} | {s.get('wall_seconds', 0):.0f} | {st['t_peak']:.3f} | "
                      f"{mm(st['peak_tip_x'])} | {mm(st.get('run_up', float('nan')))} |")
    if curves:
        png = plots.plot_series(curves, "tip_x", ctx.out, "long_gate_tip", "tip x [mm]", [(0.15, "paper: peak")])
        md += ["", f"![long gate]({png})", ""]
    return md


def work_precision(ctx: Context) -> list[str]:
    """Error against wall time of every run the sections before it measured."""
    ranks = ctx.args.ranks
    return [f"### Work-precision (error against wall time, {ranks} rank(s))", "",
            f"![work-precision]({plots.plot_work_precision(ctx.work_precision, ctx.out, ranks)})", ""]


SECTIONS = [antoci, elastic_obstacle, long_gate, work_precision]
