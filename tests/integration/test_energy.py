"""The energy balance the stability study reports: on a structure alone, what is stored
plus what damping dissipated equals the work of the loads (Newmark average acceleration
conserves energy for a linear system; SVK at this amplitude is nearly linear): the residual
E(t) - E(0) - W(t) + D(t) within 5e-8 of the work."""
import numpy as np
import pytest

from conftest import CASES, run_fsi


@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_structure_energy_balance(tmp_path, zeta):
    out = tmp_path / "run"
    r = run_fsi([CASES / "cantilever_vibration.toml", "--out", out, "--set", "run.end_time=0.15",
                 "--set", "structure.geometry.cells=[2, 15]", "--set", f"structure.damping_ratio={zeta}",
                 "--set", "gravity.g=[0.0, 0.0]", "--set", "structure.newton_tol=1e-9"])
    assert r.returncode == 0, r.stderr
    names = (out / "energy.csv").read_text().splitlines()[0].split(",")
    e = {n: c for n, c in zip(names, np.loadtxt(out / "energy.csv", delimiter=",", skiprows=1).T)}
    stored = e["structure_kinetic"] + e["structure_elastic"] + e["structure_gravitational"]
    W, D = e["external_work"], e["damping_dissipated"]
    resid = stored - stored[0] - (W - W[0]) + (D - D[0])
    # the integrator's balance, so Newton converged to 1e-9, stated (at 1e-6 the residual is
    # Newton's: 4.4e-7 of the work at zeta 0); measured 5.5e-9 (zeta 0) and 1.2e-9 (zeta 5 %)
    # of the work: Newton's tolerance and the SVK nonlinearity (the trapezoidal rule conserves
    # energy exactly only when linear)
    assert np.abs(resid).max() < 5e-8 * np.abs(W).max(), np.abs(resid).max() / np.abs(W).max()
    if zeta == 0.0:
        assert np.all(D == 0.0)
    else:
        # damping takes 0.735 of the work over 2 periods at 5 % (measured): within 10 %
        assert 0.66 < D[-1] / W[-1] < 0.81, D[-1] / W[-1]
