"""DMOC model-predictive control (`DmocMpc`): its tracking cost against the vehicles' local coordinates, the
closed loop in a Simulator Diagram (the plan's first control applied at the instant measured, recovery from an
offset, a plan close to TVLQR's law near the nominal), the fallbacks (no plan yet, a failed solve, a late one)
checked against `Tvlqr` itself, and clear errors."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from dgmc_drake.control import DmocMpc, OrnsteinUhlenbeckForce, TangentLqr, Tvlqr
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.vehicles import Boat, Helicopter

H_BOAT = 0.1
Q_BOAT = np.r_[np.full(3, 10.0), np.ones(3)]
R_BOAT = 0.1 * np.ones(2)
BOUNDS = (np.full(2, -5.0), np.full(2, 5.0))


def _boat_station(horizon=8, steps=80, **options):
    """(boat, tracker, problem, mpc): station keeping at the origin, TVLQR along rest as the tracker."""
    boat = Boat(h=H_BOAT)
    tracker = Tvlqr(boat, boat.initial_state(), np.zeros((steps, 2)), Q_BOAT, R_BOAT, Qf=10 * np.diag(Q_BOAT))
    problem = DmocProblem(boat, horizon, (np.eye(3), np.zeros(3)), None, h=H_BOAT, effort_weight=0.0, control_bounds=BOUNDS)
    return boat, tracker, problem, DmocMpc(problem, tracker, **options)


def _fly(vehicle, controller, start, steps, gust=None):
    """The plant's states x_0..x_steps with ``controller`` closing the loop, and the controller's context."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(type(vehicle)(**vehicle.parameters()))
    builder.AddSystem(controller)
    if gust is not None:
        builder.Connect(builder.AddSystem(gust).get_output_port(0), plant.GetInputPort("disturbance"))
    builder.Connect(plant.GetOutputPort("state"), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("control"), plant.GetInputPort("control"))
    simulator = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    context.SetDiscreteState(start)
    states = [start]
    for k in range(1, steps + 1):
        simulator.AdvanceTo(k * vehicle.h)
        states.append(context.get_discrete_state_vector().CopyToVector())
    return np.array(states), controller.GetMyContextFromRoot(simulator.get_context())


def test_the_tracking_cost_is_the_local_error_to_first_order():
    """δ = L z − l of the cost against `local` at random states near a nominal (helicopter, boat): the error is
    second order in the offset (halving the offset quarters it)."""
    rng = np.random.default_rng(0)
    heli = Helicopter()
    hover = heli.trim(np.array([2.0, 0.0, 0.0]), 0.3, model="discrete")
    boat_tracker = _boat_station()[1]
    for vehicle, tracker in ((heli, TangentLqr(heli, hover.state(), hover.controls, np.ones(12), np.ones(4))),
                             (boat_tracker.vehicle, boat_tracker)):
        problem = DmocProblem(vehicle, 3, (vehicle.configuration(tracker.nominal(0)[0]), np.zeros(vehicle.group.dim)), None)
        mpc = DmocMpc(problem, tracker)
        for _ in range(5):
            reference = vehicle.retract(tracker.nominal(0)[0], rng.normal(size=vehicle.tangent_size))
            direction = rng.normal(size=vehicle.tangent_size)
            errors = []
            for scale in (1e-2, 5e-3):
                state = vehicle.retract(reference, scale * direction)
                g = vehicle.configuration(state).ravel()
                L, l = mpc._knot_terms(reference, vehicle.velocity(reference))
                free = mpc._select.T @ g
                delta = L @ np.concatenate([free, vehicle.velocity(state)]) - l
                errors.append(np.abs(delta - vehicle.local(state, reference)).max())
            assert errors[0] < 50 * 1e-4 and errors[1] < errors[0] / 3, errors


def test_the_first_control_is_applied_at_the_instant_measured_and_the_plan_recovers_an_offset():
    """From 0.8 m and 0.3 rad off station: the state after the first step is the boat's own step under the first
    solve's first control (Drake runs the MPC's update before the plant's at the same time), every solve is used,
    and after 6 s the boat is within 0.2 m of the station. TVLQR along rest leaves the 0.5 m of sway: the
    linearisation at rest cannot move the boat sideways; the nonlinear plan turns and drives."""
    boat, tracker, problem, mpc = _boat_station()
    start = boat.retract(boat.initial_state(), np.r_[0.3, 0.8, -0.5, np.zeros(3)])
    states, context = _fly(boat, mpc, start, 60)
    solves = mpc.solves(context)
    assert len(solves) == 60 and all(s.used and s.success for s in solves), [s.reason for s in solves if not s.used]
    assert solves[0].time == 0.0 and solves[1].time == pytest.approx(H_BOAT)
    _, first, _ = _boat_station()[3].plan_from(start, 0.0)  # the first solve again, by a fresh controller
    assert np.abs(states[1] - boat.step(start, first.controls[0])).max() < 1e-6
    assert np.abs(first.controls[0] - tracker.control(start, 0.0)).max() > 0.1  # not the fallback's control
    assert np.linalg.norm(states[-1][[2, 5]]) < 0.2
    tvlqr, _ = _fly(boat, tracker, start, 60)
    assert np.linalg.norm(tvlqr[-1][[2, 5]]) > 0.5  # sway is not controllable in the linearisation at rest
    plan = mpc.plan(context)
    assert plan.N == problem.N and np.all(plan.controls >= BOUNDS[0] - 1e-9) and np.all(plan.controls <= BOUNDS[1] + 1e-9)


def test_near_the_nominal_the_plan_is_the_tvlqr_law():
    """A small offset (1 cm, 0.01 rad): the MPC's first control agrees with TVLQR's u = ū − K δ on the same weights to
    5 % of the correction (measured 1 %: the costs match to second order, the velocity term to O(h), and the
    terminal weight is the cost-to-go, so even a horizon of 20 steps of the 200 gives the law)."""
    boat, tracker, problem, mpc = _boat_station(horizon=20, steps=200)
    start = boat.retract(boat.initial_state(), np.r_[0.01, 0.01, 0.0, np.zeros(3)])
    entry, plan, _ = mpc.plan_from(start, 0.0)
    assert entry.used and plan is not None
    law = tracker.control(start, 0.0)
    assert np.linalg.norm(plan.controls[0] - law) < 0.05 * np.linalg.norm(law), (plan.controls[0], law)


def test_without_a_good_plan_the_output_is_the_trackers_and_then_tvlqr_along_the_last_plan():
    """A deadline no solve meets: every plan is discarded as late and the closed loop is TVLQR's own, state for
    state. A solve that fails after a good one: the output is `Tvlqr` along the last good plan (built here
    independently), and the log says why."""
    boat, tracker, problem, mpc = _boat_station(deadline=1e-9)
    start = boat.retract(boat.initial_state(), np.r_[0.2, 0.3, 0.1, np.zeros(3)])
    states, context = _fly(boat, mpc, start, 5)
    assert all(s.deadline_missed and not s.used and s.reason.startswith("late") for s in mpc.solves(context))
    expected, _ = _fly(boat, tracker, start, 5)
    assert np.abs(states - expected).max() < 1e-12

    boat, tracker, problem, mpc = _boat_station()
    good, plan, trajectory = mpc.plan_from(start, 0.0)
    assert good.used
    moved = boat.step(start, plan.controls[0])
    problem.set_velocity_bounds((np.array([-np.inf, 3.0, -np.inf]), np.array([np.inf, 4.0, np.inf])))  # surge 3–4 m/s: infeasible
    failed, none, _ = mpc.plan_from(moved, H_BOAT, trajectory)
    assert none is None and not failed.used and failed.reason.startswith("solve failed")
    fallback = mpc._fallback(plan)
    independent = Tvlqr(boat, start, plan.controls, Q_BOAT, R_BOAT, Qf=tracker.cost_to_go(problem.N), start_time=0.0)
    for t, x in ((H_BOAT, moved), (3 * H_BOAT, boat.retract(moved, np.r_[0.05, 0, 0, 0.1, 0, 0]))):
        assert np.abs(fallback.control(boat, x, t) - independent.control(x, t)).max() < 1e-9


def test_gusts_through_the_disturbance_port_and_the_log():
    """The boat keeps station in a gusty current (σ = 1 N over 2 s) closed loop by the MPC: within 0.5 m of it
    throughout, each solve logged with its time, iterations and wall time."""
    boat, tracker, problem, mpc = _boat_station(horizon=8, steps=40)
    states, context = _fly(boat, mpc, boat.initial_state(), 40, OrnsteinUhlenbeckForce(2, 1.0, 2.0, H_BOAT, seed=1))
    assert np.linalg.norm(states[:, [2, 5]], axis=1).max() < 0.5
    solves = mpc.solves(context)
    assert [s.step for s in solves] == list(range(40))
    assert all(s.solve_time_s > 0 and s.iterations >= 0 and np.isfinite(s.cost) for s in solves)


def test_a_period_of_several_steps_applies_the_plan_over_it():
    """period = 2h: one solve per two steps, the plan's first two controls applied open loop between them."""
    boat, tracker, problem, mpc = _boat_station(period=2 * H_BOAT)
    start = boat.retract(boat.initial_state(), np.r_[0.1, 0.3, 0.0, np.zeros(3)])
    states, context = _fly(boat, mpc, start, 4)
    solves = mpc.solves(context)
    assert [s.step for s in solves] == [0, 2]
    _, plan, _ = mpc.plan_from(start, 0.0)
    assert np.abs(states[2] - boat.simulate(start, plan.controls[:2])[-1]).max() < 1e-6


def test_bad_input_is_a_clear_error():
    boat, tracker, problem, mpc = _boat_station()
    with pytest.raises(ValueError, match="period"):
        DmocMpc(problem, tracker, period=0.15)
    with pytest.raises(ValueError, match="period"):
        DmocMpc(problem, tracker, period=(problem.N + 1) * H_BOAT)
    with pytest.raises(ValueError, match="deadline"):
        DmocMpc(problem, tracker, deadline=0.0)
    with pytest.raises(ValueError, match="max_iterations"):
        DmocMpc(problem, tracker, max_iterations=0)
    with pytest.raises(ValueError, match="solver"):
        DmocMpc(problem, tracker, solver="cplex")
    with pytest.raises(TypeError, match="tracker"):
        DmocMpc(problem, object())
    with pytest.raises(ValueError, match="steps at"):
        DmocMpc(DmocProblem(boat, 5, (np.eye(3), np.zeros(3)), None, h=0.05), tracker)
    with pytest.raises(ValueError, match="midpoint"):
        DmocMpc(DmocProblem(boat, 5, (np.eye(3), np.zeros(3)), None, duration=(0.2, 1.0)), tracker)
    with pytest.raises(ValueError, match="midpoint"):
        DmocMpc(DmocProblem(Boat(h=H_BOAT, damping=np.zeros((3, 3))), 5, (np.eye(3), np.zeros(3)), None, force_rule="nodal"), tracker)
    with pytest.raises(ValueError, match="measured state"):
        mpc.plan_from(np.full(12, np.nan), 0.0)
    off = boat.initial_state()
    off[0] += 1e-3
    with pytest.raises(ValueError, match="configuration"):
        mpc.plan_from(off, 0.0)
