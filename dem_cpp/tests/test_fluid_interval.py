"""The fluid loads' update interval (FluidSettings::update_interval, Engine.set_fluid(update_interval=k),
scenario key fluid.update_interval_s): the loads evaluated every k steps of a run and held in
between, each evaluation at the state predicted to the middle of the steps it serves.

What must hold: k = 1 is the exact computation (the default); the held loads converge to it at
second order in the interval (without the prediction the error would be first order, ratio 2
per halving); a run resumed from a snapshot at a run boundary repeats the uninterrupted run
bitwise; the interval is capped by the fluid modes' own step; bad settings are refused."""

import math

import numpy as np
import pytest

from floejam.dem import fluid_cases as fc
from floejam.dem import fluid_engine_cases as fe
from floejam.dem import scenario_model as sm

DT = 7.126e-4  # the contact-limited step of 3 m floes under the seed law at E = 1e7 Pa
R1, R2 = 1.0, 0.5  # the 3 m x 1 m floe
FIELDS = ("positions", "velocities", "orientations", "angular_momenta")


def bobbing(k: int, dt: float = DT, **fluid):
    """A 3 m floe dropped 5 cm, tilted 0.05 rad, at rest in a 0.3 m/s current, the fluid
    evaluated every k steps: every term on (buoyancy, drag, rotational drag, added mass,
    radiation damping), so the loads depend on position, orientation and both velocities."""
    return fe.floating_engine(R1, R2, 0.0, dz=0.05, dt=dt, velocity=0.3,
                              orientations=fc.tilt_quat(0.05, (0.0, 1.0, 0.0))[None, :],
                              update_interval=k, **fluid)


def trajectory(k: int, runs: int = 6, dt: float = DT / 2, **fluid) -> np.ndarray:
    """Position, velocity and orientation after each of `runs` runs of half a heave period (at
    half the contact step, so that the fluid modes' cap leaves k up to 28)."""
    eng = bobbing(k, dt, **fluid)
    assert k == 1 or eng.fluid_interval_used == 1  # before a run
    steps = int(round(0.5 * fe.heave_linear(R1, R2)["period_s"] / dt))
    out = []
    for _ in range(runs):
        eng.run(steps)
        out.append(np.r_[eng.positions[0], eng.velocities[0], eng.orientations[0]])
    assert eng.fluid_interval_used == k
    return np.array(out)


def test_default_is_every_step_and_settings_are_checked():
    eng = bobbing(1)
    assert fe.floating_engine(R1, R2, 0.0).fluid_settings()["update_interval"] == 1
    eng.set_fluid(update_interval=12)
    assert eng.fluid_settings()["update_interval"] == 12
    for bad in (0, -3, 10001, 2.5, True, "4"):
        with pytest.raises(ValueError, match="update_interval"):
            eng.set_fluid(update_interval=bad)
    assert eng.fluid_settings()["update_interval"] == 12


def test_held_loads_converge_at_second_order():
    exact = trajectory(1)
    err = {}
    for k in (4, 8, 16, 28):
        d = np.abs(trajectory(k) - exact).max(axis=0)
        err[k] = (d[2], d[3:6].max(), d[6:].max())  # heave, velocity, orientation
    for which in range(3):
        for k in (4, 8):
            ratio = err[2 * k][which] / err[k][which]
            # second order: 4 per doubling of k (the first order a plain hold would give: 2)
            assert 3.0 < ratio < 5.5, (which, k, ratio, err)
        # 16 to 28 steps: (28 / 16)^2 = 3.06
        assert 2.5 < err[28][which] / err[16][which] < 3.8, (which, err)
    # and small: at 28 steps (10 ms) the heave differs by under 1e-4 of the 5 cm drop
    assert err[28][0] < 5e-6, err


def test_plain_hold_would_be_first_order():
    """The same scene with only the position-dependent terms on (buoyancy, added mass): the
    prediction of the position and orientation alone makes it second order; with the
    velocity-dependent terms on, the predicted velocities do (previous test)."""
    exact = trajectory(1, drag=False, rotational_drag=False, radiation_damping=False)
    e8 = np.abs(trajectory(8, drag=False, rotational_drag=False, radiation_damping=False) - exact).max()
    e16 = np.abs(trajectory(16, drag=False, rotational_drag=False, radiation_damping=False) - exact).max()
    assert 3.0 < e16 / e8 < 5.5, (e8, e16)


def restored(snap: bytes, k: int, steps: int):
    """An engine restored from `snap`, its centerline, flow and fluid (interval k) set again as
    the DEM node does at every window (the snapshot carries none of them), run `steps` steps."""
    e = bobbing(1)
    e.restore(snap)
    e.set_centerline(np.array([[-fe.HALF_LENGTH_M, 0.0], [fe.HALF_LENGTH_M, 0.0]]))
    fe.set_uniform_flow(e, 0.0, fe.STEADY_T1_S, 0.0, 0.0, 0.3, 0.3)
    e.set_fluid(update_interval=k)
    e.run(steps)
    return e


def test_resume_from_snapshot_repeats_the_uninterrupted_run():
    """As the DEM node does at every window: the fluid set again (which the snapshot does not
    carry), then a run; the restored engine continues bitwise as the uninterrupted one."""
    a = bobbing(9)
    a.run(700)
    snap = a.snapshot()
    a.set_fluid(update_interval=9)
    a.run(500)
    b = restored(snap, 9, 500)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.fluid_interval_used == b.fluid_interval_used == 9
    # and the run did hold the loads: the exact computation ends elsewhere
    c = restored(snap, 1, 500)
    assert not np.array_equal(a.positions, c.positions)


def test_interval_capped_by_the_fluid_modes():
    """Holding the loads over a good part of the fluid modes' own stable step would make the
    heave unstable: the interval used is capped (5 % of that step), whatever is asked, and the
    cap scales with the step."""
    used = {}
    for dt in (DT, 2 * DT):
        for k in (1000, 10000):
            eng = bobbing(k, dt)
            eng.run(3)
            used[dt, k] = eng.fluid_interval_used
    assert used[DT, 1000] == used[DT, 10000] < 1000
    assert used[2 * DT, 1000] == used[2 * DT, 10000] in (used[DT, 1000] // 2, (used[DT, 1000] + 1) // 2)
    # and at the cap the heave stays close to the exact run's
    exact, capped = trajectory(1, dt=DT), trajectory(used[DT, 1000], dt=DT)
    assert np.abs(capped - exact)[:, 2].max() < 1e-5


def test_scenario_interval_in_steps():
    assert sm.fluid_update_steps(0.01, DT) == 14
    assert sm.fluid_update_steps(0.0, DT) == 1
    assert sm.fluid_update_steps(1e-4, DT) == 1
    assert sm.fluid_update_steps(0.01, 0.001) == 10  # exact multiples are not rounded down a step
    s = sm.engine_fluid_settings({"drag_convention": "standard", "update_interval_s": 0.01}, DT)
    assert s == {"drag_convention": "standard", "update_interval": 14}
    assert sm.fluid_switches({})["update_interval_s"] == sm.FLUID_UPDATE_INTERVAL_S
    with pytest.raises(sm.ScenarioInputError, match="update_interval_s"):
        sm.fluid_switches({"fluid": {"update_interval_s": -0.1}})
    assert math.isclose(sm.fluid_switches({"fluid": {"update_interval_s": 0}})["update_interval_s"], 0.0)
