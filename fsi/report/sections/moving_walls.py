"""``python -m fsi.report lifting_gate``: the dam break through a lifting gate onto an elastic
plate (cases/lifting_gate.toml, the set-up of Liao, Hu & Sueyoshi 2015): the plate's probes
against time at 4 and 2 mm, the gate's position, snapshots, wall times, and the same run on
1 and 2 ranks."""
from __future__ import annotations

import numpy as np

from fsi.report import plots
from fsi.report.markdown import table_head
from fsi.report.runner import CASES, Context, RunSpec
from fsi.report.sections.validation import _snapshots

HEADING = ["## Walls that move: dam break through a lifting gate onto an elastic plate", ""]
CASE = "lifting_gate"
PROBES = (("x_87_5mm", "87.5 mm"), ("x_65mm", "65 mm"), ("x_40mm", "40 mm"))
# plate elements (2 Q2 through the 4 mm thickness at 2 mm, about 3 mm along it)
PLATE_CELLS = {0.004: (1, 15), 0.002: (2, 30), 0.001: (4, 60)}


def add_options(p) -> None:
    p.add_argument("--gate-lift-spacings", default="4,2", help="spacings in mm of the lifting-gate runs (default 4,2)")


def _spec(ctx: Context, sp: float, ranks: int) -> RunSpec:
    nx, ny = PLATE_CELLS.get(round(sp, 6), PLATE_CELLS[0.002])
    ov = [f"fluid.spacing={sp}", f"structure.geometry.cells=[{nx}, {ny}]"]
    if ctx.args.end_time is not None:
        ov.append(f"run.end_time={ctx.args.end_time}")
    return RunSpec(CASE, f"dx{sp * 1e3:g}mm_{ranks}r", ov, ranks)


def _peak(t, u):
    """(peak displacement in mm, its time) of the largest |u|."""
    i = int(np.nanargmax(np.abs(u)))
    return u[i] * 1e3, t[i]


def lifting_gate(ctx: Context) -> list[str]:
    from fsi import case as fcase
    ctx.log(f"[{CASE}]")
    spacings = ctx.mm_list(ctx.args.gate_lift_spacings)
    specs = [_spec(ctx, sp, ctx.args.ranks) for sp in spacings]
    if ctx.args.ranks != 1:                                  # the coarsest again on one rank
        specs.append(_spec(ctx, spacings[0], 1))
    md = table_head("run", "status", "particles", "steps", "wall [s]", "max penetration [m]",
                    *(f"peak x at {h} [mm] (t [s])" for _, h in PROBES),
                    "energy: wall work / stored change / contact dissipated / viscosity + numerical [J/m]")
    curves, by_label = [], {}
    for sp, s, pr in ctx.run_all(specs):
        if pr is None:
            md.append(f"| {sp.label} | {s.get('status')} |" + " |" * 7)
            continue
        by_label[sp.label] = pr
        if sp.ranks == ctx.args.ranks:
            curves.append((sp.label, pr))
        peaks = [_peak(pr["time"], pr[k]) for k, _ in PROBES]
        en = s.get("energy", {})
        ew = (f"{en.get('wall_work', float('nan')):.3g} / {en.get('final', 0) - en.get('initial', 0):.3g} / "
              f"{en.get('contact_dissipated', float('nan')):.3g} / {en.get('other_dissipated', float('nan')):.3g}")
        md.append(f"| {sp.label} | {s.get('status')} | {s.get('fluid_particles')} | {s.get('steps')} | "
                  f"{s.get('wall_seconds', 0):.0f} | {s.get('max_penetration', float('nan')):.2g} | "
                  + " | ".join(f"{p:.2f} ({t:.3f})" for p, t in peaks) + f" | {ew} |")
    md.append("")
    one, many = (f"dx{spacings[0] * 1e3:g}mm_{r}r" for r in (1, ctx.args.ranks))
    if one in by_label and many in by_label and one != many:
        a, b = by_label[one], by_label[many]
        n = min(len(a["time"]), len(b["time"]))
        key = PROBES[0][0]
        m = int(np.argmax(np.abs(b[key][:n]))) + 1               # up to the first probe's peak
        diff = [max(float(np.max(np.abs(a[k][:j] - b[k][:j]))) for k, _ in PROBES) for j in (m, n)]
        scale = max(float(np.max(np.abs(b[k][:n]))) for k, _ in PROBES)
        md += [f"1 rank against {ctx.args.ranks} ranks at {spacings[0] * 1e3:g} mm: the plate probes differ by at "
               f"most {diff[0] * 1e3:.3g} mm up to the peak at {PROBES[0][1]} (t = {b['time'][m - 1]:.3f} s) and "
               f"{diff[1] * 1e3:.3g} mm over the whole run (largest displacement {scale * 1e3:.3g} mm).", ""]
    if curves:
        gate = fcase.load(str(CASES / f"{CASE}.toml")).walls[1].motion
        md += ["", f"![plate probes]({_plot(ctx, curves, gate)})", ""]
        finest = [sp for sp in specs if sp.ranks == ctx.args.ranks][-1]
        md += _snapshots(ctx, CASE, finest, "Snapshots every 0.05 s ({label}; the gate drawn where it is):")
    return md


def _plot(ctx: Context, curves, gate) -> str:
    plt = plots.pyplot()
    fig, axes = plt.subplots(1, len(PROBES) + 1, figsize=(15, 3.8), dpi=110)
    for ax, (key, h) in zip(axes, PROBES):
        for label, pr in curves:
            ax.plot(pr["time"], pr[key] * 1e3, lw=1.4, label=f"fsi {label}")
        ax.set_title(f"plate x displacement at {h}", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("[mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    ax = axes[-1]
    t = np.linspace(0.0, float(curves[0][1]["time"][-1]), 400)
    ax.plot(t, [gate.state(ti)[0][1] * 1e3 for ti in t], "k-", label="gate lift")
    for label, pr in curves:
        ax.plot(pr["time"], pr["level_reservoir"] * 1e3, lw=1.2, label=f"reservoir level {label}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[mm]")
    ax.set_title("the gate's lift and the reservoir", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return plots.save(fig, ctx.out, "lifting_gate_probes")


SECTIONS = [lifting_gate]
