"""Issue 24's holes in the runner: a damaged or edited run folder on --resume, two runs
in one folder, repeated signals, a full disk, a run that ends at run.end_time.  Each
refusal is one ``fsi: error:`` line naming the folder and the file, exit code 2, no
traceback, and the folder left as it was."""
from __future__ import annotations

import json
import os
import shutil
import signal
import time

import numpy as np
import pytest

from conftest import CASES, run_fsi
from support import runs

# A coarse dam break (fluid only, 200 particles), a checkpoint every 5 steps (39 steps with the automatic step).
SETS = ["fluid.spacing=0.01", "run.end_time=0.01", "run.output_every=0.001", "run.frames_every=1.0",
        "run.checkpoint_every=5"]


def _listing(d):
    return sorted((str(p.relative_to(d)), p.stat().st_size, p.stat().st_mtime_ns) for p in d.rglob("*")
                  if p.name != ".fsi.lock")


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished coarse dam break (a checkpoint every 5 steps)."""
    out = tmp_path_factory.mktemp("runs") / "done"
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(SETS)])
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture
def killed(finished, tmp_path):
    """The folder a kill -9 after the last checkpoint leaves: the rows beyond the checkpoint
    written, summary.json the checkpoint's "running" one."""
    out = tmp_path / "killed"
    shutil.copytree(finished, out)
    s = json.loads((out / "summary.json").read_text())
    s["status"] = "running"
    (out / "summary.json").write_text(json.dumps(s))
    return out


def test_the_killed_folder_resumes(killed, finished):
    """The fixture itself: its resume is accepted and gives the uninterrupted run's rows."""
    r = run_fsi(["--resume", killed])
    assert r.returncode == 0, r.stderr
    assert (killed / "probes.csv").read_text() == (finished / "probes.csv").read_text()


def test_truncated_checkpoint_is_named(killed):
    f = killed / "checkpoint" / "rank0000.npz"
    with open(f, "r+b") as fh:
        fh.truncate(f.stat().st_size // 2)
    before = _listing(killed)
    line = runs.one_error_line(run_fsi(["--resume", killed]))
    assert "--resume" in line and str(f) in line and "damaged" in line, line
    assert _listing(killed) == before


def test_damaged_checkpoint_array_is_named(killed):
    """Bytes flipped inside an array (the zip's directory intact): its CRC fails on reading."""
    f = killed / "checkpoint" / "rank0000.npz"
    data = bytearray(f.read_bytes())
    k = data.find(b"fluid/x.npy")
    assert k > 0
    for i in range(k + 200, k + 260):
        data[i] ^= 0xFF
    f.write_bytes(bytes(data))
    line = runs.one_error_line(run_fsi(["--resume", killed]))
    assert str(f) in line and "damaged" in line, line


def test_checkpoint_missing_a_field_is_named(killed):
    """A checkpoint without the fluid's densities: refused naming the file and the field."""
    f = killed / "checkpoint" / "rank0000.npz"
    with np.load(f) as z:
        arrays = {k: z[k] for k in z.files if k != "fluid/rho"}
    np.savez(f, **arrays)
    line = runs.one_error_line(run_fsi(["--resume", killed]))
    assert str(f) in line and "fluid/rho" in line, line


def test_edited_case_is_refused(killed):
    """case.toml edited after the checkpoint (spacing 0.01 -> 0.008): refused, not run on with
    the checkpoint's particles."""
    case = killed / "case.toml"
    case.write_text(case.read_text().replace("spacing = 0.01\n", "spacing = 0.008\n"))
    before = _listing(killed)
    line = runs.one_error_line(run_fsi(["--resume", killed]))
    assert "case.toml was changed" in line and "--overwrite" in line, line
    assert _listing(killed) == before


@pytest.mark.parametrize("name", ["probes.csv", "energy.csv"])
def test_shortened_csv_is_refused(killed, name):
    f = killed / name
    with open(f, "r+b") as fh:
        fh.truncate(f.stat().st_size // 3)
    line = runs.one_error_line(run_fsi(["--resume", killed]))
    assert str(f) in line and "holds the rows up to the checkpoint" in line, line
    assert b"\0" not in f.read_bytes()


def test_deleted_probes_csv_is_refused(killed):
    (killed / "probes.csv").unlink()
    line = runs.one_error_line(run_fsi(["--resume", killed]))
    assert "probes.csv is missing" in line and "would be lost" in line, line
    assert not (killed / "probes.csv").exists()


def test_edited_probes_row_is_refused(killed):
    f = killed / "probes.csv"
    lines = f.read_text().splitlines(keepends=True)
    lines[3] = lines[3].replace("0.", "9.", 1)
    f.write_text("".join(lines))
    line = runs.one_error_line(run_fsi(["--resume", killed]))
    assert str(f) in line and "differ" in line, line


# ---------------------------------------------------------------- a kill inside a 2-rank checkpoint
@pytest.fixture(scope="module")
def finished2(tmp_path_factory):
    """The coarse dam break on 2 ranks, finished: each rank holds its last checkpoint and
    the one before (rankNNNN.prev.npz), 5 steps apart."""
    out = tmp_path_factory.mktemp("runs") / "done2"
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(SETS)], nprocs=2)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def _step(f):
    with np.load(f) as z:
        return json.loads(bytes(z["__meta__"]).decode())["steps"]


def _killed_in_checkpoint(finished2, tmp_path, keep_previous=True):
    """The folder a SIGKILL inside the last checkpoint's write leaves when rank 1 had written
    its file and rank 0 had not: rank 0's last checkpoint is the one before (and, with
    ``keep_previous``, each rank still holds that one's file)."""
    out = tmp_path / "killed2"
    shutil.copytree(finished2, out)
    ck = out / "checkpoint"
    shutil.copyfile(ck / "rank0000.prev.npz", ck / "rank0000.npz")
    if not keep_previous:
        for f in ck.glob("*.prev.npz"):
            f.unlink()
    s = json.loads((out / "summary.json").read_text())
    s["status"] = "running"
    (out / "summary.json").write_text(json.dumps(s))
    return out


@pytest.mark.mpi
def test_two_rank_checkpoints_of_different_steps_resume_from_the_common_one(finished2, tmp_path):
    """Rank 0's last checkpoint one generation behind rank 1's (a kill while the ranks wrote):
    the resume takes the step before, which both ranks hold, and ends with the uninterrupted run's
    rows (it would load two different steps and wait forever without the kept generation)."""
    out = _killed_in_checkpoint(finished2, tmp_path)
    r = run_fsi(["--resume", out], nprocs=2, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    s, ref = (json.loads((d / "summary.json").read_text()) for d in (out, finished2))
    assert s["status"] == "ok" and s["steps"] == ref["steps"]
    got, want = (np.loadtxt(d / "probes.csv", delimiter=",", skiprows=1) for d in (out, finished2))
    assert got.shape == want.shape
    assert np.allclose(got, want, rtol=1e-12, atol=0.0, equal_nan=True)


@pytest.mark.mpi
def test_two_rank_checkpoints_with_no_common_step_are_refused(finished2, tmp_path):
    """No step that both ranks hold: one line naming each rank's steps, the folder as it was."""
    out = _killed_in_checkpoint(finished2, tmp_path, keep_previous=False)
    s0, s1 = (_step(out / "checkpoint" / f"rank000{r}.npz") for r in (0, 1))
    assert s0 < s1
    before = _listing(out)
    line = runs.one_error_line(run_fsi(["--resume", out], nprocs=2, timeout=120))
    assert "checkpoints of one step on every rank" in line and f"rank 0: [{s0}]" in line \
        and f"rank 1: [{s1}]" in line, line
    assert _listing(out) == before


def test_failed_before_its_first_checkpoint_says_rerun(tmp_path):
    """A run that blows up before its first checkpoint: --resume says how to rerun it, and
    refusing its folder as --out does not suggest --resume."""
    out = tmp_path / "run"
    sets = SETS[:-1] + ["run.dt=1.2e-3", "run.end_time=0.5", "run.checkpoint_every=100000",
                        "run.checkpoint_seconds=1e9"]          # no checkpoint on the wall clock either
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(sets)])
    assert r.returncode == 1, r.stderr
    assert not (out / "checkpoint").exists()
    line = runs.one_error_line(run_fsi(["--resume", out]))
    assert "before its first checkpoint" in line and f"{out}/case.toml --out {out} --overwrite" in line, line
    line = runs.one_error_line(run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(sets)]))
    assert "--overwrite" in line and "--resume" not in line, line


def test_finished_run_as_out_does_not_suggest_resume(finished):
    line = runs.one_error_line(run_fsi([CASES / "dam_break.toml", "--out", finished, *runs.sets(SETS)]))
    assert "holds one (status ok" in line and "--overwrite" in line and "--resume" not in line, line


def test_killed_run_as_out_suggests_resume(killed):
    line = runs.one_error_line(run_fsi([CASES / "dam_break.toml", "--out", killed, *runs.sets(SETS)]))
    assert f"--resume {killed}" in line, line


# ---------------------------------------------------------------- two runs, one folder
LONG = SETS[:1] + ["run.end_time=5.0", "run.output_every=0.001", "run.frames_every=10.0"]


def test_second_run_into_a_busy_folder_is_refused_and_a_killed_run_leaves_no_lock(tmp_path):
    out = tmp_path / "run"
    a = runs.popen([CASES / "dam_break.toml", "--out", out, *runs.sets(LONG)])
    try:
        runs.wait_for(lambda: runs.rows(out) >= 3, a)
        before = (out / "case.toml").read_text()
        for nprocs in (1, 2):                          # under mpirun: every rank refuses
            r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(LONG), "--overwrite",
                         "--set", "run.dt=1e-4"], nprocs=nprocs)
            line = runs.one_error_line(r)
            assert "--out" in line and "in use by run" in line and str(a.pid) in line, line
        line = runs.one_error_line(run_fsi(["--resume", out]))
        assert "in use by run" in line, line
        assert (out / "case.toml").read_text() == before and a.poll() is None
    finally:
        a.send_signal(signal.SIGKILL)
        a.wait()
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(SETS[:1] + ["run.end_time=0.002"]),
                 "--overwrite"])
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["time"] == pytest.approx(0.002, rel=1e-12)


# ---------------------------------------------------------------- signals
def _assert_interrupted(out, r_code, stderr):
    assert r_code == 130, stderr[-2000:]
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted", s
    assert (out / "checkpoint" / "rank0000.npz").is_file()
    return s


def test_repeated_signals_while_stopping_are_ignored(tmp_path):
    """SIGINT, then SIGTERM and SIGINT in turn every 20 ms until the process has exited (while
    it stops, and on its way out after the stop): one clean stop (exit 130, a checkpoint, the
    summary, probes.png), then it resumes to the end."""
    out = tmp_path / "run"
    a = runs.popen([CASES / "dam_break.toml", "--out", out, *runs.sets(LONG)])
    runs.wait_for(lambda: runs.rows(out) >= 3, a)
    a.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 120
    k = 0
    while a.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
        try:
            a.send_signal((signal.SIGTERM, signal.SIGINT)[k % 2])
        except ProcessLookupError:
            break
        k += 1
    _, err = a.communicate(timeout=120)
    assert k >= 2, k                        # signals did arrive while it was stopping
    _assert_interrupted(out, a.returncode, err)
    assert (out / "probes.png").stat().st_size > 10_000


@pytest.mark.mpi
def test_signals_to_both_ranks_stop_a_two_rank_run_with_130(tmp_path):
    """What mpirun does on Ctrl-C (SIGTERM to every rank) followed by a second signal to
    each: both ranks stop at the same step with a checkpoint and exit 130 (so does mpirun)."""
    out = tmp_path / "run"
    a = runs.popen([CASES / "dam_break.toml", "--out", out, *runs.sets(LONG)], nprocs=2)
    try:
        runs.wait_for(lambda: runs.rows(out) >= 3, a)
        ranks = [p for p in runs.process_tree(a.pid)[1:] if "fsi.run" in open(f"/proc/{p}/cmdline").read()]
        assert len(ranks) == 2, ranks
        for sig in (signal.SIGTERM, signal.SIGINT):
            for p in ranks:
                os.kill(p, sig)
            time.sleep(0.2)
        _, err = a.communicate(timeout=120)
    finally:
        if a.poll() is None:
            a.kill()
    _assert_interrupted(out, a.returncode, err)
    assert (out / "checkpoint" / "rank0001.npz").is_file()
    assert (out / "probes.png").stat().st_size > 10_000


def test_signal_during_set_up_exits_130_and_leaves_nothing(tmp_path):
    """Ctrl-C while the solvers are being built: exit 130 with one line, no traceback, and
    the folder the run had created removed."""
    out = tmp_path / "run"
    a = runs.popen([CASES / "dam_break.toml", "--out", out, *runs.sets(SETS)])
    runs.wait_for(lambda: (out / ".fsi.lock").is_file(), a)
    a.send_signal(signal.SIGINT)
    _, err = a.communicate(timeout=120)
    if (out / "case.toml").exists():
        pytest.skip("the set-up ended before the signal (a quick machine)")
    assert a.returncode == 130, err
    assert "Traceback" not in err and "stopped before the run started" in err, err
    assert not out.exists()


# ---------------------------------------------------------------- the end of a run
def test_automatic_step_run_ends_at_end_time_with_a_shortened_last_step(tmp_path):
    """The dam break's automatic step (1.3e-4 s at 1 cm) does not divide 2 ms: the run stops
    at 0.002 s exactly (it ended at 0.00208 s, "104 %"), its last step shortened, the others
    the automatic step."""
    out = tmp_path / "run"
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(SETS[:1] + ["run.end_time=0.002",
                                                                            "run.output_every=0.001"])])
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["time"] == 0.002 and s["steps"] == int(np.ceil(0.002 / s["dt"])), s
    assert 0.002 / s["dt"] % 1 > 0.01                       # the step does not divide the run
    t = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1, ndmin=2)[:, 0]
    assert t[-1] == 0.002 and len(t) == 3, t
    assert "(100 %)" in r.stderr and "(10" not in r.stderr.replace("(100 %)", ""), r.stderr
    assert "s of 0.002 s" in r.stdout and "t = 0.002 s" in r.stdout, r.stdout


def test_given_step_is_made_uniform_to_end_at_end_time(tmp_path):
    """A structure run with run.dt = 3 ms to 10 ms: four uniform steps of 2.5 ms, ending at
    0.01 s (it took four of 3 ms to 0.012 s)."""
    out = tmp_path / "run"
    r = run_fsi([CASES / "cantilever_vibration.toml", "--out", out,
                 *runs.sets(["run.dt=0.003", "run.end_time=0.01", "run.output_every=0.005",
                         "structure.geometry.cells=[2, 10]"])])
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["time"] == 0.01 and s["steps"] == 4 and s["dt"] == pytest.approx(0.0025, rel=1e-12), s
    t = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1, ndmin=2)[:, 0]
    assert list(t) == pytest.approx([0.0, 0.005, 0.01], abs=1e-15), t


# ---------------------------------------------------------------- a full disk, a read-only folder
def test_full_disk_removes_temporary_files_and_writes_the_summary(tmp_path):
    """Files limited to 8 kB (RLIMIT_FSIZE: writes beyond fail with EFBIG, as on a full disk):
    the first frame (its picture) cannot be written; the run fails naming the folder, leaves
    no .tmp file and writes its summary (it ended in "OSError: [Errno 27] File too large" with
    no path and no summary.json).  The checkpoint's own case: test_write_failures_name_the_file."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (8000, 8000))
    out = tmp_path / "run"
    r = run_fsi([CASES / "dam_break.toml", "--out", out, *runs.sets(SETS)], preexec_fn=limit)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    assert [p.name for p in out.rglob("*.tmp")] == []
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and f"cannot write the frame files in {out / 'frames'}" in s["error"], s
    assert "File too large" in s["error"] and "fsi: run failed: cannot write" in r.stderr, s


class _Refusing:
    """A file whose writes fail as in a folder made read-only under the run (no path in the
    error: EPERM from the file system)."""

    def write(self, *_):
        raise PermissionError(1, "Operation not permitted")

    flush = write

    def close(self):
        pass


def test_write_failures_name_the_file(tmp_path, monkeypatch):
    from fsi.errors import RunFailure
    from fsi.output import checkpoint
    from fsi.output.probes import ProbeWriter
    w = ProbeWriter(str(tmp_path / "probes.csv"), ["a"])
    w.fh.close()
    w.fh = _Refusing()
    with pytest.raises(RunFailure, match=f"cannot write {tmp_path / 'probes.csv'}: Operation not permitted"):
        w.flush()
    w.close()                                            # after a failure: no second error

    def refuse(*a, **k):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(RunFailure, match=f"checkpoint {tmp_path / 'checkpoint' / 'rank0000.npz'}: "
                                         "Operation not permitted"):
        checkpoint.write(str(tmp_path), 0, {"t": 0.0}, {"fluid": {"x": np.zeros(3)}})
    assert os.listdir(tmp_path / "checkpoint") == []     # the temporary file removed
