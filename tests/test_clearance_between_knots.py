"""Clearance between the knots (`add_clearance_constraints(..., between_knots=M)`): the bound on the motion
between samples, the constraint's derivatives, and the guarantee on solved paths, re-checked densely with
trimesh (tests/clearance_check.py) and with a separate SceneGraph of the user's own."""

import numpy as np
import pytest
from clearance_check import central_differences
from clearance_check import clearance as trimesh_clearance
from pydrake.geometry import (
    Box,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    ProximityProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from dgmc_drake.geometry import SceneWorld, add_clearance_constraints, load_scene, segment_twists
from dgmc_drake.geometry.constraints import (
    SMOOTHING,
    SegmentClearanceEvaluator,
    StepSegmentClearanceEvaluator,
    segment_configurations,
)
from dgmc_drake.lie import SE2, SE3
from dgmc_drake.optimization import DiscreteUpdateProblem, DmocProblem
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.vehicles import Boat, Car, Helicopter

BALL = """name: ball
obstacles:
  - {name: ball, type: sphere, radius: 2.0, position: [5.0, 0.0, 0.0]}
vehicle:
  geometry: [{type: box, size: [1.0, 0.4, 0.3]}]
start: {position: [0, 0, 0]}
goal: {position: [10, 0, 0]}
guide: [[5, 3, 0]]
"""

MOVING = """name: moving
obstacles:
  - {name: ball, type: sphere, radius: 1.5, position: [5.0, 0.3, 0.2]}
  - {name: mover, type: sphere, radius: 0.5, position: [5, -3, 0.5],
     waypoints: {time: [0, 10], position: [[5, -3, 0.5], [5, 3, 0.5]]}}
vehicle:
  geometry: [{type: box, size: [1.0, 0.4, 0.3], position: [0.1, 0, 0]}, \
{type: sphere, radius: 0.3, position: [-0.4, 0, 0.2]}]
start: {position: [0, 0, 0]}
goal: {position: [10, 0, 0]}
"""

D_S = 0.3


def _scene(tmp_path, text, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(text)
    scene = load_scene(path)
    return scene, SceneWorld(scene)


@pytest.mark.parametrize("group, planar", [(SE3, False), (SE2, True)])
@pytest.mark.parametrize("tau", ["exp", "cay"])
def test_points_move_no_faster_than_the_bound(group, planar, tau):
    """Along s ↦ τ(s h ξ), a body point c moves at most h(|ω||c| + |v|) per unit s (the margin's premise)."""
    rng = np.random.default_rng(3)
    maps = group.unchecked.tau(tau)
    s = np.linspace(0.0, 1.0, 2001)
    for _ in range(20):
        xi = rng.normal(scale=2.0, size=group.dim)
        h = rng.uniform(0.1, 1.5)
        X = group.hat(xi)
        if planar:
            omega, v = abs(X[1, 0]), np.linalg.norm(X[:2, 2])
        else:
            omega, v = np.linalg.norm([X[2, 1], X[0, 2], X[1, 0]]), np.linalg.norm(X[:3, 3])
        points = rng.normal(size=(8, group.n - 1))
        homogeneous = np.column_stack([points, np.ones(len(points))])
        T = maps.tau(h * s[:, None] * xi[None])
        moved = np.einsum("sab,pb->spa", T, homogeneous)[..., :-1]
        speed = np.linalg.norm(np.diff(moved, axis=0), axis=-1) / np.diff(s)[:, None]
        bound = h * (omega * np.linalg.norm(points, axis=1) + v)
        assert np.all(speed <= bound[None] * (1 + 1e-6) + 1e-9)
        if tau == "exp":  # a screw: every point moves at constant speed, and the bound is reached at c ⟂ ω, v ∥ ω×c
            assert np.ptp(speed, axis=0).max() < 1e-6 * max(1.0, speed.max())


def _problem(scene, world, free_time, tau="cay", N=6, between=3):
    problem = DmocProblem(
        Helicopter(map=tau),
        N,
        (scene.start.configuration, np.zeros(6)),
        (scene.goal.configuration, np.zeros(6)),
        duration=(2.0, 8.0) if free_time else 6.0,
    )
    constraints = add_clearance_constraints(problem, world, D_S, influence_distance=3.0, between_knots=between)
    return problem, constraints


@pytest.mark.parametrize("free_time", [False, True])
@pytest.mark.parametrize("tau", ["exp", "cay"])
def test_segment_gradients_match_finite_differences(tmp_path, free_time, tau):
    """On the group (g_k = g exp(δ), any ξ_k, h), the segment constraint's Jacobian in g_k's entries, ξ_k and
    h equals central differences, a moving obstacle included."""
    scene, world = _scene(tmp_path, MOVING)
    problem, constraints = _problem(scene, world, free_time, tau)
    rng = np.random.default_rng(7)
    prog = problem.prog
    problem.set_initial_guess(problem.initial_guess())
    x = prog.GetInitialGuess(prog.decision_variables()).copy()
    for k in range(problem.N):
        x[prog.FindDecisionVariableIndices(problem.xi[k])] += 0.2 * rng.standard_normal(6)
        index = prog.FindDecisionVariableIndices(problem.g_variables[k])
        g = np.eye(4)
        g.ravel()[problem._mask_index] = x[index]
        x[index] = (g @ SE3.exp(0.1 * rng.standard_normal(6))).ravel()[problem._mask_index]
    active = 0
    for evaluator, binding in zip(constraints.evaluators, constraints.bindings):
        z = x[prog.FindDecisionVariableIndices(binding.variables())]
        values, J = evaluator.evaluate(z)
        np.testing.assert_allclose(J, central_differences(evaluator, z), atol=2e-6)
        active += int(np.sum(values < 3.0 - 1e-9))
    assert active >= 10  # the rows checked are not all clipped at the influence distance


def test_an_evaluation_does_not_depend_on_the_ones_before(tmp_path):
    """The broadphase skip after a near evaluation only saves work: every segment's values and Jacobian at a point far
    from the obstacles are the same after evaluating a point near them as from a fresh program."""
    scene, world = _scene(tmp_path, MOVING)
    near_problem, near = _problem(scene, world, False)
    fresh_problem, fresh = _problem(scene, world, False)
    prog = near_problem.prog
    near_problem.set_initial_guess(near_problem.initial_guess())
    x_near = prog.GetInitialGuess(prog.decision_variables()).copy()
    x_far = x_near.copy()
    for k in range(near_problem.N):
        index = prog.FindDecisionVariableIndices(near_problem.g_variables[k])
        g = np.eye(4)
        g.ravel()[near_problem._mask_index] = x_far[index]
        g[2, 3] += 40.0  # far above everything
        x_far[index] = g.ravel()[near_problem._mask_index]
    skipped = 0
    for first, second, binding in zip(near.evaluators, fresh.evaluators, near.bindings):
        indices = prog.FindDecisionVariableIndices(binding.variables())
        first.evaluate(x_near[indices])
        skipped += first._near
        after, J_after = first.evaluate(x_far[indices])
        alone, J_alone = second.evaluate(x_far[indices])
        np.testing.assert_array_equal(after, alone)
        np.testing.assert_array_equal(J_after, J_alone)
    assert skipped >= 1  # some segment was near at the first point, so its second evaluation skipped the broadphase


def test_margin_is_the_documented_bound(tmp_path):
    """β_i = h (r|ω| + |v| + v_i)/(2M) with r the vehicle's radius and v_i obstacle i's speed (0 for the ball,
    0.6 m/s for the mover), the norms smoothed from above by ε = SMOOTHING."""
    scene, world = _scene(tmp_path, MOVING)
    assert world.names == ["ball", "mover"]
    evaluator = SegmentClearanceEvaluator(world, SE3.unchecked.tau("cay"), SE3, 2, 5, 3.0, start=np.eye(4), h=0.4)
    xi = np.array([0.3, -0.4, 0.0, 1.0, 2.0, 2.0])
    beta, _, d_h = evaluator.margin(xi, 0.4)
    radius = world.vehicle_radius
    assert radius >= np.linalg.norm([0.6, 0.0, 0.15])  # the box's far corner
    eps = SMOOTHING
    for b, speed in zip(beta, (0.0, 0.6)):
        assert b == pytest.approx(0.4 * (radius * np.hypot(0.5, eps) + np.hypot(3.0, eps) + speed) / 10, rel=1e-12)
        assert 0.4 * (radius * 0.5 + 3.0 + speed) / 10 < b < 0.4 * (radius * (0.5 + eps) + 3.0 + eps + speed) / 10
    np.testing.assert_allclose(d_h, beta / 0.4, rtol=1e-12)


def _sg_clearance(scene, shapes, configurations):
    """The smallest signed distance, by a SceneGraph built here from Drake primitives (sphere obstacles, box
    vehicle), over the configurations."""
    builder = DiagramBuilder()
    sg = builder.AddSystem(SceneGraph())
    source = sg.RegisterSource("user")
    for obstacle in scene.colliding:
        instance = GeometryInstance(
            RigidTransform(obstacle.shape.position), Sphere(obstacle.shape.params["radius"]), obstacle.name
        )
        instance.set_proximity_properties(ProximityProperties())
        sg.RegisterAnchoredGeometry(source, instance)
    frame = sg.RegisterFrame(source, GeometryFrame("body"))
    for i, shape in enumerate(shapes):
        instance = GeometryInstance(
            RigidTransform(RotationMatrix(shape.rotation), shape.position), Box(*shape.params["size"]), f"v{i}"
        )
        instance.set_proximity_properties(ProximityProperties())
        sg.RegisterGeometry(source, frame, instance)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    sg_context = sg.GetMyContextFromRoot(context)
    best = np.inf
    for g in configurations:
        poses = FramePoseVector()
        poses.set_value(frame, RigidTransform(RotationMatrix(g[:3, :3]), g[:3, 3]))
        sg.get_source_pose_port(source).FixValue(sg_context, poses)
        query = sg.get_query_output_port().Eval(sg_context)
        best = min([best] + [p.distance for p in query.ComputeSignedDistancePairwiseClosestPoints()])
    return best


def _closest(world, configurations, count=8):
    """The configurations nearest the obstacles (by SceneWorld), for the slower trimesh re-check."""
    return configurations[np.argsort([world.clearance(g) for g in configurations])[:count]]


@pytest.fixture(scope="module")
def ball_solutions(tmp_path_factory):
    scene, world = _scene(tmp_path_factory.mktemp("ball"), BALL)
    out = {}
    for between in (None, 4):
        problem = DmocProblem(
            Helicopter(),
            8,
            (scene.start.configuration, np.zeros(6)),
            (scene.goal.configuration, np.zeros(6)),
            duration=8.0,
        )
        constraints = add_clearance_constraints(problem, world, D_S, between_knots=between)
        solution = problem.solve(initial_guess=through_points(problem, scene.guide))
        assert solution.result.is_success(), solution.status
        out[between] = (problem, constraints, solution)
    return scene, world, out


def test_knot_constraints_alone_cut_the_corner(ball_solutions):
    """The motivating defect: knots at d_s, the path between them closer (re-checked by trimesh)."""
    scene, world, solutions = ball_solutions
    problem, _, solution = solutions[None]
    trajectory = solution.trajectory
    assert world.min_clearance(trajectory.g) >= D_S - 1e-6
    path = segment_configurations(problem.maps, trajectory.g, trajectory.xi, trajectory.h, 50).reshape(-1, 4, 4)
    assert trimesh_clearance(scene, scene.vehicle_geometry, _closest(world, path), spacing=0.02) < D_S - 0.02


def test_between_knots_keeps_the_whole_path_clear(ball_solutions):
    """With between_knots the dense path keeps d_s, by trimesh and by a separate SceneGraph of Drake primitives."""
    scene, world, solutions = ball_solutions
    problem, constraints, solution = solutions[4]
    assert constraints.between_knots == 4 and len(constraints.bindings) == problem.N and not constraints.knots
    trajectory = solution.trajectory
    path = segment_configurations(problem.maps, trajectory.g, trajectory.xi, trajectory.h, 100).reshape(-1, 4, 4)
    assert _sg_clearance(scene, scene.vehicle_geometry, path) >= D_S - 1e-6
    assert trimesh_clearance(scene, scene.vehicle_geometry, _closest(world, path), spacing=0.02) >= D_S - 1e-6


def test_between_knots_refuses_what_it_cannot_guarantee(tmp_path):
    scene, world = _scene(tmp_path, BALL)
    problem = DmocProblem(
        Helicopter(), 4, (scene.start.configuration, np.zeros(6)), (scene.goal.configuration, np.zeros(6)), duration=4.0
    )
    for bad in (0, -1, 2.5, True, "4", 10_000):
        with pytest.raises(ValueError, match="between_knots"):
            add_clearance_constraints(problem, world, D_S, between_knots=bad)
    with pytest.raises(ValueError, match="knots"):
        add_clearance_constraints(problem, world, D_S, knots=[1, 2], between_knots=2)
    galerkin = DmocProblem(
        Helicopter(),
        4,
        (scene.start.configuration, np.zeros(6)),
        (scene.goal.configuration, np.zeros(6)),
        duration=4.0,
        force_rule="galerkin",
    )
    with pytest.raises(ValueError, match="Galerkin"):
        add_clearance_constraints(galerkin, world, D_S, between_knots=2)


def test_safety_distance_and_blend_reach_the_segment_constraints(tmp_path):
    """set_safety_distance and set_blend act on the segment constraints as on the knot ones: at λ = 1 a
    blended row is |p − q₁| − β."""
    scene, world = _scene(tmp_path, BALL)
    problem, constraints = _problem(scene, world, free_time=False, between=2)
    constraints.set_safety_distance(0.4, 2.0)
    binding = constraints.bindings[3]
    assert np.all(binding.evaluator().lower_bound() == 0.4)
    evaluator = constraints.evaluators[3]
    assert evaluator.influence == 2.0
    problem.set_initial_guess(problem.initial_guess())
    prog = problem.prog
    z = prog.GetInitialGuess(binding.variables())
    centre = np.array([5.0, 1.0, 0.0])
    constraints.set_blend(1.0, {"ball": centre})
    values, _ = evaluator.evaluate(z)
    g, xi, h, _ = evaluator._unpack(z)
    beta = evaluator.margin(xi, h)[0]
    G = segment_configurations(problem.maps, g[None], xi[None], h, 2)[0]
    np.testing.assert_allclose(values, np.linalg.norm(G[:, :3, 3] - centre, axis=1) - beta, atol=1e-12)
    constraints.set_blend(0.0, {})
    assert evaluator.blend is None


def test_the_benchmark_runs_and_reports_the_guarantee(tmp_path):
    """`dgmc bench clearance-between-knots --quick`: the forest at M = 0 and M = 2, both solved; the record says
    which keeps d_s along the path (M = 2 must), with the time and cost ratios to the knot-only solve."""
    from dgmc_drake.cli import main
    from dgmc_drake.results import read_json

    out = tmp_path / "bench.json"
    assert main(["bench", "clearance-between-knots", "--quick", "--samples", "0,2", "--out", str(out)]) == 0
    record = read_json(out, "the benchmark's record")
    rows = {row["samples"]: row for row in record["cases"]["forest"]}
    assert set(rows) == {0, 2} and record["all_solved"]
    assert rows[2]["keeps_d_s_on_the_path"] and rows[2]["min_clearance_path"] >= record["safety_distance"] - 1e-6
    assert rows[0]["time_ratio"] == 1.0 and rows[2]["time_ratio"] > 0 and rows[2]["cost_ratio"] > 0


PLANAR = """name: planar
planar: true
obstacles:
  - {name: disk, type: sphere, radius: 1.0, position: [2.0, 0.8, 0.0]}
  - {name: crate, type: box, size: [1.0, 1.0, 1.0], position: [1.0, -1.2, 0.0]}
vehicle:
  geometry: [{type: box, size: [0.7, 0.3, 0.15]}]
start: {position: [0, 0]}
goal: {position: [4, 0]}
"""


@pytest.mark.parametrize("vehicle", [Car(h=0.1), Boat(h=0.1)], ids=["car-exp", "boat-cay"])
def test_step_segments_follow_the_vehicles_own_update(tmp_path, vehicle):
    """A `DiscreteUpdateProblem`'s segment is g_k τ(s hξ_k) with hξ_k = τ⁻¹(g_k⁻¹ g_{k+1}) and the vehicle's own τ:
    for the car the arc of its rolling and steering ((ρ/l)σ_{k+½}Δψ, ρΔψ, 0) (3.39), for the boat (cay) the ξ_k its
    integrator solved for; the evaluator's derivatives match central differences on the group."""
    scene, world = _scene(tmp_path, PLANAR)
    N = 12
    start = (
        vehicle.initial_state(np.eye(3))
        if isinstance(vehicle, Car)
        else np.concatenate([np.eye(3).ravel(), np.zeros(3)])
    )
    problem = DiscreteUpdateProblem(vehicle, N, start, scene.goal.configuration)
    constraints = add_clearance_constraints(problem, world, 0.05, between_knots=3)
    assert len(constraints.evaluators) == N and all(
        isinstance(e, StepSegmentClearanceEvaluator) for e in constraints.evaluators
    )
    controls = np.tile([0.6, 0.8], (N, 1))
    states = vehicle.simulate(start, controls)
    g = states[:, :9].reshape(-1, 3, 3)
    twists = segment_twists(SE2, vehicle.map, g)
    if isinstance(vehicle, Car):
        rho, l = vehicle.wheel_radius, vehicle.axle_distance
        d_psi = np.diff(states[:, 12])
        expected = np.column_stack([rho / l * (states[:-1, 13] + states[1:, 13]) / 2 * d_psi, rho * d_psi, np.zeros(N)])
    else:
        expected = []
        for k in range(N):
            _, _, xi = vehicle.integrator.step(g[k], states[k, 9:12], vehicle.force_model(controls[k]))
            expected.append(vehicle.h * xi)
    np.testing.assert_allclose(twists, np.array(expected), atol=1e-10)
    active = 0
    for k in range(N):
        evaluator = constraints.evaluators[k]
        z = states[1, :9] if k == 0 else np.concatenate([states[k, :9], states[k + 1, :9]])
        values, J = evaluator.evaluate(z)
        G = segment_configurations(
            SE2.unchecked.tau(vehicle.map), g[k][None], twists[k][None] / vehicle.h, vehicle.h, 3
        )[0]
        expected_values = np.minimum(
            [[p.distance for p in world.proximities(*world.pose(c))] for c in G], evaluator.influence
        )
        beta = evaluator.margin(twists[k] / vehicle.h, vehicle.h)[0]
        first = evaluator.s[0] * 3
        np.testing.assert_allclose(
            values,
            np.where(expected_values < evaluator.influence, expected_values - beta, evaluator.influence)[
                int(round(first)) :
            ].ravel(),
            atol=1e-9,
        )
        np.testing.assert_allclose(J, central_differences(evaluator, z), atol=2e-6)
        active += int(np.sum(values < evaluator.influence - 1e-9))
    assert active >= 6


def test_step_segments_refuse_a_map_autodiff_cannot_invert(tmp_path):
    """SE(3)'s exp⁻¹ has no AutoDiffXd form: between_knots says so and points to DmocProblem."""
    scene, world = _scene(tmp_path, BALL)
    helicopter = Helicopter(map="exp")
    problem = DiscreteUpdateProblem(helicopter, 4, np.concatenate([np.eye(4).ravel(), np.zeros(6)]), None)
    with pytest.raises(TypeError, match="DmocProblem"):
        add_clearance_constraints(problem, world, D_S, between_knots=2)


def test_segment_configurations_refuses_bad_input():
    maps = SE2.unchecked.tau("exp")
    g, xi = np.tile(np.eye(3), (3, 1, 1)), np.zeros((2, 3))
    assert segment_configurations(maps, g, xi, 0.1, 2).shape == (2, 3, 3, 3)
    for bad in (
        (g, xi, 0.1, 0),
        (g, xi, 0.1, 1.5),
        (g, xi, -0.1, 2),
        (g, xi, np.nan, 2),
        (g[:1], xi, 0.1, 2),
        (g, xi[:, :, None], 0.1, 2),
        (g, xi * np.nan, 0.1, 2),
    ):
        with pytest.raises(ValueError):
            segment_configurations(maps, *bad)


def test_segment_twists_refuses_bad_input():
    g = np.tile(np.eye(3), (3, 1, 1))
    assert segment_twists(SE2, "exp", g).shape == (2, 3)
    for group, name, bad in ((SE2, "log", g), (SE2, "exp", g[:1]), (SE3, "exp", g), (SE2, "cay", g * np.nan)):
        with pytest.raises(ValueError):
            segment_twists(group, name, bad)
