"""PNG pictures of a run.

* ``snapshot_png``: particles coloured by pressure with the deformed structure (the
  paper's Fig. 5, 8, 13), written beside the ParaView frames; collective: every rank
  sends its particles to rank 0, which draws;
* ``probes_png``: ``probes.png``, every probe against time with its reference curves
  (rank 0, at the end of a run).
"""
from __future__ import annotations

import numpy as np


def _gather(comm, arr):
    parts = comm.gather(np.ascontiguousarray(arr), root=0)
    if comm.Get_rank() != 0:
        return None
    parts = [p for p in parts if p is not None and len(p)]
    return np.concatenate(parts) if parts else np.zeros((0,) + np.shape(arr)[1:])


def snapshot_png(sim, path: str, pressure_range: tuple[float, float] | None = None) -> None:
    comm = sim.comm
    x = p = None
    if sim.fluid is not None:
        x = _gather(comm, sim.fluid.x)
        p = _gather(comm, sim.fluid.p)
    outline = None
    if sim.structure is not None:
        surf = sim.structure.surface()
        outline = (np.asarray(surf.points), np.asarray(surf.segments))
    if comm.Get_rank() != 0:
        return
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    if x is not None and len(x):
        if pressure_range is None:
            rho0 = sim.case.fluid.density
            hmax = max(b.upper[1] - b.lower[1] for b in sim.case.fluid.blocks)
            g = float(np.hypot(*sim.case.gravity)) or 1.0
            pressure_range = (0.0, rho0 * g * hmax)
        s = max(0.5, 2e4 / max(len(x), 1) * 0.3)
        sc = ax.scatter(x[:, 0], x[:, 1], c=p, s=s, cmap="viridis", vmin=pressure_range[0],
                        vmax=pressure_range[1], linewidths=0, rasterized=True)
        fig.colorbar(sc, ax=ax, label="pressure [Pa]", shrink=0.8)
    from fsi.motion import wall_points
    for pts in wall_points(sim.case.walls, sim.t):             # moving walls where they are now
        ax.plot(pts[:, 0], pts[:, 1], "k-", lw=1.5)
    if outline is not None:
        pts, seg = outline
        for a, b in seg:
            ax.plot(pts[[a, b], 0], pts[[a, b], 1], "r-", lw=1.2)
    ax.set_aspect("equal")
    ax.set_title(f"t = {sim.t:.3f} s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


QUANTITY_LABELS = {"displacement": "displacement [m]", "velocity": "velocity [m/s]",
                   "water_level": "water level [m]", "pressure": "pressure [Pa]",
                   "surge_front": "surge front x [m]", "fluid_force": "fluid force [N/m]", "fluid_moment": "fluid moment [N m/m]"}


def probes_png(case, probes_csv: str, path: str) -> None:
    """Each probe against time, one panel per quantity, with the probe's reference curves
    (``probe.reference``, drawn as markers and labelled by file name)."""
    import os

    from fsi.output.probes import read_probes
    from fsi.report.reference import read_curve
    names, data = read_probes(probes_csv)
    quantities = list(dict.fromkeys(p.quantity for p in case.probes))
    if not quantities or data.shape[0] == 0:
        return
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(quantities), 1, figsize=(7, 2.6 * len(quantities)), dpi=100,
                             sharex=True, squeeze=False)
    t = data[:, 0]
    for ax, q in zip(axes[:, 0], quantities):
        for p in (p for p in case.probes if p.quantity == q):
            line, = ax.plot(t, data[:, names.index(p.name)], lw=1.4, label=p.name)
            for ref in p.reference:
                tr, vr = read_curve(ref)
                ax.plot(tr, vr, "o", mfc="none", ms=4, color=line.get_color(),
                        label=f"{p.name}: {os.path.basename(ref)}")
        ax.set_ylabel(QUANTITY_LABELS[q])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("load factor" if case.run.analysis == "static" else "t [s]")
    fig.suptitle(os.path.basename(case.source) if case.source else "probes", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
