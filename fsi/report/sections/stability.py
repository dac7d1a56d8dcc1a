"""``python -m fsi.report stability``: the stability envelope, one change at a time on the
Antoci set-up (stiffness, density ratio, thickness, impact speed, time step, elements,
integrator)."""
from __future__ import annotations

from fsi.report.markdown import table_head
from fsi.report.runner import GATE_CELLS, Context, RunSpec, cfl_step

HEADING: list[str] = []


def add_options(p) -> None:
    p.add_argument("--stability-end", default="0.2", help="end time of the stability runs [s]")


def stability_specs(ctx: Context, spacing: float, end_time: float) -> list[tuple[str, RunSpec]]:
    """One thing varied at a time on the Antoci set-up, each on one rank."""
    base = ctx.specs("antoci_gate", [spacing], ranks=1)[0].overrides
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
    for k in (1, 1.5, 2):
        variants.append((f"dt = {k:g}x CFL step ({k * dt_cfl:.3g} s)", [f"run.dt={k * dt_cfl:.6g}"]))
    variants += [("Q1 elements", ["structure.geometry.degree=1"]), ("Q2 elements", ["structure.geometry.degree=2"])]
    variants += [("Newmark", ["structure.integrator='newmark'"]), ("Wilson-theta", ["structure.integrator='wilson'"])]
    out = []
    for i, (label, ov) in enumerate(variants):
        # the dt variants and the faster (higher c0) impact take their step from the CFL condition
        spec_ov = (base_nodt if label.startswith(("dt =", "water column")) else base) + ov
        out.append((label, RunSpec("antoci_gate", f"stability_{i:02d}", spec_ov, 1)))
    return out


def stability(ctx: Context) -> list[str]:
    """Each variant's end, penetration, energy balance and Newton effort."""
    sp = float(ctx.args.study_spacing) * 1e-3
    md = ["## Stability envelope (Antoci set-up, one change at a time)", "",
          f"Spacing {sp * 1e3:g} mm, to t = {ctx.args.stability_end} s, 1 rank.", ""]
    md += table_head("variant", "ran to the end", "status / error", "max penetration [m]",
                     "energy: initial → final [J/m]", "damping dissipated [J/m]", "viscosity + numerical [J/m]",
                     "Newton its / step", "steps at the Newton cap", "wall [s]")
    for label, spec in stability_specs(ctx, sp, float(ctx.args.stability_end)):
        s = ctx.run(spec)
        en = s.get("energy", {})
        md.append(f"| {label} | {'yes' if s.get('status') == 'ok' else 'no'} | {s.get('status')} {s.get('error', '')} | "
                  f"{s.get('max_penetration', float('nan')):.2g} | "
                  f"{en.get('initial', float('nan')):.4g} → {en.get('final', float('nan')):.4g} | "
                  f"{en.get('damping_dissipated', float('nan')):.3g} | {en.get('other_dissipated', float('nan')):.3g} | "
                  f"{s.get('newton_iterations_per_step', float('nan')):.2f} | {s.get('newton_capped_steps', '—')} | "
                  f"{s.get('wall_seconds', 0):.0f} |")
    md.append("")
    return md


SECTIONS = [stability]
