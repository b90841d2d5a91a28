"""The helicopter's tracking controller and the Monte Carlo of the full helicopter: the control-map
inverse against the forward force model, the batched and disturbed integrator step against the vehicle's
own step, the undisturbed closed loop against the nominal path, and the disturbed closed loop's position
covariance against the linear translational prediction."""

import numpy as np
import pytest

from dgmc_drake.geometry import Beacon
from dgmc_drake.lie import SE3
from dgmc_drake.planning import uncertainty as U
from dgmc_drake.vehicles import Helicopter
from dgmc_drake.vehicles.helicopter_control import HelicopterTracker, rotor_controls, rotor_wrench

HELI = Helicopter(mass=1.3, rotor_height=0.25, tail_arm=0.7, h=0.1)
DEEP = {"heights": np.full((2, 2), -100.0), "resolution": 400.0, "origin": np.array([-100.0, -200.0]), "base": -200.0}
"""A terrain far below everything: the Monte Carlo only samples, nothing collides."""


def _rotor_part(controls):
    """The rotor wrench from `Helicopter.body_force` at the identity (gravity removed): (T, M)."""
    F = HELI.body_force(np.eye(4), np.zeros(6), controls)[0] - np.array([0, 0, 0, 0, 0, -HELI.mass * HELI.gravity])
    return F[5], F[:3]


def test_control_map_inverse_against_body_force():
    rng = np.random.default_rng(0)
    controls = np.column_stack(
        [rng.uniform(2, 15, 50), rng.normal(0, 1, 50), rng.uniform(-1.2, 1.2, 50), rng.uniform(-1.2, 1.2, 50)]
    )
    T, M = rotor_wrench(HELI, controls)
    for k, u in enumerate(controls):
        t, m = _rotor_part(u)
        assert T[k] == pytest.approx(t, abs=1e-12) and M[k] == pytest.approx(m, abs=1e-12)
    assert np.abs(rotor_controls(HELI, T, M) - controls).max() < 1e-9
    # and the other way round: any (T > 0, M) is realised exactly
    thrust, moment = rng.uniform(1, 30, 50), rng.normal(0, 2, (50, 3))
    for t, m, u in zip(thrust, moment, rotor_controls(HELI, thrust, moment)):
        t_back, m_back = _rotor_part(u)
        assert abs(t_back - t) < 1e-9 and np.abs(m_back - m).max() < 1e-9


def test_batched_disturbed_step_matches_the_vehicle_step():
    rng = np.random.default_rng(1)
    m = 6
    g = SE3.cay(rng.normal(size=(m, 6)) * 0.5)
    nu = rng.normal(size=(m, 6))
    u = np.column_stack(
        [9.81 + rng.normal(size=m), 0.3 * rng.normal(size=m), 0.1 * rng.normal(size=m), 0.1 * rng.normal(size=m)]
    )
    w = rng.normal(size=(m, 3))
    g_next, nu_next = HELI.step_batch(g, nu, u, w)
    for k in range(m):
        state = np.concatenate([g[k].ravel(), nu[k]])
        x = HELI.step(state, u[k], external=HELI.world_force_model(w[k]))
        assert np.abs(x[:16] - g_next[k].ravel()).max() < 1e-12 and np.abs(x[16:] - nu_next[k]).max() < 1e-12
        assert not np.allclose(x, HELI.step(state, u[k]))  # the force does act
    # a vertical world force is a change of gravity (an independent check of the hook)
    lighter = Helicopter(mass=1.3, rotor_height=0.25, tail_arm=0.7, h=0.1, gravity=9.81 - 1.5)
    state = np.concatenate([g[0].ravel(), nu[0]])
    assert (
        np.abs(HELI.step(state, u[0], external=HELI.world_force_model([0, 0, 1.5])) - lighter.step(state, u[0])).max()
        < 1e-12
    )


def _maneuver():
    """The shipped library's hover → 3 m/s maneuver followed by 30 steps of 3 m/s forward flight, as
    configurations, node velocities and controls of the vehicle's own integrator."""
    from dgmc_drake.planning import HelicopterModel
    from dgmc_drake.planning.libraries import standard_library

    model = HelicopterModel()
    library = standard_library(model, progress=False)
    maneuver = next(p for p in library.primitives if p.name == "hover->forward_0")
    controls = np.vstack([maneuver.controls, np.tile(maneuver.controls[-1], (30, 1))])
    states = model.vehicle.simulate(maneuver.states[0], controls)
    return model.vehicle, states[:, :16].reshape(-1, 4, 4), states[:, 16:], controls


def test_undisturbed_closed_loop_reproduces_the_nominal_path():
    vehicle, G, V, controls = _maneuver()
    assert np.ptp(controls[:, 2]) > 0.1  # the feed-forward varies along the path
    quiet = U.UncertaintyModel(h=vehicle.h, force_sigma=0.0, initial_sigma=(0.0, 0.0))
    exact = [Beacon(np.array([5.0, 3.0, 1.0]), 1e6, 1e-12, 0.0)]
    mc = U.monte_carlo(
        quiet,
        exact,
        G,
        DEEP,
        np.zeros((1, 3)),
        4,
        keep_errors=True,
        dynamics="helicopter",
        vehicle=vehicle,
        velocities=V,
        controls=controls,
    )
    assert np.abs(mc.errors).max() < 1e-6
    # with a small start error the loop pulls back to the path (the feedback acts)
    nudged = U.UncertaintyModel(h=vehicle.h, force_sigma=0.0, initial_sigma=(0.3, 0.0))
    mc = U.monte_carlo(
        nudged,
        exact,
        G,
        DEEP,
        np.zeros((1, 3)),
        4,
        keep_errors=True,
        dynamics="helicopter",
        vehicle=vehicle,
        velocities=V,
        controls=controls,
    )
    start, end = np.linalg.norm(mc.errors[:, 0], axis=1), np.linalg.norm(mc.errors[:, -1], axis=1)
    assert np.all(start > 0.05) and np.all(end < 0.3 * start)


def _straight(K=150):
    vehicle = Helicopter(h=0.1)
    trim = vehicle.trim(np.array([3.0, 0.0, 0.0]), 0.0, model="discrete")
    controls = np.tile(trim.controls, (K, 1))
    states = vehicle.simulate(trim.state(0.0, (0.0, 0.0, 4.0)), controls)
    return vehicle, states[:, :16].reshape(-1, 4, 4), states[:, 16:], controls


def test_helicopter_monte_carlo_covariance_matches_the_linear_prediction():
    """Along a straight 3 m/s path with a beacon heard everywhere, at the program's default disturbance:
    the helicopter's sampled position variances against the translational model's with the same random
    numbers (the sampling noise cancels, what remains is the linearisation: the attitude loop's lag and
    the rotor's tilt force) and against the LQG prediction. Measured ratios of the variances about the
    runs' mean (helicopter / translational): horizontal 0.97–1.17, vertical 1.00–1.01; the tolerances
    are 0.9–1.25 and 3 %. The helicopter's mean height error is not zero (a second-order effect the
    linear model lacks): measured +0.06 … +0.10 m, a third of the vertical standard deviation; the bound
    is half of it. A slow attitude loop (ω_n = 4 rad/s) lags far more and fails the tolerance."""
    vehicle, G, V, controls = _straight()
    model = U.UncertaintyModel(h=vehicle.h, force_sigma=(0.7, 0.7, 0.35))
    beacons = [Beacon(np.array([20.0, 5.0, 1.0]), 1e6, 0.1, 0.02)]
    runs = 300
    common = (model, beacons, G, DEEP, np.zeros((1, 3)), runs)
    heli = U.monte_carlo(
        *common, seed=3, keep_errors=True, dynamics="helicopter", vehicle=vehicle, velocities=V, controls=controls
    )
    linear = U.monte_carlo(*common, seed=3, keep_errors=True)
    predicted = U.position_covariance(U.propagate(model, beacons, G[:, :3, 3]))

    def variances(mc):
        return mc.errors.var(axis=0)

    ratio = variances(heli) / variances(linear)
    knots = [20, 40, 80, 120, 150]
    assert np.all((ratio[knots, :2] > 0.9) & (ratio[knots, :2] < 1.25)), ratio[knots]
    assert np.all(np.abs(ratio[knots, 2] - 1) < 0.03), ratio[knots]
    assert np.all(np.abs(heli.errors[:, knots].mean(0)) < 0.5 * np.sqrt(variances(heli)[knots]))
    sampling = 4 * np.sqrt(2 / runs)  # relative standard error of a sample variance √(2/n), four of them
    against = variances(heli)[knots] / np.diagonal(predicted[knots], axis1=1, axis2=2)
    assert np.all((against > 1 - sampling) & (against < 1.25 * (1 + sampling))), against
    slow = U.monte_carlo(
        *common,
        seed=3,
        keep_errors=True,
        dynamics="helicopter",
        vehicle=vehicle,
        velocities=V,
        controls=controls,
        tracker=HelicopterTracker(vehicle, attitude_frequency=4.0, attitude_damping=0.9),
    )
    assert (variances(slow) / variances(linear))[knots, :2].max() > 1.25


def test_monte_carlo_checks_its_dynamics_arguments():
    vehicle, G, V, controls = _straight(K=5)
    model = U.UncertaintyModel(h=vehicle.h)
    with pytest.raises(ValueError, match="dynamics must be one of"):
        U.monte_carlo(model, [], G, DEEP, np.zeros((1, 3)), 2, dynamics="rigid")
    with pytest.raises(ValueError, match="needs the vehicle"):
        U.monte_carlo(model, [], G, DEEP, np.zeros((1, 3)), 2, dynamics="helicopter")
    with pytest.raises(ValueError, match="controls"):
        U.monte_carlo(
            model,
            [],
            G,
            DEEP,
            np.zeros((1, 3)),
            2,
            dynamics="helicopter",
            vehicle=vehicle,
            velocities=V,
            controls=controls[:-1],
        )
    with pytest.raises(ValueError, match="attitude_frequency"):
        HelicopterTracker(vehicle, attitude_frequency=0.0)
