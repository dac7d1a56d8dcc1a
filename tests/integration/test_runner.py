"""The runner's contract: outputs, checkpoint and resume (even after SIGKILL), Ctrl-C,
failures caught within a step, and "a section a scene lacks costs nothing"."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import CASES, REPO, run_fsi
from support import runs

# A coarse dam break (fluid only): 800 particles, ~0.7 s of numba work per 1000 steps.
FLUID_SET = ["fluid.spacing=0.005", "run.end_time=0.12", "run.output_every=0.004",
             "run.frames_every=1.0"]
# The Antoci gate alone, released from a sudden tip load: a few ms per step.
STRUCT_SET = ["run.end_time=0.06", "structure.geometry.cells=[2, 10]"]
# The coupled Antoci gate at 4 mm (875 particles), 2500 steps, with the load probes (long
# enough that the kill lands before the end on a quiet machine).
COUPLED_SET = ["fluid.spacing=0.004", "run.dt=4e-5", "structure.geometry.cells=[1,8]",
               "run.end_time=0.1", "run.output_every=0.002"]


def _probes(path):
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize("kind", ["fluid", "structure", pytest.param("coupled", marks=pytest.mark.slow)])
def test_resume_after_sigkill_matches_uninterrupted_run(tmp_path, kind):
    case, sets = {"fluid": (CASES / "dam_break.toml", FLUID_SET + ["run.checkpoint_every=100"]),
                  "structure": (CASES / "cantilever_vibration.toml", STRUCT_SET + ["run.checkpoint_every=10"]),
                  "coupled": (CASES / "antoci_gate.toml", COUPLED_SET + ["run.checkpoint_every=130"])}[kind]
    full = tmp_path / "full"
    r = run_fsi([case, "--out", full, *runs.sets(sets)])
    assert r.returncode == 0, r.stderr
    ref = _probes(full / "probes.csv")

    cut = tmp_path / "cut"
    proc = runs.popen([case, "--out", cut, *runs.sets(sets)])
    runs.kill_after_checkpoint(proc, cut, 1, len(ref) // 3, timeout=240)
    partial = _probes(cut / "probes.csv")
    assert len(partial) < len(ref), "the run finished before it was killed"
    r = run_fsi(["--resume", cut])
    summary = (cut / "summary.json").read_text() if (cut / "summary.json").is_file() else "no summary.json"
    assert r.returncode == 0, f"stderr: {r.stderr!r}\nstdout: {r.stdout!r}\nsummary: {summary}"
    got = _probes(cut / "probes.csv")
    assert got.shape == ref.shape
    # the same arithmetic in the same order: equal to round-off (1e-9 relative to the signal).
    # Coupled, to what the coupled Newton leaves (1e-8 of the force scale per step): the
    # resumed run factorises its tangent afresh and the refresh policy is timed, so its
    # iterates differ, and the SPH carries the difference on; measured over 2500 steps
    # 2-4e-7 on the load probes, 1e-8 on the tip (two uninterrupted runs differ the same
    # way: 2e-7).  The checkpoints (every 130 steps) fall between output rows (every 50), so
    # the load probes' running integral is part of the state: a resume that drops it is off
    # by 2.5e-3 / 7e-3 (measured).
    assert np.array_equal(np.isnan(got), np.isnan(ref))       # e.g. a water level over dry floor
    got, ref = np.nan_to_num(got), np.nan_to_num(ref)
    scale = np.abs(ref).max(axis=0) + 1e-300
    assert np.max(np.abs(got - ref) / scale) < (1e-5 if kind == "coupled" else 1e-9)
    s = json.loads((cut / "summary.json").read_text())
    assert s["status"] == "ok" and s["steps"] == json.loads((full / "summary.json").read_text())["steps"]


def test_ctrl_c_stops_cleanly_with_a_checkpoint_and_resumes(tmp_path):
    out = tmp_path / "run"
    sets = [x for x in FLUID_SET if not x.startswith("run.end_time")] + ["run.checkpoint_every=100000",
                                                                          "run.end_time=0.6"]
    proc = runs.popen([CASES / "dam_break.toml", "--out", out, *runs.sets(sets)])
    t0 = time.time()
    while not (out / "probes.csv").is_file() or (out / "probes.csv").read_text().count("\n") < 5:
        assert time.time() - t0 < 240 and proc.poll() is None, "run did not start"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    assert proc.returncode == 130
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and "resume" in s["error"]
    assert (out / "checkpoint" / "rank0000.npz").is_file()
    r = run_fsi(["--resume", out])
    assert r.returncode == 0, r.stderr
    t = _probes(out / "probes.csv")[:, 0]
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(0.6, abs=1e-4)   # no row twice, none lost
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"


def test_blow_up_is_caught_within_a_step_and_keeps_outputs(tmp_path):
    out = tmp_path / "run"
    # 8x the stable time step: the fluid explodes; the speed bound (c0) catches it.
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(FLUID_SET + ["run.dt=1.2e-3", "run.end_time=0.5"])])
    assert r.returncode == 1, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed"
    assert ("above the bound" in s["error"] or "NaN" in s["error"]) and "t =" in s["error"]
    assert "run failed" in r.stderr
    assert (out / "probes.csv").is_file() and (out / "case.toml").is_file()
    assert s["steps"] < 400            # stopped soon after it went wrong, not at the end


SCRIPT = """
import sys
from fsi.run import main
code = main(sys.argv[1:])
mods = sorted(m for m in sys.modules if m.split('.')[0] in ('dolfinx', 'ufl', 'petsc4py', 'numba')
              or m.startswith('fsi.sph') or m.startswith('fsi.coupling') or m.startswith('fsi.structure'))
print('MODULES', ' '.join(mods))
sys.exit(code)
"""


def _modules(tmp_path, case, sets):
    p = tmp_path / "probe_imports.py"
    p.write_text(SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    r = subprocess.run([sys.executable, str(p), str(case), "--out", str(tmp_path / "o"), *runs.sets(sets)],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("MODULES")][0]
    return set(line.split()[1:])


def test_structure_only_run_imports_no_sph(tmp_path):
    """The structure alone steps through the coupled step's Newton with no contact rows
    (fsi.coupling.structure_step, newton): of the coupling only those, no SPH, no numba."""
    mods = _modules(tmp_path, CASES / "cantilever_vibration.toml", ["run.end_time=0.005"])
    assert not any(m.startswith("fsi.sph") for m in mods), mods
    allowed = ("fsi.coupling", "fsi.coupling.structure_step", "fsi.coupling.newton", "fsi.coupling.friction",
               "fsi.coupling.factor", "fsi.coupling.rows", "fsi.coupling.solution")
    assert not [m for m in mods if m.startswith("fsi.coupling") and m not in allowed], mods
    assert not any(m.split(".")[0] == "numba" for m in mods), mods


def test_fluid_only_run_imports_no_dolfinx_nor_petsc(tmp_path):
    mods = _modules(tmp_path, CASES / "dam_break.toml", FLUID_SET[:1] + ["run.end_time=0.002"])
    assert not any(m.split(".")[0] in ("dolfinx", "ufl", "petsc4py") for m in mods), mods
    assert not any(m.startswith(("fsi.structure", "fsi.coupling")) for m in mods), mods


def test_outputs_follow_the_contract(tmp_path):
    out = tmp_path / "run"
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(FLUID_SET[:1] + ["run.end_time=0.02"])])
    assert r.returncode == 0, r.stderr
    header = (out / "probes.csv").read_text().splitlines()[0]
    assert header == "time,level_column,level_mid,p_floor,front"
    s = json.loads((out / "summary.json").read_text())
    for key in ("status", "steps", "wall_seconds", "fluid_particles", "structure_dofs", "ranks",
                "max_penetration", "momentum_imbalance", "sph_seconds", "structure_seconds",
                "coupling_seconds"):
        assert key in s, key
    assert s["status"] == "ok" and s["fluid_particles"] == 800 and s["structure_dofs"] == 0
    import tomllib
    again = tomllib.loads((out / "case.toml").read_text())
    assert again["fluid"]["spacing"] == 0.005       # the case as run, override applied
    assert (out / "probes.png").stat().st_size > 10_000   # every run draws its probes


def test_two_rank_coupled_checkpoint_summary_is_collective(tmp_path):
    """Regression: a checkpoint's 'running' summary asked for the structure's natural
    frequencies on rank 0 only (uncached when zeta = 0): a collective on one rank, a hang."""
    out = tmp_path / "run"
    r = run_fsi([CASES / "elastic_obstacle.toml", "--out", out, *runs.sets(
        ["fluid.spacing=0.008", "structure.geometry.cells=[1, 8]", "run.end_time=0.02",
         "run.checkpoint_every=50", "structure.damping_ratio=0.0"])], nprocs=2, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["ranks"] == 2 and len(s["natural_frequencies_hz"]) == 2


# ---------------------------------------------------------------- the command line's holes
def test_out_that_cannot_be_created_is_refused(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    r = run_fsi([CASES / "dam_break.toml", "--out", blocker / "run", *runs.sets(FLUID_SET[:1])])
    line = runs.one_error_line(r)
    assert "--out" in line and "can be created" in line and "is a file" in line, line
    r = run_fsi([CASES / "dam_break.toml", "--out", blocker, *runs.sets(FLUID_SET[:1])])
    assert "a folder" in runs.one_error_line(r)


def test_out_holding_a_run_is_refused_without_overwrite_and_resume_of_a_finished_run_says_so(tmp_path):
    out = tmp_path / "run"
    sets = runs.sets(FLUID_SET[:1] + ["run.end_time=0.004", "run.checkpoint_every=1"])
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *sets])
    assert r.returncode == 0, r.stderr
    before = (out / "probes.csv").read_text()
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *sets, "--set", "fluid.spacing=0.01"])
    line = runs.one_error_line(r)
    assert "holds one (status ok" in line and "--overwrite" in line, line
    assert (out / "probes.csv").read_text() == before                      # the earlier run is kept
    r = run_fsi(["--resume", out])
    line = runs.one_error_line(r)
    assert "it finished" in line and "status ok" in line, line
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *sets, "--set", "fluid.spacing=0.01", "--overwrite"])
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["fluid_particles"] == 200   # the new run


def test_quiet_first_run_ends_with_an_answer_and_a_picture(tmp_path):
    """A structure-only run with an empty form cache, not on a terminal: no compiler logs,
    no ResourceWarning, a progress line per tenth of the simulated time, and an end block
    with the status, the wall time, each probe's extreme and the folder; probes.png written."""
    out = tmp_path / "run"
    env = {"XDG_CACHE_HOME": str(tmp_path / "cache"), "HOME": str(tmp_path)}
    r = run_fsi([CASES / "cantilever_vibration.toml", "--out", out, *runs.sets(STRUCT_SET)], env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "cache" / "fenics").is_dir()                    # the forms were compiled afresh
    text = r.stdout + r.stderr
    assert "INFO" not in text and "gcc" not in text and "unclosed" not in text, text[:3000]
    progress = [ln for ln in r.stderr.splitlines() if ln.startswith("fsi: t = ")]
    assert 9 <= len(progress) <= 11, r.stderr
    assert progress[-1].endswith("ETA 00:00:00"), progress[-1]        # the last step passes 0.06 s
    lines = r.stdout.splitlines()
    assert lines[0].startswith("fsi: ok: t = ") and "s of 0.06 s" in lines[0], r.stdout
    assert any(ln.startswith("fsi: wall ") and "time loop" in ln for ln in lines), r.stdout
    assert any(ln.split()[:1] == ["tip_x"] and " at t = " in ln for ln in lines), r.stdout
    assert lines[-1].startswith(f"fsi: results in {out}/"), r.stdout
    assert len(text.splitlines()) <= 25, text
    assert (out / "probes.png").stat().st_size > 10_000


def test_every_frame_file_a_run_writes_opens_in_meshio(tmp_path):
    """A coupled run with frames: each particle .vtu and each structure .xdmf reads back in
    meshio with the run's fields; fluid.pvd lists every .vtu with its time."""
    import meshio
    out = tmp_path / "run"
    r = run_fsi([CASES / "antoci_gate.toml", "--out", out, *runs.sets(
        COUPLED_SET[:3] + ["run.end_time=0.004", "run.frames_every=0.002"])])
    assert r.returncode == 0, r.stderr[-2000:]
    frames = out / "frames"
    vtus, xdmfs = sorted(frames.glob("*.vtu")), sorted(frames.glob("*.xdmf"))
    assert len(vtus) == len(xdmfs) == 3, sorted(p.name for p in frames.iterdir())
    n = json.loads((out / "summary.json").read_text())["fluid_particles"]
    for p in vtus:
        m = meshio.read(p)
        assert m.points.shape == (n, 3) and {"velocity", "pressure", "density"} <= set(m.point_data)
    pvd = (frames / "fluid.pvd").read_text()
    assert all(f'file="{p.name}"' in pvd for p in vtus) and 'timestep="0.004"' in pvd
    for k, p in enumerate(xdmfs):
        with meshio.xdmf.TimeSeriesReader(str(p)) as rd:
            pts, cells = rd.read_points_cells()
            t, point_data, _ = rd.read_data(0)
        assert len(pts) > 0 and cells and t == pytest.approx(0.002 * k, abs=1e-9)
        assert point_data["displacement"].shape[0] == len(pts)
    other = [p.name for p in frames.iterdir() if p.suffix not in (".vtu", ".xdmf", ".h5", ".pvd", ".png")]
    assert other == [], other
