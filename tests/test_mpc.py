"""DMOC model-predictive control (`DmocMpc`): its tracking cost against the vehicles' local coordinates, the
closed loop in a Simulator Diagram (the plan's first control applied at the instant measured, recovery from an
offset, a plan close to TVLQR's law near the nominal), the fallbacks (no plan yet, a failed solve, a late one)
checked against `Tvlqr` itself, and clear errors."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from dgmc_drake.control import DmocMpc, OrnsteinUhlenbeckForce, TangentLqr, Tvlqr
from dgmc_drake.control.mpc import _Memory
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.vehicles import Boat, Helicopter, RigidBody

H_BOAT = 0.1
Q_BOAT = np.r_[np.full(3, 10.0), np.ones(3)]
R_BOAT = 0.1 * np.ones(2)
BOUNDS = (np.full(2, -5.0), np.full(2, 5.0))


def _boat_station(horizon=8, steps=80, **options):
    """(boat, tracker, problem, mpc): station keeping at the origin, TVLQR along rest as the tracker."""
    boat = Boat(h=H_BOAT)
    tracker = Tvlqr(boat, boat.initial_state(), np.zeros((steps, 2)), Q_BOAT, R_BOAT, Qf=10 * np.diag(Q_BOAT))
    problem = DmocProblem(
        boat, horizon, (np.eye(3), np.zeros(3)), None, h=H_BOAT, effort_weight=0.0, control_bounds=BOUNDS
    )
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
    for vehicle, tracker in (
        (heli, TangentLqr(heli, hover.state(), hover.controls, np.ones(12), np.ones(4))),
        (boat_tracker.vehicle, boat_tracker),
    ):
        problem = DmocProblem(
            vehicle, 3, (vehicle.configuration(tracker.nominal(0)[0]), np.zeros(vehicle.group.dim)), None
        )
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
    assert (
        plan.N == problem.N and np.all(plan.controls >= BOUNDS[0] - 1e-9) and np.all(plan.controls <= BOUNDS[1] + 1e-9)
    )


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
    independently) over the plan's horizon, the tracker's after it, and the log says why."""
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
    problem.set_velocity_bounds(
        (np.array([-np.inf, 3.0, -np.inf]), np.array([np.inf, 4.0, np.inf]))
    )  # surge 3–4 m/s: infeasible
    failed, none, _ = mpc.plan_from(moved, H_BOAT, trajectory)
    assert none is None and not failed.used and failed.reason.startswith("solve failed")
    memory = _Memory(plan, False, trajectory, (good, failed), mpc._fallback(plan))
    independent = Tvlqr(boat, start, plan.controls, Q_BOAT, R_BOAT, Qf=tracker.cost_to_go(problem.N), start_time=0.0)
    for t, x in ((H_BOAT, moved), (3 * H_BOAT, boat.retract(moved, np.r_[0.05, 0, 0, 0.1, 0, 0]))):
        assert np.abs(mpc.control(memory, x, t) - np.clip(independent.control(x, t), *BOUNDS)).max() < 1e-9
    late = problem.N * H_BOAT  # past the plan's end: the tracker again
    assert np.abs(mpc.control(memory, moved, late) - np.clip(tracker.control(moved, late), *BOUNDS)).max() < 1e-12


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
        DmocMpc(
            DmocProblem(
                Boat(h=H_BOAT, damping=np.zeros((3, 3))), 5, (np.eye(3), np.zeros(3)), None, force_rule="nodal"
            ),
            tracker,
        )
    with pytest.raises(ValueError, match="estimate_disturbance needs period"):
        DmocMpc(problem, tracker, period=2 * H_BOAT, estimate_disturbance=True)
    body = RigidBody(h=H_BOAT)
    rest = TangentLqr(body, body.initial_state(), np.zeros(3), np.ones(6), np.ones(3))
    with pytest.raises(ValueError, match="estimate_disturbance needs a vehicle with a wind"):
        DmocMpc(DmocProblem(body, 5, (np.eye(3), np.zeros(3)), None), rest, estimate_disturbance=True)
    with pytest.raises(ValueError, match="measured state"):
        mpc.plan_from(np.full(12, np.nan), 0.0)
    off = boat.initial_state()
    off[0] += 1e-3
    with pytest.raises(ValueError, match="configuration"):
        mpc.plan_from(off, 0.0)


def test_the_closed_loop_benchmark_flies_all_three_and_writes_its_figures(tmp_path):
    """`dgmc bench closed-loop --quick`: one gust seed on the canyon's stored optimum and on the boat. Open loop hits
    the terrain; the unclipped TVLQR and the MPC keep clear along the whole path (the re-check at 20 samples per
    step), the MPC within its actuators' bounds and 0.2 m of the goal; the MPC's solves are logged with their
    disturbance estimates; the figures and the replay are written."""
    from dgmc_drake.cli import main
    from dgmc_drake.results import read_json

    out, plots, html = tmp_path / "closed.json", tmp_path / "plots", tmp_path / "replay.html"
    assert (
        main(
            [
                "bench",
                "closed-loop",
                "--quick",
                "--cases",
                "canyon",
                "boat",
                "--out",
                str(out),
                "--plots",
                str(plots),
                "--html",
                str(html),
            ]
        )
        == 0
    )
    record = read_json(out, "the benchmark's record")
    canyon, boat = record["canyon"], record["boat"]
    seed = canyon["seeds"][0]
    assert seed["open loop"]["collision"] or seed["open loop"]["lost"]
    for name in ("TVLQR unclipped", "MPC"):
        assert not seed[name]["lost"] and seed[name]["min_clearance_path_m"] > 0 and seed[name]["miss_m"] < 1.0, (
            name,
            seed[name],
        )
    assert seed["MPC"]["miss_m"] < 0.2 and seed["MPC"]["min_clearance_path_m"] > 0.8 * canyon["safety_distance"]
    assert seed["TVLQR unclipped"]["max_bound_excess"] > 0  # the linear law leaves the actuators' range
    assert len(seed["MPC"]["solve_times_s"]) == canyon["N"] and seed["MPC"]["fallbacks"] <= 3
    assert canyon["summary"]["MPC"]["solves"] == canyon["N"]
    assert boat["summary"]["TVLQR"]["max_miss_m"] < boat["summary"]["open loop"]["max_miss_m"]
    assert boat["summary"]["MPC"]["max_distance_m"] < boat["summary"]["open loop"]["max_distance_m"]
    assert set(record["targets"]) >= {"MPC: largest goal miss, m", "boat MPC: median solve / period"}
    assert sorted(p.name for p in plots.iterdir()) == [
        "closed_loop_boat.png",
        "closed_loop_clearance.png",
        "closed_loop_solve_times.png",
    ]
    assert html.stat().st_size > 10_000


def test_a_new_controller_on_the_same_problem_takes_its_costs_over():
    """One tracking cost per program: a second DmocMpc on the problem removes the first's costs (its plans are those
    of a controller on a fresh problem), and the first refuses to solve with a clear error."""
    boat, tracker, problem, first = _boat_station()
    start = boat.retract(boat.initial_state(), np.r_[0.2, 0.3, 0.1, np.zeros(3)])
    first.plan_from(boat.step(start, [1.0, -1.0]), 0.7)  # leaves its costs pointed elsewhere
    second = DmocMpc(problem, tracker)
    assert len(problem.prog.quadratic_costs()) == 2 * problem.N
    _, plan, _ = second.plan_from(start, 0.0)
    _, fresh, _ = _boat_station()[3].plan_from(start, 0.0)
    assert np.abs(plan.controls - fresh.controls).max() < 1e-9
    with pytest.raises(RuntimeError, match="taken over"):
        first.plan_from(start, 0.0)


def test_the_helicopters_wind_is_the_world_force_of_its_disturbance_input():
    """`Helicopter(wind=w)` steps as the windless helicopter under `world_force_model(w)` (two formulations of the
    same force), and `set_wind` changes the vehicle in place (and its parameters, so copies carry it)."""
    wind = np.array([0.4, -0.7, 0.2])
    still, windy = Helicopter(), Helicopter(wind=wind)
    state = still.retract(
        still.trim(np.zeros(3), 0.0, model="discrete").state(), np.r_[0.1, -0.2, 0.3, 0.5, 0.1, -0.4, np.zeros(6)]
    )
    control = np.array([9.0, 0.3, 0.05, -0.02])
    assert np.abs(windy.step(state, control) - still.step(state, control, still.world_force_model(wind))).max() < 1e-12
    still.set_wind(wind)
    assert np.abs(still.step(state, control) - windy.step(state, control)).max() == 0.0
    assert np.array_equal(Helicopter(**still.parameters()).wind, wind)
    with pytest.raises(ValueError, match="wind"):
        still.set_wind([0.0, np.nan, 0.0])


def test_the_disturbance_estimate_recovers_a_steady_gust_and_removes_the_offset():
    """A steady 1 N current on the boat (the ``disturbance`` input held constant): the estimate from one step equals
    it to 1e-3 N, and with it the MPC holds station to 2 cm where without it the proportional law leaves an offset
    of over 5 cm; the estimate leaves the model when a new controller takes the problem over."""
    from pydrake.systems.primitives import ConstantVectorSource

    current = np.array([1.0, 0.0])  # along the surge axis, which the thrusters act on
    finals = {}
    for estimate in (False, True):
        boat, tracker, problem, mpc = _boat_station(estimate_disturbance=estimate)
        builder = DiagramBuilder()
        plant = builder.AddSystem(Boat(h=H_BOAT))
        builder.AddSystem(mpc)
        builder.Connect(
            builder.AddSystem(ConstantVectorSource(current)).get_output_port(0), plant.GetInputPort("disturbance")
        )
        builder.Connect(plant.GetOutputPort("state"), mpc.GetInputPort("state"))
        builder.Connect(mpc.GetOutputPort("control"), plant.GetInputPort("control"))
        simulator = Simulator(builder.Build())
        plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()).SetDiscreteState(boat.initial_state())
        simulator.AdvanceTo(6.0)
        x = plant.GetMyContextFromRoot(simulator.get_context()).get_discrete_state_vector().CopyToVector()
        finals[estimate] = float(np.linalg.norm(x[[2, 5]]))
        solves = mpc.solves(mpc.GetMyContextFromRoot(simulator.get_context()))
        if estimate:
            assert solves[0].disturbance is None
            assert all(np.abs(np.array(s.disturbance) - current).max() < 1e-3 for s in solves[1:]), solves[
                1
            ].disturbance
            assert np.array_equal(problem.vehicle.wind, solves[-1].disturbance)
            DmocMpc(problem, tracker)
            assert np.array_equal(problem.vehicle.wind, np.zeros(2))
        else:
            assert all(s.disturbance is None for s in solves)
    assert finals[True] < 0.02 and finals[False] > 0.05, finals


def test_the_continuous_model_is_the_limit_of_the_integrator_and_drakes_fhlqr_runs_on_it():
    """`ContinuousVehicle`: Drake's error-controlled integrator on it (1e-10) against the helicopter's variational
    integrator at h = 2e-3 and 1e-3 over 0.4 s under a constant control: the gap is second order in h. It converts to
    AutoDiffXd, so Drake's `FiniteHorizonLinearQuadraticRegulator` runs on it; along a 1 s hover its gain pulls a
    position offset back (u_c rises for a helicopter below its hover)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.controllers import (
        FiniteHorizonLinearQuadraticRegulator,
        FiniteHorizonLinearQuadraticRegulatorOptions,
    )
    from pydrake.systems.framework import DiagramBuilder as Builder
    from pydrake.systems.primitives import ConstantVectorSource
    from pydrake.trajectories import PiecewisePolynomial

    from dgmc_drake.control.continuous import ContinuousVehicle

    heli = Helicopter()
    start = heli.retract(
        heli.trim(np.zeros(3), 0.0, model="discrete").state(),
        np.r_[0.1, -0.2, 0.05, 0.0, 0.0, 0.0, 0.3, -0.2, 0.1, 0.5, 0.2, -0.1],
    )
    control = np.array([10.2, 0.4, 0.05, -0.03])
    builder = Builder()
    plant = builder.AddSystem(ContinuousVehicle(heli))
    builder.Connect(builder.AddSystem(ConstantVectorSource(control)).get_output_port(0), plant.get_input_port(0))
    simulator = Simulator(builder.Build())
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()).SetContinuousState(start)
    simulator.AdvanceTo(0.4)
    reference = plant.GetMyContextFromRoot(simulator.get_context()).get_continuous_state_vector().CopyToVector()
    gaps = []
    for h in (2e-3, 1e-3):
        stepped = Helicopter(h=h).simulate(start, np.tile(control, (int(round(0.4 / h)), 1)))[-1]
        gaps.append(np.abs(stepped - reference).max())
    assert gaps[0] < 1e-3 and 3.0 < gaps[0] / gaps[1] < 5.0, gaps

    hover = heli.trim(np.zeros(3), 0.0, model="continuous")
    x0, u0 = hover.state(), hover.controls
    options = FiniteHorizonLinearQuadraticRegulatorOptions()
    options.x0 = PiecewisePolynomial(x0.reshape(-1, 1))
    options.u0 = PiecewisePolynomial(u0.reshape(-1, 1))
    options.Qf = np.eye(22)
    system = ContinuousVehicle(heli)
    result = FiniteHorizonLinearQuadraticRegulator(
        system, system.CreateDefaultContext(), 0.0, 1.0, np.eye(22), np.eye(4), options
    )
    below = x0.copy()
    below[11] -= 0.5  # half a metre low
    u = u0 - result.K.value(0.0) @ (below - x0)
    assert u[0] > u0[0] + 0.1


def test_the_programs_tracking_cost_is_the_lqr_cost_in_local_coordinates():
    """The tracking costs the controller puts in the program, evaluated by Drake at a point near the nominal, against
    Σ δ_jᵀ W_j δ_j + Σ (c_j − ū_j)ᵀ R (c_j − ū_j) with δ_j from the vehicle's own `local` (and the segment velocities
    against the nominal's): equal to third order in the offset (halving it divides the gap by about 8)."""
    boat, tracker, problem, mpc = _boat_station(horizon=4, steps=40)
    rng = np.random.default_rng(2)
    k = 3
    mpc.update_costs(k)
    directions = rng.normal(size=(problem.N, boat.tangent_size)), rng.normal(size=(problem.N, 2))
    gaps = []
    for scale in (1e-2, 5e-3):
        x = np.zeros(problem.prog.num_vars())
        expected = 0.0
        for j in range(1, problem.N + 1):
            reference = tracker.nominal(k + j)[0]
            state = boat.retract(reference, scale * directions[0][j - 1])
            velocity = mpc._segment_velocity(k + j - 1) + boat.velocity(state) - boat.velocity(reference)
            x[problem.prog.FindDecisionVariableIndices(problem.variables("g", j))] = (
                mpc._select.T @ boat.configuration(state).ravel()
            )
            x[problem.prog.FindDecisionVariableIndices(problem.velocity(j - 1))] = velocity
            W = tracker.cost_to_go(k + problem.N) if j == problem.N else tracker.weight(k + j)
            delta = np.concatenate([boat.local(state, reference)[:3], velocity - mpc._segment_velocity(k + j - 1)])
            expected += delta @ W @ delta
        for j in range(problem.N):
            du = scale * directions[1][j]
            x[problem.prog.FindDecisionVariableIndices(problem.control(j))] = tracker.nominal(k + j)[1] + du
            expected += du @ tracker.R @ du
        measured = float(np.sum(problem.prog.EvalBindings(mpc._knot_costs + mpc._control_costs, x)))
        gaps.append(abs(measured - expected))
        assert abs(measured - expected) < 1e-2 * expected, (measured, expected)
    assert gaps[1] < gaps[0] / 5, gaps


def test_a_failed_solve_in_the_loop_hands_over_to_tvlqr_along_the_last_plan():
    """In a Simulator: three good steps, then a bound that makes every solve infeasible. The plant's next state is its
    step under `Tvlqr` along the last good plan (built here from the plan the controller reports), and the log says
    why; the solve times include building that fallback."""
    boat, tracker, problem, mpc = _boat_station()
    builder = DiagramBuilder()
    plant = builder.AddSystem(Boat(h=H_BOAT))
    builder.AddSystem(mpc)
    builder.Connect(plant.GetOutputPort("state"), mpc.GetInputPort("state"))
    builder.Connect(mpc.GetOutputPort("control"), plant.GetInputPort("control"))
    simulator = Simulator(builder.Build())
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant_context.SetDiscreteState(boat.retract(boat.initial_state(), np.r_[0.2, 0.4, 0.1, np.zeros(3)]))
    simulator.AdvanceTo(3 * H_BOAT)
    mpc_context = mpc.GetMyContextFromRoot(simulator.get_context())
    last, last_time = mpc.plan(mpc_context), mpc.solves(mpc_context)[-1].time
    problem.set_velocity_bounds((np.array([-np.inf, 3.0, -np.inf]), np.array([np.inf, 4.0, np.inf])))  # surge 3–4 m/s
    x = plant_context.get_discrete_state_vector().CopyToVector()
    simulator.AdvanceTo(4 * H_BOAT)
    failed = mpc.solves(mpc_context)[-1]
    assert not failed.used and failed.reason.startswith("solve failed") and failed.time == pytest.approx(3 * H_BOAT)
    memory = mpc_context.get_abstract_state(0).get_value()
    plan = memory.plan
    independent = Tvlqr(
        boat, plan.state, plan.controls, Q_BOAT, R_BOAT, Qf=tracker.cost_to_go(2 + problem.N), start_time=last_time
    )
    expected = boat.step(x, np.clip(independent.control(x, 3 * H_BOAT), *BOUNDS))
    assert np.abs(plant_context.get_discrete_state_vector().CopyToVector() - expected).max() < 1e-12
    assert np.abs(independent.controls - last.controls).max() < 1e-12


def test_max_iterations_caps_a_solve_and_an_infeasible_stop_is_refused():
    """max_iterations=4 stops SNOPT at 4 major iterations; its point there violates the dynamics beyond the re-check's
    1e-6 (SQP iterates are feasible only near convergence), so the plan is refused and logged as such."""
    boat, tracker, problem, mpc = _boat_station(max_iterations=4)
    start = boat.retract(boat.initial_state(), np.r_[0.3, 0.8, -0.5, np.zeros(3)])
    entry, plan, _ = mpc.plan_from(start, 0.0)
    assert entry.iterations == 4 and "major iteration limit" in entry.status and not entry.success
    assert plan is None and not entry.used and entry.reason.startswith("solve failed: SNOPT info 32")


def test_a_planners_primitives_are_tracked_as_they_are():
    """A planner's path is the planning model's vehicle's own states and controls: `Tvlqr(model.vehicle, states[0],
    controls, …)` of a shipped helicopter maneuver has that maneuver as its nominal, to the last bit, so a `Plan`
    (primitives placed end to end) is a tracker, and a `DmocMpc` nominal, as it is."""
    from dgmc_drake.planning import HelicopterModel
    from dgmc_drake.planning.libraries import standard_library

    model = HelicopterModel()
    maneuver = next(p for p in standard_library(model, progress=False).primitives if p.kind != "trim")
    tracker = Tvlqr(model.vehicle, maneuver.states[0], maneuver.controls, np.ones(12), np.ones(4))
    assert np.abs(tracker.states - maneuver.states).max() < 1e-9
