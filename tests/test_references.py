"""Time-marching references: closed forms, invariants, NESC check case 2, Exudyn vs SciPy."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import NESC, scenario, solved

from statetime.models.rigid_body.analytic import closed_form

REFERENCES = ("scipy", "exudyn")
# Exudyn's RK44 at the bundled steps against SciPy DOP853 (rtol 1e-11). Measured on type200-3s
# (h = 5e-5 s, precession at about 1600 rad/s): height 1.4e-9 m, velocity 1.6e-9 m/s, rates
# 2.5e-6 rad/s; on the reduced-spin case all lower. Bounds: about 5x the measured values.
EXUDYN_VS_SCIPY = {"height": 1e-8, "velocity": 1e-8, "angular_rate": 1.5e-5}


@pytest.mark.parametrize("solver", REFERENCES)
def test_ballistic_pulses_closed_form(solver):
    sc, traj = scenario("ballistic-pulses"), solved("ballistic-pulses", solver)
    cf = closed_form(sc, traj.t, traj.side, gravity=True)
    assert np.abs(traj.x - cf.x).max() < 1e-10
    assert np.abs(traj.v - cf.v).max() < 1e-10
    assert np.abs(traj.dcm - cf.dcm).max() < 1e-10
    assert np.abs(traj.omega).max() < 1e-12


@pytest.mark.parametrize("solver", REFERENCES)
def test_torque_free_top_body_and_inertial_frame(solver):
    sc, traj = scenario("torque-free-top"), solved("torque-free-top", solver)
    cf = closed_form(sc, traj.t, traj.side, gravity=True)
    assert np.abs(traj.omega - cf.omega).max() < 1e-9  # despun (body-frame) rates
    assert np.abs(traj.dcm - cf.dcm).max() < 1e-10
    inertia = np.array(sc.craft.inertia)
    h_despun = inertia * traj.omega + np.array([inertia[0] * sc.craft.spin_rate, 0, 0])
    h_inertial = np.einsum("nij,nj->ni", traj.dcm, h_despun)
    assert np.abs(h_inertial - h_inertial[0]).max() < 1e-12 * np.linalg.norm(h_inertial[0]) * 1e3
    cone = np.arccos(np.einsum("ni,ni->n", traj.dcm[:, :, 0], h_inertial) / np.linalg.norm(h_inertial, axis=1))
    assert np.ptp(cone) < 1e-9 and cone[0] > 0.01  # d1 cones about the fixed H at a constant angle


@pytest.mark.parametrize("solver", (*REFERENCES, "statetime"))
def test_tumbling_brick_invariants(solver):
    sc, traj = scenario("tumbling-brick"), solved("tumbling-brick", solver)
    inertia = np.array(sc.craft.inertia)
    energy = 0.5 * np.sum(inertia * traj.omega**2, axis=1)
    h_inertial = np.einsum("nij,nj->ni", traj.dcm, inertia * traj.omega)
    assert np.ptp(energy) / energy[0] < 1e-9
    assert np.ptp(np.linalg.norm(h_inertial, axis=1)) / np.linalg.norm(h_inertial[0]) < 1e-9
    assert np.abs(h_inertial - h_inertial[0]).max() / np.linalg.norm(h_inertial[0]) < 2e-7


def read_nesc_rates(path):
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    names = [f"bodyAngularRateWrtEi_deg_s_{axis}" for axis in ("Roll", "Pitch", "Yaw")]
    t = np.array([float(r["time"]) for r in rows])
    return t, np.radians(np.array([[float(r[n]) for n in names] for r in rows]))


@pytest.mark.parametrize("solver", (*REFERENCES, "statetime"))
@pytest.mark.parametrize("sim", ("01", "04"))
def test_tumbling_brick_against_nesc(solver, sim):
    t_nesc, w_nesc = read_nesc_rates(NESC / f"Atmos_02_sim_{sim}.csv")
    traj = solved("tumbling-brick", solver)
    idx = np.abs(traj.t[None, :] - t_nesc[:, None]).argmin(axis=1)
    assert np.allclose(traj.t[idx], t_nesc, atol=1e-9)
    err = np.abs(traj.omega[idx] - w_nesc).max()
    # sims 01 and 04 agree with a tight Euler solution to about 3e-10 deg/s (their README)
    limit = {"scipy": 1e-10, "exudyn": 1e-10, "statetime": 1e-7}[solver]
    assert err < limit, f"{solver} vs NESC sim {sim}: {err:.3g} rad/s"


@pytest.mark.parametrize("name", ("type200-3s", "type200-reduced-spin"))
def test_exudyn_agrees_with_scipy(name):
    a, b = solved(name, "exudyn"), solved(name, "scipy")
    assert np.array_equal(a.t, b.t)
    assert np.abs(a.x[:, 0] - b.x[:, 0]).max() < EXUDYN_VS_SCIPY["height"]
    assert np.abs(a.v - b.v).max() < EXUDYN_VS_SCIPY["velocity"]
    assert np.abs(a.omega - b.omega).max() < EXUDYN_VS_SCIPY["angular_rate"]
    assert np.abs(a.drag - b.drag).max() < 1e-8 * np.abs(b.drag).max() + 1e-12


def test_sliding_references_agree():
    import dataclasses

    from statetime.solvers import get_solver

    sc = scenario("type200-reduced-spin")
    sc = sc.replace(aero=dataclasses.replace(sc.aero, linearization="sliding"))
    a, b = get_solver("exudyn").solve(sc, throw=True), get_solver("scipy").solve(sc, throw=True)
    assert np.abs(a.x - b.x).max() < 1e-8 and np.abs(a.omega - b.omega).max() < 1e-5
    exact = solved("type200-reduced-spin", "scipy")
    assert np.abs(b.x[:, 0] - exact.x[:, 0]).max() > 1e-6  # the linearisation does change the flight


@pytest.mark.parametrize(("integrator", "step", "bound"), [("DOPRI5", 1e-3, 1e-11), ("GeneralizedAlpha", 1e-5, 1e-8)])
def test_exudyn_other_integrators(integrator, step, bound):
    from statetime.solvers import get_solver

    sc = scenario("type200-reduced-spin")
    a = get_solver("exudyn").solve(sc, integrator=integrator, step=step, throw=True)
    b = solved("type200-reduced-spin", "scipy")
    assert a.info["settings"]["integrator"] == integrator
    assert np.abs(a.x - b.x).max() < bound  # measured 5.8e-13 (DOPRI5, rtol 1e-10), 2.1e-9 (implicit, h = 1e-5 s)


@pytest.mark.parametrize("method", ["BDF", "LSODA", "Radau", "RK45"])
def test_every_documented_scipy_method_converges_against_dop853(method):
    """The five methods the scenario key offers all run (BDF and LSODA keep no public first
    derivative, which the non-finite check read) and agree with DOP853 within their tolerance."""
    import statetime

    rtol = 1e-8
    reference = statetime.solve("type200-reduced-spin", "scipy", rtol=1e-12)
    flown = statetime.solve("type200-reduced-spin", "scipy", method=method, rtol=rtol)
    assert flown.ok, flown.message
    assert np.max(np.abs(flown.x[:, 0] - reference.x[:, 0])) <= 100 * rtol * max(1.0, np.max(np.abs(reference.x)))
