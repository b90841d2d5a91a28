"""The rough edges of `DmocProblem` for a Drake user: the solved step and the vehicle that reproduces it,
the solver options `solve` uses, named access to the variables, a guess through an obstacle, and the
record's documentation reference."""

import pathlib
import re
import warnings

import numpy as np
import pytest
from pydrake.solvers import SnoptSolver, SolverOptions
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from dgmc_drake.geometry import SceneWorld, add_clearance_constraints, load_scene
from dgmc_drake.lie import SE2, SE3, SO3
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.optimization.solvers import IPOPT_DEFAULTS, SNOPT_DEFAULTS
from dgmc_drake.optimization.trajectory import StepMismatchError
from dgmc_drake.optimization.transcription import GuessPenetrationWarning
from dgmc_drake.vehicles import Boat, Helicopter, PointMass, RigidBody

ROOT = pathlib.Path(__file__).resolve().parents[1]


def boat_goal(x=6.0, y=2.0, heading=0.5):
    goal = SE2.exp([0.0, 0.0, heading])
    goal[:2, 2] = [x, y]
    return goal


def final_configuration(vehicle, start, controls):
    """g_N from the vehicle's own `simulate` (its step, the LeafSystem's update), not the optimiser."""
    states = vehicle.simulate(vehicle.initial_state(*start), controls)
    n = vehicle.group.n
    return states[-1][: n * n].reshape(n, n)


# ---------------------------------------------------------------------- 1. the step size
def test_the_solution_carries_its_step_and_the_vehicle_that_reproduces_it():
    body = RigidBody(h=0.01)  # the vehicle's own step differs from T/N = 1/8
    start, goal = (np.eye(3), np.zeros(3)), SO3.exp([1.0, -0.5, 2.0])
    solution = DmocProblem(body, 8, start, (goal, np.zeros(3)), duration=1.0).solve("snopt")
    assert solution.success and solution.h == pytest.approx(1 / 8) and solution.trajectory.h == solution.h
    at_step = solution.vehicle()
    assert at_step.h == pytest.approx(1 / 8) and at_step.get_name() == body.get_name()
    assert (
        np.allclose(at_step.integrator.inertia, body.integrator.inertia) and body.h == 0.01
    )  # the problem's vehicle untouched
    controls = solution.trajectory.controls
    assert np.abs(final_configuration(at_step, start, controls) - goal).max() < 1e-6
    assert np.abs(final_configuration(body, start, controls) - goal).max() > 1e-2  # the mismatch the check reports
    # The vehicle's LeafSystem in a Simulator, driven by the zero-order hold, lands on the goal too.
    builder = DiagramBuilder()
    plant = builder.AddSystem(at_step)
    source = builder.AddSystem(TrajectorySource(solution.trajectory.controls_piecewise(at_step)))
    builder.Connect(source.get_output_port(), plant.get_input_port(0))
    simulator = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    context.get_mutable_discrete_state_vector().SetFromVector(at_step.initial_state(*start))
    simulator.AdvanceTo(1.0 - 1e-3)  # the last update is at t = 7/8
    state = plant.GetOutputPort("state").Eval(plant.GetMyContextFromRoot(simulator.get_context()))
    assert np.abs(state[:9].reshape(3, 3) - goal).max() < 1e-6
    # The mismatch is refused with both steps named.
    for check in (solution.check_vehicle, solution.trajectory.check_vehicle, solution.trajectory.controls_piecewise):
        with pytest.raises(StepMismatchError, match=r"h = 0\.01 s.*h = 0\.125 s.*solution\.vehicle\(\)"):
            check(body)
    assert solution.check_vehicle(at_step) is at_step
    assert solution.trajectory.vehicle_at_step(body).h == pytest.approx(1 / 8)
    assert solution.trajectory.vehicle_at_step(at_step) is at_step


def test_a_free_time_solution_rebuilds_the_vehicle_at_the_solved_step_and_model():
    boat = Boat(wind=(0.3, -0.2), h=0.5)
    start, goal = (np.eye(3), np.zeros(3)), boat_goal()
    problem = DmocProblem(boat, 8, start, (goal, np.zeros(3)), duration=(4.0, 12.0), time_weight=1.0)
    solution = problem.solve("snopt")
    assert solution.success
    solved_h = float(solution.result.GetSolution(problem.time_step()))
    assert solution.h == pytest.approx(solved_h, rel=1e-12) and abs(solved_h - boat.h) > 1e-3
    boat.set_wind((0.0, 0.0))  # after the solve: the rebuilt vehicle keeps the model that was solved
    at_step = solution.vehicle()
    np.testing.assert_array_equal(at_step.wind, [0.3, -0.2])
    assert np.abs(final_configuration(at_step, start, solution.trajectory.controls) - goal).max() < 1e-6


# ---------------------------------------------------------------------- 2. the solver options
def test_solver_options_are_exactly_what_solve_uses():
    problem = DmocProblem(
        Helicopter(), 8, (np.eye(4), np.zeros(6)), (SE3.exp([0, 0, 0.3, 2, 1, 1]), np.zeros(6)), duration=2.0
    )
    options = problem.solver_options("snopt")
    assert isinstance(options, SolverOptions)
    assert options.options["SNOPT"] == {
        **SNOPT_DEFAULTS,
        "Hessian updates": 100,
    }  # the helicopter has control parameters
    assert problem.solver_options("ipopt").options["Ipopt"] == IPOPT_DEFAULTS
    assert problem.solver_options("snopt", {"Hessian updates": 7}).options["SNOPT"]["Hessian updates"] == 7
    body = DmocProblem(RigidBody(h=0.1), 4, (np.eye(3), np.zeros(3)), (SO3.exp([0.2, 0, 0]), np.zeros(3)))
    assert body.solver_options("snopt").options["SNOPT"] == SNOPT_DEFAULTS
    with pytest.raises(ValueError, match="solver must be one of"):
        problem.solver_options("gurobi")

    problem.set_initial_guess(problem.initial_guess())
    guess = problem.prog.initial_guess().copy()
    solution = problem.solve("snopt", initial_guess=None)
    raw = SnoptSolver().Solve(problem.prog, guess, problem.solver_options("snopt"))
    assert solution.success and raw.is_success()
    assert raw.get_optimal_cost() == pytest.approx(solution.cost, rel=1e-8)
    assert np.abs(raw.get_x_val() - solution.result.get_x_val()).max() < 1e-9  # the same iterates
    # Without the problem's options, SNOPT takes other iterates (so the comparison above can fail).
    plain = SolverOptions()
    for key, value in SNOPT_DEFAULTS.items():
        plain.SetOption(SnoptSolver.id(), key, value)
    other = SnoptSolver().Solve(problem.prog, guess, plain)
    assert np.abs(other.get_x_val() - solution.result.get_x_val()).max() > 1e-7
    # A SolverOptions given to solve is used as is.
    again = problem.solve("snopt", initial_guess=None, solver_options=plain)
    assert np.abs(again.result.get_x_val() - other.get_x_val()).max() < 1e-9


# ---------------------------------------------------------------------- 3. named variables
def test_variables_are_named_for_what_they_are_in_the_solvers_order():
    problem = DmocProblem(Boat(h=0.5), 4, (np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3)), duration=(2.0, 6.0))
    names = [v.get_name() for v in problem.prog.decision_variables()]
    assert names[0] == "h" and len(set(names)) == len(names)
    assert {"xi0(0)", "xi3(2)", "c2(thrust_left)", "c3(thrust_right)", "g1_R(0,0)", "g4_R(1,0)", "g4_p(1)"} <= set(
        names
    )
    assert not [n for n in names if re.fullmatch(r"(g|xi|c)\(\d+,\d+\)", n)]  # no old-style names
    assert problem.position(4)[1].get_name() == "g4_p(1)" and problem.rotation(2)[0, 1].get_name() == "g2_R(0,1)"
    assert problem.g[4][1, 2].EqualTo(problem.position(4)[1])  # the old attributes still work
    index = problem.prog.FindDecisionVariableIndex
    # Drake's NewContinuousVariables order (column-major), as before the names: the solvers see the same program.
    assert [index(problem.xi[k, j]) for j in range(3) for k in range(4)] == list(range(1, 13))
    galerkin = DmocProblem(
        RigidBody(h=0.1), 3, (np.eye(3), np.zeros(3)), (SO3.exp([0.2, 0, 0]), np.zeros(3)), force_rule="galerkin"
    )
    names = {v.get_name() for v in galerkin.prog.decision_variables()}
    assert {"beta0_1(0)", "beta2_2(2)", "m3(1)", "c3(torque_z)", "g3_R(2,2)"} <= names
    points = DmocProblem(PointMass(dimension=2, h=0.1), 3, (np.eye(3), np.zeros(2)), (np.eye(3), np.zeros(2)))
    assert points.position(3)[0].get_name() == "g3_p(0)"


def test_accessors_shapes_and_bounds_errors():
    heli = DmocProblem(Helicopter(), 4, (np.eye(4), np.zeros(6)), (SE3.exp([0, 0, 0.3, 2, 1, 1]), np.zeros(6)))
    assert heli.position(2).shape == (3,) and heli.rotation(2).shape == (3, 3) and heli.configuration(2).shape == (4, 4)
    assert heli.velocity(3).shape == (6,) and heli.control(3).shape == (4,)
    np.testing.assert_array_equal(heli.position(0), np.zeros(3))  # the fixed start: floats
    assert heli.configuration(0).dtype == float and heli.time_step() == heli.h
    np.testing.assert_array_equal(heli.configuration(2)[3], [0, 0, 0, 1])
    assert heli.position(-1)[0].EqualTo(heli.position(4)[0])
    body = DmocProblem(RigidBody(h=0.1), 4, (np.eye(3), np.zeros(3)), (SO3.exp([0.2, 0, 0]), np.zeros(3)))
    assert body.rotation(4).shape == (3, 3)
    with pytest.raises(ValueError, match="position: SO3 configurations have no position"):
        body.position(1)
    points = DmocProblem(PointMass(dimension=2, h=0.1), 3, (np.eye(3), np.zeros(2)), (np.eye(3), np.zeros(2)))
    with pytest.raises(ValueError, match="rotation: R2 configurations have no rotation"):
        points.rotation(1)
    with pytest.raises(IndexError, match=r"configuration: k must be a knot 0\.\.4 .*got 5"):
        body.configuration(5)
    with pytest.raises(IndexError, match=r"velocity: k must be a segment 0\.\.3 .*got 4"):
        body.velocity(4)
    with pytest.raises(IndexError, match=r"control: k must be a segment 0\.\.3 .*got -5"):
        body.control(-5)
    with pytest.raises(TypeError, match=r"position: k must be an integer knot index, got 1\.5"):
        heli.position(1.5)
    nodal = DmocProblem(
        RigidBody(h=0.1), 4, (np.eye(3), np.zeros(3)), (SO3.exp([0.2, 0, 0]), np.zeros(3)), force_rule="nodal"
    )
    assert nodal.control(4)[0].get_name() == "c4(torque_x)"
    with pytest.raises(IndexError, match=r"control: k must be a node 0\.\.4"):
        nodal.control(5)


def test_constraints_added_through_the_accessors_hold_in_the_re_simulated_solution():
    boat = Boat(h=0.5)
    start, goal = (np.eye(3), np.zeros(3)), boat_goal()
    free = DmocProblem(boat, 8, start, (goal, np.zeros(3)), duration=(3.0, 16.0), time_weight=1.0).solve("snopt")
    assert free.success
    g, xi, c, h = free.trajectory.g, free.trajectory.xi, free.trajectory.controls, free.h
    # Each bound cuts into the unconstrained optimum.
    y5, sin3, surge2, thrust4, step = g[5][1, 2] + 0.3, g[3][1, 0] - 0.05, xi[2, 0] - 0.1, c[4, 0] + 0.2, h * 1.1

    problem = DmocProblem(boat, 8, start, (goal, np.zeros(3)), duration=(3.0, 16.0), time_weight=1.0)
    prog = problem.prog
    prog.AddConstraint(problem.position(5)[1] >= y5)
    prog.AddConstraint(problem.rotation(3)[1, 0] <= sin3)
    prog.AddLinearConstraint(problem.velocity(2)[0] <= surge2)
    prog.AddBoundingBoxConstraint(thrust4, np.inf, problem.control(4)[0])
    prog.AddLinearConstraint(problem.time_step() >= step)
    solution = problem.solve("snopt")
    assert solution.success
    # Checked on the vehicle's own integrator, stepping at the solved h, from the controls alone.
    states = solution.vehicle().simulate(boat.initial_state(*start), solution.trajectory.controls)
    G = states[:, :9].reshape(-1, 3, 3)
    tol = 1e-6
    assert np.abs(G[-1] - goal).max() < tol
    assert G[5][1, 2] >= y5 - tol and G[3][1, 0] <= sin3 + tol
    assert np.isclose(G[5][1, 2], y5, atol=1e-5) or np.isclose(G[3][1, 0], sin3, atol=1e-5)  # at least one is active
    segment = SE2.cay_inv(np.linalg.inv(G[2]) @ G[3]) / solution.h  # ξ_2 from the re-simulated configurations
    assert segment[0] <= surge2 + tol
    assert solution.trajectory.controls[4, 0] >= thrust4 - tol and solution.h >= step - tol


# ---------------------------------------------------------------------- 4. a guess through an obstacle
BOX_SCENE = """name: box
planar: true
plane_height: 0.0
bounds: {lower: [-2, -4], upper: [10, 4]}
obstacles:
  - {name: block, type: box, size: [3.0, 1.6, 1.0], position: [4.0, 0.0, 0.0]}
vehicle:
  geometry:
    - {type: box, size: [0.6, 0.3, 0.2]}
start: {position: [0, 0], heading: 0.0}
goal: {position: [8, 0], heading: 0.0}
"""


def test_a_guess_through_an_obstacle_is_reported_with_its_remedies(tmp_path):
    path = tmp_path / "box.yaml"
    path.write_text(BOX_SCENE)
    world = SceneWorld(load_scene(path))
    goal = boat_goal(8.0, 0.0, 0.0)
    problem = DmocProblem(Boat(h=0.5), 12, (np.eye(3), np.zeros(3)), (goal, np.zeros(3)), duration=10.0)
    assert problem.guess_penetration() is None  # no clearance constraints yet
    add_clearance_constraints(problem, world, 0.1)
    straight = problem.initial_guess()
    depth = np.array([world.clearance(g) for g in straight.g])  # the scene's own distance query
    inside = [k for k in range(1, 13) if depth[k] < 0]
    assert len(inside) >= 2
    with pytest.warns(GuessPenetrationWarning) as caught:
        solution = problem.solve("snopt", initial_guess=straight, solver_options={"Major iterations limit": 2})
    report = solution.guess_penetration
    assert report.where == [f"knot {k}" for k in inside] and report.constrained == 12
    assert report.deepest == pytest.approx(depth.min(), abs=1e-9)
    assert report.deepest_at == f"knot {int(np.argmin(depth))}"
    message = str(caught[0].message)
    assert f"knots {inside[0]}..{inside[-1]}" in message and f"{depth.min():.3g} m" in message
    for text in ("dgmc_drake.optimization.initialization.through_points", "dgmc_drake.homotopy"):
        assert text in message
    assert solution.max_constraint_violation > 1e-6  # failed at an infeasible point: the status says why
    assert not solution.success and "through_points" in solution.status and "penetrated" in solution.status
    # Around the obstacle: no report, no warning.
    around = through_points(problem, [[4.0, 2.0]])
    assert min(world.clearance(g) for g in around.g) > 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", GuessPenetrationWarning)
        solution = problem.solve("snopt", initial_guess=around, solver_options={"Major iterations limit": 2})
    assert solution.guess_penetration is None and "penetrated" not in solution.status


# ---------------------------------------------------------------------- 5. the record's reference
def test_the_optimization_docs_point_to_the_result_file_page():
    for path in (ROOT / "dgmc_drake" / "optimization").glob("*.py"):
        assert "DESIGN.md" not in path.read_text(), path.name
    assert "docs/results.md" in DmocProblem.record.__doc__
    # The section moved from the README to its own page, which the README links.
    assert (ROOT / "docs" / "results.md").read_text().startswith("# The result file\n")
    assert "(docs/results.md)" in (ROOT / "README.md").read_text()
