"""The case's ``structure.newton_tol`` and ``structure.newton_max_iter`` act in a coupled run
(fsi.coupling.newton.StoppingTest): a looser tolerance takes fewer Newton iterations and
stops at a larger increment; a cap of one iteration caps the steps with contacts, which are
accepted, reported (StepReport.capped), counted (newton_capped_steps) and warned once."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from mpi4py import MPI

pytest.importorskip("dolfinx")
from support.scenes import IMPACT_PLATE  # noqa: E402

from fsi import case as fcase  # noqa: E402
from fsi.simulation import Simulation  # noqa: E402

STEPS = 40      # the block (1 mm above the plate at 1 m/s) is in the contact layer from step ~50 on


def _run(tmp_path, name, sets):
    path = tmp_path / f"{name}.toml"
    path.write_text(IMPACT_PLATE.replace("lower = [0.015, 0.0045]", "lower = [0.015, 0.0042]")
                    .replace("upper = [0.025, 0.0105]", "upper = [0.025, 0.0102]"))
    out = tmp_path / f"{name}_out"
    out.mkdir()
    sim = Simulation(fcase.load(str(path), sets), MPI.COMM_WORLD, str(out))
    sim.fluid.v[:, 1] = -1.0
    reports, increments = [], []
    solve = sim.coupler.newton.stop.increment_small

    def spy(du):                                  # the last increment of each step
        increments.append(du)
        return solve(du)
    sim.coupler.newton.stop.increment_small = spy
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(STEPS):
            n = len(increments)
            sim.step()
            reports.append((sim.coupler.report, increments[-1] if len(increments) > n else 0.0))
    return sim, reports, [str(w.message) for w in caught]


@pytest.mark.slow
def test_newton_tol_and_max_iter_act(tmp_path):
    sim, reps, _ = _run(tmp_path, "tight", ["structure.newton_tol=1e-9"])
    loose, reps_l, _ = _run(tmp_path, "loose", ["structure.newton_tol=1e-4"])
    capped, reps_c, msgs = _run(tmp_path, "capped", ["structure.newton_tol=1e-9", "structure.newton_max_iter=1"])
    contact = [i for i, (r, _) in enumerate(reps) if r.contacts > 0]
    assert len(contact) >= 10, "the block must reach the plate"
    its = sum(r.iterations for r, _ in reps)
    its_l = sum(r.iterations for r, _ in reps_l)
    assert its_l < its, (its_l, its)
    # the stopping increment of the contact steps follows the tolerance
    last = np.array([reps[i][1] for i in contact])
    last_l = np.array([reps_l[i][1] for i in contact])
    assert np.median(last_l) > 1e3 * np.median(last), (np.median(last_l), np.median(last))
    assert not any(r.capped for r, _ in reps) and sim.stats.newton_capped == 0
    # a cap of one: every contact step stops there, is accepted and counted; one warning
    n_capped = sum(r.capped for r, _ in reps_c)
    assert n_capped >= len(contact) // 2 and all(r.iterations <= 1 for r, _ in reps_c)
    assert capped.stats.newton_capped == n_capped == capped.coupler.totals.capped
    assert sum("iteration cap" in m for m in msgs) == 1, msgs
    assert capped.summary("ok", 1.0)["newton_capped_steps"] == n_capped
