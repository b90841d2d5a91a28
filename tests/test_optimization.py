"""DMOC direct method: every solution is re-checked independently of the optimiser.

The re-check is the vehicle's own integrator (`LieGroupIntegrator.step`, Newton on the momentum equation)
stepped from the start with the returned controls, and the LeafSystem in a Drake simulation with the
controls as a zero-order hold; the optimiser only ever sees its constraints.
"""

import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from vehicle_contract import check_force_structure

from dgmc_drake.lie import SE2, SO3
from dgmc_drake.optimization import (
    RESIMULATION_TOLERANCE,
    DiscreteUpdateProblem,
    DmocProblem,
    initial_guess,
    resample,
    resolutions,
    solve_with_refinement,
)
from dgmc_drake.optimization.initialization import fit_controls, kinematic_guess, matching_forces
from dgmc_drake.results import RESULT_KEYS
from dgmc_drake.vehicles import Boat, Car, Helicopter, PointMass, RigidBody

GOAL = SO3.exp(np.array([1.0, -0.5, 2.0]))


def so3_problem(N=16, map="cay", **kwargs):
    body = RigidBody(h=1.0 / N, map=map)
    return DmocProblem(body, N, start=(np.eye(3), np.zeros(3)), goal=(GOAL, np.zeros(3)), **kwargs)


def boat_goal():
    return np.array([[0.0, -1.0, 6.0], [1.0, 0.0, 8.0], [0.0, 0.0, 1.0]])


def boat_problem(N=16, map="cay", **kwargs):
    boat = Boat(wind=(0.5, -0.3), h=10.0 / N, map=map)
    kwargs.setdefault("control_bounds", (-10.0, 10.0))
    return DmocProblem(boat, N, start=(np.eye(3), np.zeros(3)), goal=(boat_goal(), np.zeros(3)), **kwargs)


def check_solution(problem, solution, tolerance=1e-6):
    """Success, re-simulated endpoint at the goal, cost equal to the recomputed cost."""
    assert solution.success, solution.status
    trajectory = solution.trajectory
    g, nu = trajectory.resimulate(problem.vehicle, problem.start[1])
    assert np.abs(g[-1] - problem.goal[0]).max() < tolerance
    assert np.abs(nu[-1] - problem.goal[1]).max() < tolerance
    # Re-simulated configurations along the way agree with the returned ones.
    assert np.abs(g - trajectory.g).max() < 10 * tolerance
    u = trajectory.controls[:, problem.input_indices]
    recomputed = trajectory.h / 2 * float(np.sum(problem.effort_weight * u**2))
    if problem.free_time:
        recomputed += problem.time_weight * trajectory.duration
    assert solution.cost == pytest.approx(recomputed, rel=1e-9, abs=1e-12)
    assert solution.max_constraint_violation <= 1e-6
    assert solution.iterations > 0 and solution.solve_time_s > 0


def test_the_resimulation_error_is_the_replayed_goal_miss():
    """`DmocProblem.resimulation_error` and `DiscreteTrajectory.endpoint_error` against the miss computed
    from `resimulate` by hand; a free goal entry is not compared."""
    problem = so3_problem()
    solution = problem.solve("snopt")
    g, nu = solution.trajectory.resimulate(problem.vehicle, problem.start[1])
    by_hand = max(np.abs(g[-1] - GOAL).max(), np.abs(nu[-1]).max())
    assert problem.resimulation_error(solution) == by_hand < RESIMULATION_TOLERANCE
    shifted = np.full(3, 0.25)
    assert solution.trajectory.endpoint_error(problem.vehicle, np.zeros(3), (GOAL, shifted)) == pytest.approx(
        np.abs(nu[-1] - shifted).max(), abs=0
    )
    assert solution.trajectory.endpoint_error(problem.vehicle, np.zeros(3), (None, shifted)) > 0.24
    assert solution.trajectory.endpoint_error(problem.vehicle, np.zeros(3), (None, None)) == 0.0
    with pytest.raises(ValueError, match=r"goal must be a \(configuration, velocity\) pair"):
        solution.trajectory.endpoint_error(problem.vehicle, np.zeros(3), GOAL)
    with pytest.raises(ValueError, match=r"goal velocity must have shape \(\.\.\., 3\), got shape \(2,\)"):
        solution.trajectory.endpoint_error(problem.vehicle, np.zeros(3), (GOAL, np.zeros(2)))


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
@pytest.mark.parametrize("map", ["cay", "exp"])
def test_so3_reorientation_both_solvers_and_maps(solver, map):
    problem = so3_problem(map=map)
    check_solution(problem, problem.solve(solver))


def test_so3_optimum_is_the_same_for_both_solvers():
    costs = [so3_problem().solve(solver).cost for solver in ("snopt", "ipopt")]
    assert costs[0] == pytest.approx(costs[1], rel=1e-6)


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_boat_with_wind(solver):
    problem = boat_problem()
    solution = problem.solve(solver)
    check_solution(problem, solution)
    assert np.all(np.abs(solution.trajectory.controls) <= 10.0 + 1e-6)


def test_exp_and_cay_optima_converge_to_each_other():
    # Both maps discretise the same continuous problem: their optima differ by O(h²).
    costs = {N: [so3_problem(N, map=m).solve("snopt").cost for m in ("cay", "exp")] for N in (8, 16)}
    gaps = [abs(a - b) for a, b in costs.values()]
    assert gaps[1] < gaps[0] / 3


def test_free_final_time_respects_its_bounds_and_trades_effort_for_time():
    body = RigidBody(h=0.05)
    make = lambda weight: DmocProblem(
        body,
        16,
        start=(np.eye(3), np.zeros(3)),
        goal=(GOAL, np.zeros(3)),
        duration=(0.5, 4.0),
        time_weight=weight,
        control_bounds=(-40, 40),
    )
    slow, fast = make(0.0), make(50.0)
    slow_solution, fast_solution = slow.solve("snopt"), fast.solve("snopt")
    check_solution(slow, slow_solution)
    check_solution(fast, fast_solution)
    assert slow_solution.trajectory.duration == pytest.approx(4.0, rel=1e-6)  # effort alone: take all the time
    assert 0.5 - 1e-9 <= fast_solution.trajectory.duration < 4.0


def test_free_goal_velocity_and_configuration():
    body = RigidBody(h=1 / 16)
    free_velocity = DmocProblem(body, 16, start=(np.eye(3), np.zeros(3)), goal=(GOAL, None))
    solution = free_velocity.solve("snopt")
    assert solution.success, solution.status
    g, _ = solution.trajectory.resimulate(body, np.zeros(3))
    assert np.abs(g[-1] - GOAL).max() < 1e-6
    # Arriving with any velocity is cheaper than arriving at rest.
    assert solution.cost < so3_problem().solve("snopt").cost
    # Nothing required at the end: zero effort is optimal.
    free = DmocProblem(body, 16, start=(np.eye(3), np.array([0.1, 0.0, 0.0])), goal=None)
    assert free.solve("snopt").cost == pytest.approx(0.0, abs=1e-10)


def test_underactuated_helicopter_hovers_to_a_nearby_point():
    heli = Helicopter(h=0.2)
    goal = np.eye(4)
    goal[:3, 3] = [1.0, 0.0, 0.5]
    problem = DmocProblem(
        heli,
        12,
        start=(np.eye(4), np.zeros(6)),
        goal=(goal, np.zeros(6)),
        control_bounds=([0, -5, -0.5, -0.5], [20, 5, 0.5, 0.5]),
    )
    solution = problem.solve("snopt")
    check_solution(problem, solution)
    record = problem.record(solution, "test")
    assert np.shape(record["controls"]) == (12, 2) and np.shape(record["control_parameters"]) == (12, 2)


def test_infeasible_requests_fail_cleanly():
    # Contradictory: zero torque allowed but the body must turn.
    stuck = so3_problem(control_bounds=(0.0, 0.0))
    for solver in ("snopt", "ipopt"):
        solution = stuck.solve(solver)
        assert not solution.success
        assert solution.status
        assert solution.max_constraint_violation > 1e-3
    # An unreachable free-time window: too little time with bounded torque.
    body = RigidBody(h=0.01)
    hurried = DmocProblem(
        body,
        12,
        start=(np.eye(3), np.zeros(3)),
        goal=(GOAL, np.zeros(3)),
        duration=(0.01, 0.02),
        control_bounds=(-1.0, 1.0),
    )
    solution = hurried.solve("snopt")
    assert not solution.success and "SNOPT" in solution.status


def test_bad_requests_raise_clear_errors():
    body = RigidBody()
    start, goal = (np.eye(3), np.zeros(3)), (GOAL, np.zeros(3))
    with pytest.raises(ValueError, match="N must be at least 2"):
        DmocProblem(body, 1, start, goal)
    with pytest.raises(ValueError, match="N"):
        DmocProblem(body, 2.5, start, goal)
    with pytest.raises(ValueError, match="h"):
        DmocProblem(body, 8, start, goal, h=0.0)
    with pytest.raises(ValueError, match="h"):
        DmocProblem(body, 8, start, goal, h=-1.0)
    with pytest.raises(ValueError, match="goal configuration"):
        DmocProblem(body, 8, start, (2 * np.eye(3), np.zeros(3)))
    with pytest.raises(ValueError, match="start"):
        DmocProblem(body, 8, (None, np.zeros(3)), goal)
    with pytest.raises(ValueError, match="control_bounds"):
        DmocProblem(body, 8, start, goal, control_bounds=(1.0, -1.0))
    with pytest.raises(ValueError, match="duration"):
        DmocProblem(body, 8, start, goal, duration=(2.0, 1.0))
    with pytest.raises(ValueError, match="force_rule"):
        DmocProblem(body, 8, start, goal, force_rule="trapezoid")
    with pytest.raises(ValueError, match="solver"):
        DmocProblem(body, 8, start, goal).solve("cplex")
    with pytest.raises(TypeError, match="Lie-group vehicle"):
        DmocProblem(object(), 8, start, goal)


@pytest.mark.parametrize("method", ["quadratic", "geodesic"])
@pytest.mark.parametrize("map", ["cay", "exp"])
def test_initial_guess_meets_the_boundary_conditions_and_the_dynamics(method, map):
    problem = so3_problem(N=12, map=map)
    guess = initial_guess(problem, method)
    g, nu = guess.resimulate(problem.vehicle, np.zeros(3))
    # The guess's kinematics hit the goal exactly; its controls re-simulate them up to the one
    # compatibility condition of the midpoint rule (small, not zero).
    assert np.abs(guess.g[-1] - GOAL).max() < 1e-9
    assert np.abs(g - guess.g).max() < 0.2
    # Without a goal velocity the node equations are square: the matching forces are exact.
    free = DmocProblem(problem.vehicle, 12, start=problem.start, goal=(GOAL, None))
    g_free, xi, h = kinematic_guess(free, method)
    F, residual = matching_forces(free, g_free, xi, h)
    assert residual < 1e-10
    exact = initial_guess(free, method)
    g_sim, _ = exact.resimulate(problem.vehicle, np.zeros(3))
    assert np.abs(g_sim - exact.g).max() < 1e-9


def test_guess_near_a_half_turn_is_regular():
    # cay⁻¹ of a half turn is singular; the guess goes through exp and small steps only.
    half_turn = SO3.exp(np.array([0.0, np.pi - 1e-6, 0.0]))
    body = RigidBody(h=1 / 16)
    problem = DmocProblem(body, 16, start=(np.eye(3), np.zeros(3)), goal=(half_turn, np.zeros(3)))
    guess = initial_guess(problem)
    assert np.all(np.isfinite(guess.xi)) and np.abs(guess.g[-1] - half_turn).max() < 1e-9
    check_solution(problem, problem.solve("snopt", initial_guess=guess))


def test_fit_controls_recovers_the_boat_thrusters():
    problem = boat_problem(N=4)
    boat = problem.vehicle
    g, xi, control = SE2.exp(np.array([0.3, 1.0, -2.0])), np.array([0.2, 1.0, 0.1]), np.array([1.5, -0.7])
    F = boat.body_force(g, xi, control)[0]
    assert np.abs(fit_controls(problem, g, xi, F) - control).max() < 1e-9


def test_resample_doubles_on_the_group():
    problem = so3_problem(N=8)
    solution = problem.solve("snopt")
    fine = resample(solution.trajectory, problem.group, problem.map, 16)
    assert fine.h == pytest.approx(solution.trajectory.h / 2)
    assert np.abs(fine.g[::2] - solution.trajectory.g).max() < 1e-12
    rebuilt = [fine.g[0]]
    for x in fine.xi:
        rebuilt.append(rebuilt[-1] @ SO3.cay(fine.h * x))
    # The solver's configurations are group elements to its feasibility tolerance only.
    assert np.abs(np.array(rebuilt) - fine.g).max() < 1e-8
    assert np.array_equal(fine.controls[::2], solution.trajectory.controls)


def test_refinement_reaches_the_same_optimum():
    assert resolutions(100, 8) == [13, 25, 50, 100]
    assert resolutions(16, 8) == [16]
    make = lambda n: so3_problem(N=n, duration=1.0)
    final, stages = solve_with_refinement(make, 40, coarsest=8, solver="snopt")
    assert [s.problem.N for s in stages] == [10, 20, 40]
    check_solution(final.problem, final)
    assert final.cost == pytest.approx(make(40).solve("snopt").cost, rel=1e-6)


def test_drake_trajectories_and_the_zero_order_hold_in_a_simulation():
    problem = so3_problem(N=16)
    solution = problem.solve("snopt")
    trajectory = solution.trajectory
    pose = trajectory.to_piecewise_pose(problem.vehicle)
    for k in (0, 7, 16):
        assert np.abs(pose.GetPose(trajectory.time[k]).rotation().matrix() - trajectory.g[k]).max() < 1e-9
    controls = trajectory.controls_piecewise()
    for k in range(16):
        assert (
            np.abs(controls.value(trajectory.time[k] + 0.3 * trajectory.h).ravel() - trajectory.controls[k]).max()
            < 1e-12
        )
    # The LeafSystem samples its control port at t_k and holds it: with the zero-order hold it lands on the goal.
    builder = DiagramBuilder()
    body = builder.AddSystem(RigidBody(h=trajectory.h))
    source = builder.AddSystem(TrajectorySource(controls))
    builder.Connect(source.get_output_port(), body.get_input_port(0))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(trajectory.duration)  # updates at t_0..t_{N−1}: the one at t_N is not yet taken
    state = body.GetMyContextFromRoot(simulator.get_context()).get_discrete_state_vector().CopyToVector()
    assert np.abs(body.configuration(state) - GOAL).max() < 1e-6
    assert np.abs(body.velocity(state)).max() < 1e-6


def test_user_costs_and_constraints_on_the_returned_program():
    problem = so3_problem(N=12)
    baseline = problem.solve("snopt")
    # A Drake user adds a bound on one velocity component and a running cost on ξ.
    tight = so3_problem(N=12)
    peak = np.abs(baseline.trajectory.xi[:, 2]).max()
    for k in range(12):
        tight.prog.AddBoundingBoxConstraint(-0.8 * peak, 0.8 * peak, tight.xi[k, 2])
    tight.add_running_cost(lambda g, xi, c: 0.01 * xi @ xi)
    solution = tight.solve("snopt")
    check_solution_cost_free(tight, solution)
    assert np.abs(solution.trajectory.xi[:, 2]).max() <= 0.8 * peak + 1e-6
    assert solution.cost > baseline.cost


def check_solution_cost_free(problem, solution):
    assert solution.success, solution.status
    g, nu = solution.trajectory.resimulate(problem.vehicle, problem.start[1])
    assert np.abs(g[-1] - problem.goal[0]).max() < 1e-6 and np.abs(nu[-1]).max() < 1e-6


def test_constraint_violation_is_evaluated_on_the_program():
    problem = so3_problem(N=8)
    guess = initial_guess(problem)
    guess.controls[3] += 1.0
    problem.set_initial_guess(guess)
    # A unit torque added on one segment breaks its two nodes' momentum balance by (h/2)·1.
    assert problem.max_constraint_violation(problem.prog.initial_guess()) == pytest.approx(problem.h / 2, rel=1e-6)


def test_record_follows_the_result_contract():
    problem = boat_problem(N=8)
    record = problem.record(problem.solve("snopt"), "boat-test")
    assert set(RESULT_KEYS) <= set(record)
    assert record["force_rule"] == "midpoint" and record["map"] == "cay" and record["group"] == "SE2"
    assert len(record["time"]) == 9 and np.shape(record["configurations"]) == (9, 9)
    assert np.shape(record["controls"]) == (8, 2)


# ---------------------------------------------------------------------- the nodal rule and Prop. 2
def nodal_problem(N=16, map="cay", goal=GOAL):
    body = RigidBody(h=1.0 / N, map=map)
    return DmocProblem(body, N, start=(np.eye(3), np.zeros(3)), goal=(goal, np.zeros(3)), force_rule="nodal")


@pytest.mark.parametrize("map", ["cay", "exp"])
def test_nodal_rule_solutions_resimulate(map):
    problem = nodal_problem(map=map)
    guess = problem.initial_guess()
    assert guess.controls.shape == (17, 3)
    # Under the nodal rule the matching forces are exact: the guess re-simulates onto its own kinematics.
    g, nu = guess.resimulate(problem.vehicle, np.zeros(3))
    assert np.abs(g - guess.g).max() < 1e-10 and np.abs(nu[-1]).max() < 1e-10
    solution = problem.solve("snopt")
    assert solution.success, solution.status
    g, nu = solution.trajectory.resimulate(problem.vehicle, np.zeros(3))
    assert np.abs(g[-1] - GOAL).max() < 1e-6 and np.abs(nu[-1]).max() < 1e-6
    u = solution.trajectory.controls
    assert solution.cost == pytest.approx(problem.h / 2 * np.sum(u**2), rel=1e-9)


def _hold_endpoint_error(signal, duration, h):
    """|g(T) − goal|∞ of the LeafSystem driven by ``signal``, stepping at h (fine: ≈ continuous time)."""
    builder = DiagramBuilder()
    body = builder.AddSystem(RigidBody(h=h))
    source = builder.AddSystem(TrajectorySource(signal))
    builder.Connect(source.get_output_port(), body.get_input_port(0))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration)
    state = body.GetMyContextFromRoot(simulator.get_context()).get_discrete_state_vector().CopyToVector()
    return np.abs(body.configuration(state) - GOAL).max()


def test_nodal_impulse_preserving_hold_is_second_order_and_linear_interpolation_is_not():
    from pydrake.trajectories import PiecewisePolynomial

    held, linear = [], []
    for N in (16, 32):
        trajectory = nodal_problem(N=N).solve("snopt").trajectory
        fine = trajectory.h / 8  # the vehicle stepped 8x finer than the plan: close to continuous time
        held.append(_hold_endpoint_error(trajectory.controls_piecewise(), trajectory.duration, fine))
        first_order_hold = PiecewisePolynomial.FirstOrderHold(trajectory.time, trajectory.controls.T)
        linear.append(_hold_endpoint_error(first_order_hold, trajectory.duration, fine))
    assert held[0] / held[1] > 3.2  # O(h²): measured 3.7
    assert linear[0] / linear[1] < 2.5 and linear[1] > 10 * held[1]  # O(h): measured 1.8 (0.27 → 0.15)


def test_nodal_rule_refuses_velocity_dependent_forces():
    with pytest.raises(ValueError, match="independent of the velocity"):
        DmocProblem(Boat(), 8, (np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3)), force_rule="nodal")


@pytest.mark.parametrize("map", ["cay", "exp"])
def test_prop2_jacobian_is_the_derivative_of_its_residual(map):
    from dgmc_drake.optimization import FullyActuatedIndirect

    indirect = FullyActuatedIndirect(RigidBody(h=1 / 8, map=map), 8, (np.eye(3), np.zeros(3)), (GOAL, np.zeros(3)))
    xi = kinematic_guess(indirect, "quadratic")[1] + 0.1 * np.random.default_rng(0).normal(size=(8, 3))
    J = indirect.jacobian(xi)
    step = 1e-6
    numeric = np.array(
        [
            (indirect.residual(xi.ravel() + step * e) - indirect.residual(xi.ravel() - step * e)) / (2 * step)
            for e in np.eye(xi.size)
        ]
    ).T
    assert np.abs(J - numeric).max() < 1e-6 * np.abs(J).max()


@pytest.mark.parametrize("map", ["cay", "exp"])
def test_direct_and_indirect_give_the_same_optimum(map):
    from dgmc_drake.optimization import FullyActuatedIndirect

    goal = SO3.exp(np.array([0.6, 0.9, -0.7]))
    direct = nodal_problem(N=24, map=map, goal=goal).solve("ipopt")
    indirect = FullyActuatedIndirect(
        RigidBody(h=1 / 24, map=map), 24, (np.eye(3), np.zeros(3)), (goal, np.zeros(3))
    ).solve()
    assert direct.success and indirect.success, (direct.status, indirect.status)
    assert indirect.cost == pytest.approx(direct.cost, rel=1e-8)
    assert np.abs(indirect.trajectory.xi - direct.trajectory.xi).max() < 1e-5
    assert np.abs(indirect.trajectory.controls - direct.trajectory.controls).max() < 1e-4
    # The direct optimum is a root of Prop. 2's conditions, and the indirect one re-simulates to the goal.
    residual = FullyActuatedIndirect(
        RigidBody(h=1 / 24, map=map), 24, (np.eye(3), np.zeros(3)), (goal, np.zeros(3))
    ).residual(direct.trajectory.xi)
    assert np.abs(residual).max() < 1e-6
    g, nu = indirect.trajectory.resimulate(RigidBody(h=1 / 24, map=map), np.zeros(3))
    assert np.abs(g[-1] - goal).max() < 1e-9 and np.abs(nu[-1]).max() < 1e-9


def test_indirect_refuses_what_prop2_does_not_cover():
    from dgmc_drake.optimization import FullyActuatedIndirect

    with pytest.raises(ValueError, match="fully actuated"):
        FullyActuatedIndirect(Boat(), 8, (np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3)))
    with pytest.raises(ValueError, match="fixed goal"):
        FullyActuatedIndirect(RigidBody(), 8, (np.eye(3), np.zeros(3)), (GOAL, None))


def test_discrete_update_problem_checks_its_arguments():
    from dgmc_drake.optimization import DiscreteUpdateProblem
    from dgmc_drake.vehicles import Snakeboard

    board = Snakeboard()
    start = board.initial_state()
    with pytest.raises(ValueError, match="N must be at least 2"):
        DiscreteUpdateProblem(board, 1, start)
    with pytest.raises(ValueError, match="start"):
        DiscreteUpdateProblem(board, 4, start[:5])
    with pytest.raises(ValueError, match="configuration entry"):
        DiscreteUpdateProblem(board, 4, start, goal_entries={2: 1.0})
    with pytest.raises(ValueError, match="goal_entries"):
        DiscreteUpdateProblem(board, 4, start, goal_entries={99: 0.0})
    with pytest.raises(ValueError, match="state_bounds"):
        DiscreteUpdateProblem(board, 4, start, state_bounds={13: (1.0, -1.0)})
    with pytest.raises(ValueError, match="goal_configuration"):
        DiscreteUpdateProblem(board, 4, start, goal_configuration=2 * np.eye(3))
    with pytest.raises(ValueError, match="has no state entry 'steering'"):
        DiscreteUpdateProblem(board, 4, start, goal_entries={"steering": 0.0})


def test_discrete_update_problem_takes_state_entries_by_name():
    """Named entries (`vehicle.state_index`) pose the same problem as their indices."""
    car = Car(h=0.1)
    start, goal = car.initial_state(), SE2.exp(np.array([0.0, 0.3, 0.0]))
    by_name = DiscreteUpdateProblem(
        car,
        6,
        start,
        goal_configuration=goal,
        goal_entries={"steering": 0.0, "wheel_rate": 0.0},
        state_bounds={"steering": (-1.0, 1.0)},
    )
    by_index = DiscreteUpdateProblem(
        car, 6, start, goal_configuration=goal, goal_entries={13: 0.0, 14: 0.0}, state_bounds={13: (-1.0, 1.0)}
    )
    assert by_name.goal_entries == by_index.goal_entries == {13: 0.0, 14: 0.0}
    pairs = list(zip(by_name.prog.GetAllConstraints(), by_index.prog.GetAllConstraints()))
    assert len(pairs) == len(by_index.prog.GetAllConstraints()) > 0
    for a, b in pairs:
        assert [v.get_name() for v in a.variables()] == [v.get_name() for v in b.variables()]
        assert np.array_equal(a.evaluator().lower_bound(), b.evaluator().lower_bound())
        assert np.array_equal(a.evaluator().upper_bound(), b.evaluator().upper_bound())


# ---------------------------------------------------------------------- sub-Riemannian (Sec. 2.8)
NO_SWAY = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])  # 𝔥 = span(yaw, surge): a boat with a keel


def test_replay_agrees_with_the_vehicle_integrator():
    problem = boat_problem(N=12)
    trajectory = problem.solve("snopt").trajectory
    g_replay, _ = problem.replay(trajectory)
    g_integrator, _ = trajectory.resimulate(problem.vehicle, np.zeros(3))
    assert np.abs(g_replay - g_integrator).max() < 1e-10


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_sub_riemannian_boat_moves_without_sway(solver):
    problem = boat_problem(N=16, velocity_subspace=NO_SWAY)
    solution = problem.solve(solver)
    assert solution.success, solution.status
    xi = solution.trajectory.xi
    assert np.abs(xi[:, 2]).max() < 1e-9  # ξ ∈ 𝔥
    g, covectors = problem.replay(solution.trajectory)
    assert np.abs(g[-1] - boat_goal()).max() < 1e-6
    assert np.abs(NO_SWAY.T @ covectors[-1]).max() < 1e-6  # at rest along 𝔥
    # The unconstrained optimum does sway: the constraint is active.
    assert np.abs(boat_problem(N=16).solve(solver).trajectory.xi[:, 2]).max() > 1e-3
    assert problem.record(solution, "test")["velocity_subspace"] is not None


def test_sub_riemannian_arguments():
    with pytest.raises(ValueError, match="velocity_subspace must be"):
        boat_problem(N=4, velocity_subspace=np.eye(3))
    with pytest.raises(ValueError, match="linearly independent"):
        boat_problem(N=4, velocity_subspace=np.array([[1.0, 2.0], [0.0, 0.0], [0.0, 0.0]]))
    boat = Boat()
    with pytest.raises(ValueError, match="not in the velocity_subspace"):
        DmocProblem(
            boat, 4, (np.eye(3), np.array([0.0, 0.0, 1.0])), (boat_goal(), np.zeros(3)), velocity_subspace=NO_SWAY
        )


# ---------------------------------------------------------------------- Prop. 3
def calm_boat_problem(N=16, map="cay", wind=(0.5, -0.3)):
    from dgmc_drake.optimization import UnderactuatedIndirect

    boat = Boat(damping=np.zeros((3, 3)), wind=wind, h=10.0 / N, map=map)
    start, goal = (np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3))
    return boat, UnderactuatedIndirect(boat, N, start, goal), DmocProblem(boat, N, start, goal, force_rule="nodal")


@pytest.mark.parametrize("map", ["cay", "exp"])
def test_prop3_jacobian_is_the_derivative_of_its_residual(map):
    _, indirect, _ = calm_boat_problem(N=8, map=map)
    z = indirect.initial_unknowns() + 0.01 * np.random.default_rng(1).normal(size=17 * 3)
    J = indirect.jacobian(z)
    step = 1e-6
    numeric = np.array(
        [(indirect.residual(z + step * e) - indirect.residual(z - step * e)) / (2 * step) for e in np.eye(len(z))]
    ).T
    assert np.abs(J - numeric).max() < 1e-6 * np.abs(J).max()


@pytest.mark.parametrize("map", ["cay", "exp"])
def test_prop3_and_the_direct_method_give_the_same_boat_optimum(map):
    boat, indirect, direct_problem = calm_boat_problem(map=map)
    direct = direct_problem.solve("ipopt", solver_options={"tol": 1e-12})
    assert direct.success, direct.status
    # The direct optimum with ζ = −(Drake's duals of the node constraints) is a root of Prop. 3's conditions.
    duals = direct_problem.node_duals(direct.result)
    z = np.concatenate([direct.trajectory.xi.ravel(), -duals.ravel()])
    assert np.abs(indirect.residual(z)).max() < 1e-6
    # Newton started nearby (ζ from the controls only: its null-space part unknown) returns to it.
    nearby = np.concatenate(
        [direct.trajectory.xi.ravel(), (direct.trajectory.controls @ np.linalg.pinv(indirect.B)).ravel()]
    )
    solution = indirect.solve(initial_guess=nearby)
    assert solution.success, solution.status
    assert solution.cost == pytest.approx(direct.cost, rel=1e-8)
    assert np.abs(solution.trajectory.xi - direct.trajectory.xi).max() < 1e-5
    g, nu = solution.trajectory.resimulate(boat, np.zeros(3))
    assert np.abs(g[-1] - boat_goal()).max() < 1e-9 and np.abs(nu[-1]).max() < 1e-9


def test_prop3_with_full_actuation_is_prop2():
    from dgmc_drake.optimization import FullyActuatedIndirect, UnderactuatedIndirect

    goal = SO3.exp(np.array([0.6, 0.9, -0.7]))
    body, ends = RigidBody(h=1 / 16), ((np.eye(3), np.zeros(3)), (goal, np.zeros(3)))
    three, two = UnderactuatedIndirect(body, 16, *ends).solve(), FullyActuatedIndirect(body, 16, *ends).solve()
    assert three.success and two.success
    assert three.cost == pytest.approx(two.cost, rel=1e-10)
    assert np.abs(three.trajectory.xi - two.trajectory.xi).max() < 1e-9


def test_prop3_refuses_what_it_does_not_cover():
    from dgmc_drake.optimization import FullyActuatedIndirect, UnderactuatedIndirect

    ends = ((np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3)))
    with pytest.raises(ValueError, match="damping"):
        UnderactuatedIndirect(Boat(), 8, *ends)
    undeclared = RigidBody()  # the constructors read the declaration
    undeclared.force_is_control = False
    with pytest.raises(ValueError, match="Prop. 2 needs the control to be the body force"):
        FullyActuatedIndirect(undeclared, 8, (np.eye(3), np.zeros(3)), (GOAL, np.zeros(3)))
    with pytest.raises(TypeError, match="needs a Lie-group vehicle"):
        UnderactuatedIndirect(Car(), 8, *ends)


def test_the_vehicles_force_structure_is_what_they_declare():
    """The constructors trust the declared flags (no probing); the probes are here, for every Lie-group
    vehicle, and they catch a vehicle that breaks its declaration."""
    vehicles = [RigidBody(), PointMass(), PointMass(dimension=3), Boat(), Boat(damping=np.zeros((3, 3)))]
    vehicles += [Helicopter(), Helicopter(wind=(0.3, -0.2, 0.1))]
    for vehicle in vehicles:
        check_force_structure(vehicle)
    broken = Helicopter()  # covector derivatives that are not the covectors' derivatives
    broken.control_covector_derivatives = lambda p, r: np.zeros((6, 2, 2))
    with pytest.raises(AssertionError, match="disagrees"):
        check_force_structure(broken)
    lying = Helicopter()  # gravity, declared away
    lying.force_depends_on_configuration = False
    with pytest.raises(AssertionError, match="force_depends_on_configuration is False"):
        check_force_structure(lying)


def _helicopter_problems(N=12, T=3.0):
    from dgmc_drake.optimization import UnderactuatedIndirect

    helicopter = Helicopter()
    goal = np.eye(4)
    goal[:3, 3] = [3.0, 1.0, 0.5]
    ends = ((np.eye(4), np.zeros(6)), (goal, np.zeros(6)))
    return (
        helicopter,
        goal,
        UnderactuatedIndirect(helicopter, N, *ends, duration=T),
        DmocProblem(helicopter, N, *ends, duration=T, force_rule="nodal"),
    )


def test_helicopter_covector_derivatives_are_the_derivatives_of_the_covectors():
    helicopter = Helicopter()
    rng = np.random.default_rng(5)
    for _ in range(5):
        phi = rng.uniform(-0.6, 0.6, 2)
        D = helicopter.control_covector_derivatives(*phi)
        for j in range(2):
            e = np.zeros(2)
            e[j] = 1e-6
            numeric = (helicopter.control_covectors(*(phi + e)) - helicopter.control_covectors(*(phi - e))) / 2e-6
            assert np.abs(D[:, :, j] - numeric).max() < 1e-8


def test_prop3_with_control_parameters_is_the_direct_helicopter_optimum():
    """(2.43) on the helicopter's blade angles: the direct nodal optimum (SNOPT), with ζ from Drake's
    duals and φ from its controls, satisfies Prop. 3's conditions to the direct solver's accuracy, and
    Newton polishes it in a step or two to the same cost; the polished controls re-simulate to the goal."""
    helicopter, goal, indirect, direct_problem = _helicopter_problems()
    direct = direct_problem.solve("snopt")
    assert direct.success, direct.status
    z, _ = indirect.unknowns_from_direct()
    scale = max(1.0, np.abs(z).max())
    assert np.abs(indirect.residual(z)).max() < 1e-3 * scale
    J = indirect.jacobian(z)
    step = 1e-6
    numeric = np.array(
        [(indirect.residual(z + step * e) - indirect.residual(z - step * e)) / (2 * step) for e in np.eye(len(z))]
    ).T
    assert np.abs(J - numeric).max() < 1e-5 * np.abs(J).max()  # every block: ξ, ζ and φ
    polished = indirect.solve(initial_guess=z)
    assert polished.success and polished.iterations <= 3, polished.status
    assert polished.cost == pytest.approx(direct.cost, rel=1e-6)
    assert np.abs(polished.trajectory.xi - direct.trajectory.xi).max() < 1e-3
    g, nu = polished.trajectory.resimulate(helicopter, np.zeros(6))
    assert np.abs(g[-1] - goal).max() < 1e-9 and np.abs(nu[-1]).max() < 1e-9


def test_prop3_seeded_by_the_direct_method_from_the_default_guess():
    # Newton alone does not converge from the interpolated guess for the underactuated boat (its radius
    # of convergence is small); seeded by the direct solution it converges to the same optimum.
    boat, indirect, direct_problem = calm_boat_problem()
    alone = indirect.solve()
    seeded = indirect.solve(seed_with_direct=True)
    assert not alone.success and not alone.seeded_by_direct
    assert seeded.success and seeded.seeded_by_direct, seeded.status
    assert seeded.cost == pytest.approx(direct_problem.solve("snopt").cost, rel=1e-7)


@pytest.mark.parametrize("map", ["cay", "exp"])
def test_prop4_sub_riemannian_indirect_matches_the_direct_method(map):
    from dgmc_drake.optimization import UnderactuatedIndirect

    boat = Boat(damping=np.zeros((3, 3)), wind=(0.5, -0.3), h=10 / 16, map=map)
    ends = ((np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3)))
    indirect = UnderactuatedIndirect(boat, 16, *ends, velocity_subspace=NO_SWAY)
    z = indirect.initial_unknowns() + 0.01 * np.random.default_rng(2).normal(size=16 * 3 + 17 * 2)
    J, step = indirect.jacobian(z), 1e-6
    numeric = np.array(
        [(indirect.residual(z + step * e) - indirect.residual(z - step * e)) / (2 * step) for e in np.eye(len(z))]
    ).T
    assert np.abs(J - numeric).max() < 1e-6 * np.abs(J).max()
    direct = DmocProblem(boat, 16, *ends, force_rule="nodal", velocity_subspace=NO_SWAY).solve(
        "ipopt", solver_options={"tol": 1e-12}
    )
    solution = indirect.solve()
    assert direct.success and solution.success, (direct.status, solution.status)
    assert solution.cost == pytest.approx(direct.cost, rel=1e-8)
    assert np.abs(solution.trajectory.xi - direct.trajectory.xi).max() < 1e-7
    assert np.abs(solution.trajectory.xi[:, 2]).max() < 1e-12  # no sway


def test_indirect_refuses_a_vehicle_without_a_lie_group_model():
    from dgmc_drake.optimization import FullyActuatedIndirect, UnderactuatedIndirect
    from dgmc_drake.vehicles import Car

    for cls in (FullyActuatedIndirect, UnderactuatedIndirect):
        with pytest.raises(TypeError, match="Lie-group vehicle"):
            cls(Car(), 8, (np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3)))


def test_refinement_helpers_check_their_arguments():
    with pytest.raises(ValueError, match="N"):
        resolutions(0)
    with pytest.raises(ValueError, match="coarsest"):
        resolutions(16, coarsest=0)
    trajectory = initial_guess(so3_problem(N=8))
    with pytest.raises(ValueError, match="N"):
        resample(trajectory, SO3, "cay", 0)


def test_print_progress_prints_the_total_cost_during_a_solve(capsys):
    from dgmc_drake.optimization.solvers import print_progress

    problem = so3_problem()
    with pytest.raises(ValueError, match="every_s must be finite and non-negative"):
        print_progress(problem.prog, every_s=-1.0)
    print_progress(problem.prog, every_s=0.0)
    solution = problem.solve("snopt")
    costs = [float(c) for c in re.findall(r"^ +\d+\.\d s: cost (\S+)$", capsys.readouterr().out, flags=re.M)]
    assert len(costs) >= 2 and costs[-1] == pytest.approx(solution.cost, rel=1e-4)


def test_the_direct_and_indirect_problems_provide_what_the_guesses_read():
    from dgmc_drake.optimization import FullyActuatedIndirect, UnderactuatedIndirect
    from dgmc_drake.optimization.initialization import GuessProblem

    body = RigidBody(inertia=np.diag([1.0, 2.0, 3.0]), h=0.1)
    ends = (np.eye(3), np.zeros(3)), (GOAL, np.zeros(3))
    boat = Boat(damping=np.zeros((3, 3)), h=0.5)
    boat_ends = (np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3))
    for problem in (
        so3_problem(N=8),
        boat_problem(N=8),
        FullyActuatedIndirect(body, 8, *ends),
        UnderactuatedIndirect(boat, 8, *boat_ends),
    ):
        assert isinstance(problem, GuessProblem), type(problem).__name__
        assert initial_guess(problem).N == 8
    assert not isinstance(object(), GuessProblem)


def test_discrete_update_record_splits_the_states_by_name(tmp_path):
    """`DiscreteUpdateProblem.record`: the result-file keys, the states split by `state_index`."""
    from dgmc_drake.results import read_result, write_result

    car = Car(h=0.1)
    problem = DiscreteUpdateProblem(car, 6, car.initial_state(), goal_configuration=SE2.exp([0.0, 0.2, 0.0]))
    solution = problem.solve("snopt", initial_guess=np.full((6, 2), [0.05, 0.0]))
    record = problem.record(solution, "test")
    assert set(RESULT_KEYS) <= set(record) and record["force_rule"] == "alpha-quadrature" and record["map"] == "exp"
    states = solution.states
    assert np.array_equal(record["configurations"], states[:, :9]) and np.array_equal(
        record["velocities"], states[:, 9:12]
    )
    assert np.array_equal(record["shape"], states[:, 12:14]) and np.array_equal(
        record["shape_velocities"], states[:, 14:]
    )
    assert np.allclose(record["time"], 0.1 * np.arange(7)) and record["vehicle"] == "car"
    resimulated = car.simulate(car.initial_state(), solution.trajectory.controls)
    assert np.array_equal(problem.record(solution, "test", states=resimulated)["shape"], resimulated[:, 12:14])
    with pytest.raises(ValueError, match=r"states must have shape \(7, 16\), got shape \(6, 16\)"):
        problem.record(solution, "test", states=resimulated[1:])
    write_result(tmp_path / "car.json", record)
    assert read_result(tmp_path / "car.json")["shape"] == record["shape"].tolist()
