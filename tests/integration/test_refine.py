"""``python -m fsi.refine``: what it scales, its bad-input lines, and the whole pipeline on
finished levels (made here with synthetic probes u_h(t) = u*(t) + C(t) h^p: reused, never run);
the runs themselves: the slow tests at the end."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import CASES, REPO

ANTOCI = str(CASES / "antoci_gate.toml")


def refine(args, timeout=600):
    e = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "fsi.refine", *map(str, args)], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout, env=e)


# ---------------------------------------------------------------------------- the plan
def test_plan_scales_what_the_resolution_ties():
    """Antoci gate from 4 mm: the spacing halves, the cells follow the spacing from the case's
    1 mm pairing (4 x 30), rounded half up (the report's 1 x 8 / 2 x 15 / 4 x 30 gate meshes),
    the explicit dt keeps its Courant number; a value given by --set is level 0's."""
    from fsi.case import load
    from fsi.refine.plan import make_plan
    dt = load(ANTOCI).run.dt                        # the case's step at its 1 mm
    p = make_plan(ANTOCI, ["fluid.spacing=0.004"], 3, 2.0)
    t = dict(p.table())
    assert t.pop("run.dt") == pytest.approx([4 * dt, 2 * dt, dt], rel=1e-12)
    assert t == {"fluid.spacing": [0.004, 0.002, 0.001], "structure.geometry.cells": [[1, 8], [2, 15], [4, 30]]}
    p = make_plan(ANTOCI, ["fluid.spacing=0.004", "run.dt=3e-5"], 2, 2.0, keep=["structure.geometry.cells"])
    assert dict(p.table()) == {"fluid.spacing": [0.004, 0.002], "run.dt": [3e-05, 1.5e-05]}
    assert p.kept == ["structure.geometry.cells"]
    s = make_plan(str(CASES / "cantilever_vibration.toml"), [], 3, 2.0)      # a structure alone
    assert dict(s.table()) == {"structure.geometry.cells": [[4, 30], [8, 60], [16, 120]],
                               "run.dt": [0.00074, 0.00037, 0.000185]}
    assert s.levels[0].spacing / s.levels[1].spacing == pytest.approx(2.0, rel=1e-14)
    d = make_plan(str(CASES / "dam_break.toml"), [], 2, 1.5)                 # fluid alone, automatic dt
    assert dict(d.table())["fluid.spacing"] == pytest.approx([0.0025, 0.0025 / 1.5], rel=1e-11)


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("extra, key", [
    (["--levels", "1"], "--levels"),
    (["--ratio", "1"], "--ratio"),
    (["--ratio", "0.5"], "--ratio"),
    (["--set", f'structure.geometry.mesh="{REPO / "meshes" / "antoci_gate.geo"}"'], "structure.geometry.mesh"),
    (["--target", "1e-4", "--probe", "tip_z"], "--probe"),
    (["--target", "1e-4", "--probe", "tip_x", "--budget", "0.5"], "--budget"),
    (["--keep", "fluid.spacing"], "--keep"),
    (["--compare", REPO / "cases"], "--compare"),
    (["--set", "fluid.spacing=-1"], "fluid.spacing"),
])
def test_bad_input_one_line_exit_2(tmp_path, extra, key):
    """Each: exit code 2, one line 'fsi: error: KEY = ...', no traceback, nothing written."""
    out = tmp_path / "r"
    p = refine([ANTOCI, "--out", out, "--set", "run.end_time=0.002", *extra])   # tiny, should a check fail
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1 and lines[0].startswith(f"fsi: error: {key}"), p.stderr
    assert "Traceback" not in p.stderr and not out.exists()


def test_structure_from_a_mesh_file_cannot_be_refined(tmp_path):
    """A structure alone from a mesh file has nothing fsi.refine can divide: exit 2."""
    geo = REPO / "meshes" / "antoci_gate.geo"
    p = refine([CASES / "cantilever_static.toml", "--out", tmp_path / "r", "--set", f'structure.geometry.mesh="{geo}"'])
    assert p.returncode == 2 and p.stderr.startswith("fsi: error: structure.geometry.mesh"), p.stderr


# ---------------------------------------------------------------------------- finished levels
P, H0 = 1.3, 0.004


def _u_star(t):
    return 0.04 * np.sin(np.pi * t / 0.4) ** 2


def _C(t):
    return 3.0 * (0.5 + np.cos(9 * t))


def _fake_levels(out, levels=3, sets=("fluid.spacing=0.004",)):
    """Level folders as fsi.run leaves them (case.toml of the level's case, probes.csv,
    summary.json status ok), tip_x = u*(t) + C(t) h^P, the other probes smooth in h too."""
    from fsi.case import apply_overrides, read_case, validate
    from fsi.refine.plan import make_plan
    from fsi.run import write_case
    plan = make_plan(ANTOCI, list(sets), levels, 2.0)
    for k, lv in enumerate(plan.levels):
        case = validate(apply_overrides(read_case(ANTOCI), list(sets) + lv.overrides), source=ANTOCI)
        d = out / f"level_{k}"
        d.mkdir(parents=True)
        write_case(str(d / "case.toml"), case)
        t = np.round(np.arange(0, 0.4 + 1e-9, 0.001), 6)
        h = lv.spacing
        cols = {"tip_x": _u_star(t) + _C(t) * h ** P, "tip_y": 0.01 * t + 0.2 * h ** 2,
                "water_level": 0.14 - 0.1 * t + 0.5 * h, "load_x": 20 + 0 * t + 100 * h, "load_moment": 1 + t + h}
        names = [p.name for p in case.probes]
        rows = np.column_stack([t] + [cols[n] for n in names])
        np.savetxt(d / "probes.csv", rows, delimiter=",", header=",".join(["time"] + names), comments="", fmt="%.17g")
        (d / "summary.json").write_text(json.dumps({"status": "ok", "wall_seconds": 10.0 * 8 ** k, "time": 0.4}))
    return plan


def test_finished_levels_are_reused_and_give_the_order_and_limit(tmp_path):
    """Three finished levels: nothing is run (each 'reused'); the block and the four outputs;
    refine.json gives tip_x's RMS order P and the Richardson curve u*(t) to round-off, and the
    band of the finest holds u*(t) at every output time (--formal-order 2: P = 1.3 is used
    uncapped; with the default formal order 1 the band uses 1, as the second run shows)."""
    out = tmp_path / "r"
    _fake_levels(out)
    p = refine([ANTOCI, "--out", out, "--set", "fluid.spacing=0.004", "--formal-order", "2"])
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("reused") >= 3 and "fsi.refine: results in" in p.stdout, p.stdout
    for f in ("refine.json", "refine.md", "refine.png", "work_precision.png"):
        assert (out / f).is_file(), f
    doc = json.loads((out / "refine.json").read_text())
    c = doc["probes"]["tip_x"]["curve"]
    assert c["estimate"]["method"] == "richardson" and c["estimate"]["safety_factor"] == 1.25
    assert c["estimate"]["order"] == pytest.approx(P, rel=1e-9)
    t = np.array(c["time"])
    assert np.max(np.abs(np.array(c["extrapolated"]) - _u_star(t))) < 1e-13
    fine = np.array(c["levels"][-1])
    assert np.all(np.abs(fine - _u_star(t)) <= np.array(c["error_band"]) + 1e-16)
    assert doc["scaled"] == ["fluid.spacing", "structure.geometry.cells", "run.dt"]
    assert "tip_x" in (out / "refine.md").read_text() and "extreme" in p.stdout
    p = refine([ANTOCI, "--out", out, "--set", "fluid.spacing=0.004"])
    e = json.loads((out / "refine.json").read_text())["probes"]["tip_x"]["curve"]["estimate"]
    assert p.returncode == 0 and e["order_used"] == 1.0 and e["order"] == pytest.approx(P, rel=1e-9)


def test_compare_with_the_exact_curve(tmp_path):
    """--compare RUN: the band's coverage of a reference run's probe, here the exact u*(t):
    inside at every output time, and the Richardson curve on it to round-off."""
    out, ref = tmp_path / "r", tmp_path / "exact"
    _fake_levels(out)
    ref.mkdir()
    t = np.round(np.arange(0, 0.4 + 1e-9, 0.001), 6)
    np.savetxt(ref / "probes.csv", np.column_stack([t, _u_star(t)]), delimiter=",", header="time,tip_x", comments="",
               fmt="%.17g")
    p = refine([ANTOCI, "--out", out, "--set", "fluid.spacing=0.004", "--formal-order", "2", "--compare", ref])
    assert p.returncode == 0, p.stderr
    c = json.loads((out / "refine.json").read_text())["probes"]["tip_x"]["compare"]
    assert c["inside"] == c["times"] == t.size, c
    assert c["rms_richardson"] < 1e-14 and c["rms_finest"] > 1e-6
    assert "inside the band at 401 of 401" in p.stdout


def test_a_level_of_other_settings_is_refused(tmp_path):
    """A folder holding a run of other settings is not taken for a level: exit 2, one line."""
    out = tmp_path / "r"
    _fake_levels(out, levels=2)
    p = refine([ANTOCI, "--out", out, "--set", "fluid.spacing=0.004", "--set", "structure.youngs_modulus=12e6",
                "--levels", "2"])
    assert p.returncode == 2 and p.stderr.startswith("fsi: error: --out"), p.stderr
    assert "other settings" in p.stderr


def test_two_levels_use_the_formal_order_and_safety_3(tmp_path):
    """Two levels: GCI with the formal order (1 with a fluid) and Fs 3; the extreme's bar too."""
    out = tmp_path / "r"
    _fake_levels(out, levels=2)
    p = refine([ANTOCI, "--out", out, "--set", "fluid.spacing=0.004", "--levels", "2"])
    assert p.returncode == 0, p.stderr
    doc = json.loads((out / "refine.json").read_text())
    e = doc["probes"]["tip_x"]["curve"]["estimate"]
    assert e["method"] == "gci2" and e["safety_factor"] == 3.0 and e["order_used"] == 1.0
    lv = doc["probes"]["tip_x"]["curve"]["levels"]
    band = np.array(doc["probes"]["tip_x"]["curve"]["error_band"])
    local = 3.0 * np.abs(np.array(lv[1]) - np.array(lv[0])) / (2 - 1)
    assert np.allclose(band, np.maximum(local, np.sqrt(np.mean(local ** 2))), rtol=1e-12, atol=0)


def test_target_within_reach_stops_and_says_so(tmp_path):
    """--target above the estimated error: no level is run, the line says it is within."""
    out = tmp_path / "r"
    _fake_levels(out)
    p = refine([ANTOCI, "--out", out, "--set", "fluid.spacing=0.004", "--target", "1", "--probe", "tip_x"])
    assert p.returncode == 0 and "within the target" in p.stdout, p.stdout + p.stderr


def test_target_beyond_the_budget_says_which_budget(tmp_path):
    """--target below the estimate with a small budget: the prediction (spacing, wall time) from
    the observed order and the measured cost, no run, and the budget it would need."""
    out = tmp_path / "r"
    _fake_levels(out)
    p = refine([ANTOCI, "--out", out, "--set", "fluid.spacing=0.004", "--formal-order", "2", "--target", "1e-7", "--probe", "tip_x",
                "--budget", "5"])
    assert p.returncode == 0, p.stderr
    assert "needs a spacing of" in p.stdout and "it would need --budget" in p.stdout, p.stdout
    doc = json.loads((out / "refine.json").read_text())
    step = doc["target"]["steps"][0]
    # cost ~ h^-3 exactly in the fake walls (10 s x 8^k): the next level 640 s x 8
    assert step["predicted_wall"] == pytest.approx(640.0 * 8, rel=1e-9)
    err = doc["probes"]["tip_x"]["curve"]["error_rms_finest"]
    assert step["predicted_error"] == pytest.approx(err * 2 ** -P, rel=1e-9)
    assert step["predicted_spacing_for_target"] == pytest.approx(0.001 * (1e-7 / err) ** (1 / P), rel=1e-9)
    assert not (out / "level_3").exists()


def test_report_convergence_table_uses_the_same_estimate():
    """python -m fsi.report convergence's table is made from fsi.convergence.curve (no second
    implementation): its band line and Richardson column follow the estimate."""
    from fsi import convergence as conv
    from fsi.report.sections import convergence as section
    t = np.linspace(0.02, 0.4, 381)
    h = [0.004, 0.002, 0.001]
    sig = [_u_star(t) + _C(t) * x ** 0.9 for x in h]
    st = conv.curve(sig, h, section.FORMAL_ORDER, grid=t)
    rows = [(f"dx{x * 1e3:g}mm", {"status": "ok", "wall_seconds": 1.0}, 0.0, 0.0, 0.0) for x in h]
    md = "\n".join(section._study_table("t", rows, st, "x", "exp"))
    assert "Richardson with the observed order 0.90" in md and "Error band of the finest run" in md
    grow = conv.curve(sig[::-1], h, section.FORMAL_ORDER, grid=t)   # differences that grow
    assert "No error band" in "\n".join(section._study_table("t", rows, grow, "x", "exp"))


# ---------------------------------------------------------------------------- runs (slow)
def _euler_bernoulli_tip(case_path):
    """P L^3 / (3 E' I) of the static cantilever, from the case file (plane strain E' = E/(1-nu^2),
    I = t^3/12 per unit width, P = traction x t on the free edge)."""
    from fsi.case import load
    c = load(str(case_path))
    s, g = c.structure, c.structure.geometry
    t, L = g.upper[0] - g.lower[0], g.upper[1] - g.lower[1]
    EI = s.youngs_modulus / (1 - s.poisson_ratio ** 2) * t ** 3 / 12
    return s.loads[0].traction[0] * t * L ** 3 / (3 * EI)


@pytest.mark.slow
@pytest.mark.parametrize("sets", [["structure.geometry.cells=[1,8]"], ["structure.geometry.degree=1"]],
                         ids=["Q2_from_1x8", "Q1_from_4x30"])
def test_cantilever_band_holds_euler_bernoulli(tmp_path, sets):
    """Coverage: the static cantilever refined 3 times from a mesh whose discretisation error
    is well above the beam formula's own (Euler-Bernoulli is 0.1 % above the plane-strain 2-D
    limit: shear and the clamp): the finest level's band holds P L^3 / (3 E' I).
    Measured (docs in the note): Q2 1x8/2x16/4x32 1.3201 +- 0.0064 um, Q1 4x30/8x60/16x120
    1.311 +- 0.019 um, Euler-Bernoulli 1.3253 um."""
    case = CASES / "cantilever_static.toml"
    out = tmp_path / "r"
    args = [case, "--out", out, "--levels", "3"]
    for s in sets:
        args += ["--set", s]
    p = refine(args, timeout=1800)
    assert p.returncode == 0, p.stderr[-3000:]
    x = json.loads((out / "refine.json").read_text())["probes"]["tip_x"]["extreme"]["value"]
    exact = _euler_bernoulli_tip(case)
    print(p.stdout, f"Euler-Bernoulli {exact:.6e}")
    assert x["estimate"]["method"] == "richardson"
    assert abs(x["value"] - exact) <= x["error"]


@pytest.mark.slow
@pytest.mark.mpi
def test_antoci_smoke_interrupted_then_reused(tmp_path):
    """The done-when smoke at a short end time: two levels (4, 2 mm) on 2 ranks; interrupted
    (SIGINT) while level 1 runs, exit 130; run again: level 0 reused, level 1 resumed, the block
    and the four outputs."""
    import signal
    import time
    out = tmp_path / "r"
    args = [ANTOCI, "--levels", "2", "--set", "fluid.spacing=0.004", "--set", "run.end_time=0.03",
            "--set", "run.checkpoint_every=100", "--out", out, "--ranks", "2"]
    e = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "fsi.refine", *map(str, args)], cwd=REPO, env=e,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ck = out / "level_1" / "checkpoint"
    t0 = time.time()
    while not (ck.is_dir() and any(ck.iterdir())) and proc.poll() is None and time.time() - t0 < 1500:
        time.sleep(0.5)
    assert proc.poll() is None, "refine ended before level 1 wrote a checkpoint"
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    so, se = proc.communicate(timeout=600)
    assert proc.returncode == 130, so + se
    assert json.loads((out / "level_0" / "summary.json").read_text())["status"] == "ok"
    p = refine(args, timeout=1800)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "level 0" in p.stdout and "reused" in p.stdout.split("\n")[0], p.stdout
    assert "resume" in p.stdout.split("\n")[1], p.stdout
    for f in ("refine.json", "refine.md", "refine.png", "work_precision.png"):
        assert (out / f).is_file(), f
    assert "fsi.refine: results in" in p.stdout and "tip_x" in p.stdout


def test_report_family_study_on_synthetic_runs():
    """The report's family study (runs -> fsi.convergence.curve) on three synthetic runs:
    the observed order and the work-precision points against the Richardson curve."""
    from types import SimpleNamespace

    from fsi.report.sections import convergence as section
    h = [0.004, 0.002, 0.001]
    t = np.round(np.arange(0, 0.4 + 1e-9, 0.001), 6)

    class Ctx:
        args = SimpleNamespace(schemes="delta_sph,paper", others_finest="0")

        def run_all(self, specs):
            for sp, x in zip(specs, h):
                yield sp, {"status": "ok", "wall_seconds": 1.0 / x}, {"time": t, "tip_x": _u_star(t) + _C(t) * x ** 0.8}

    def family(ctx, case, spacings, scheme, extra=()):
        return [SimpleNamespace(label=f"dx{x * 1e3:g}mm") for x in spacings]

    orig = section.family
    section.family = family
    try:
        rows, st, curves, wp = section._family_study(Ctx(), "antoci_gate", h, "delta_sph", "tip_x", 0.3, (0.02, 0.4),
                                                     lambda pr: 0.0)
    finally:
        section.family = orig
    assert st.estimate.order == pytest.approx(0.8, rel=1e-9) and len(wp) == 3
    assert [w for w, _, _ in wp] == [250.0, 500.0, 1000.0] and wp[0][1] > wp[1][1] > wp[2][1] > 0
