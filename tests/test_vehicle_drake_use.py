"""The vehicles and the planner as a Drake user meets them: the control port, collision geometry, scalar
types, local coordinates on the group, the planner's control signal, and docs that stand on their own.

Independent checks: a bare loop of `step` against the Diagram; analytic box/sphere distances against
SceneGraph's; scipy `expm`/`logm` and the matrix Cayley formula solved by numpy against `retract` and
`local`; central finite differences through `retract` against AutoDiffXd derivatives.
"""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.geometry import GeometryInstance, ProximityProperties, Role, SceneGraph, Sphere
from pydrake.math import RigidTransform
from pydrake.symbolic import Expression, Variable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource

from dgmc_drake.vehicles import Boat, Car, Helicopter, PointMass, RigidBody, Snakeboard, SymbolicNotSupported

VEHICLES = [RigidBody, Boat, Helicopter, PointMass, Car, Snakeboard]
LIE = [RigidBody, Boat, Helicopter, PointMass]
REPO = Path(__file__).resolve().parents[1]


def _rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _random_state(vehicle, rng):
    """A valid state away from the identity (random attitude and velocities)."""
    name = vehicle.group.name
    if isinstance(vehicle, (Car, Snakeboard)):
        theta = rng.uniform(-3, 3)
        g = np.array(
            [[np.cos(theta), -np.sin(theta), rng.normal()], [np.sin(theta), np.cos(theta), rng.normal()], [0, 0, 1.0]]
        )
        r, u = rng.uniform(-0.6, 0.6, 2), rng.normal(size=2)
        if isinstance(vehicle, Car):
            return vehicle.initial_state(g, r, u)
        return vehicle.initial_state(g, r, u, momentum=rng.normal())
    if name == "SO3":
        g = _rot(0, rng.uniform(-1, 1)) @ _rot(1, rng.uniform(-1, 1)) @ _rot(2, rng.uniform(-3, 3))
    elif name == "SE3":
        g = np.eye(4)
        g[:3, :3] = _rot(2, rng.uniform(-3, 3)) @ _rot(1, rng.uniform(-1, 1)) @ _rot(0, rng.uniform(-1, 1))
        g[:3, 3] = rng.normal(size=3)
    elif name == "SE2":
        theta = rng.uniform(-3, 3)
        g = np.array(
            [[np.cos(theta), -np.sin(theta), rng.normal()], [np.sin(theta), np.cos(theta), rng.normal()], [0, 0, 1.0]]
        )
    else:  # translations
        g = np.eye(vehicle.group.n)
        g[:-1, -1] = rng.normal(size=vehicle.group.n - 1)
    return vehicle.initial_state(g, rng.normal(size=vehicle.group.dim) * 0.5)


# ------------------------------------------------------------------------------------ hand-written algebra
def _hat(group_name, x):
    """The algebra matrix of coordinates x, written out here (not the library's hat)."""
    x = np.asarray(x, float)
    if group_name == "SO3":
        return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])
    if group_name == "SE3":
        X = np.zeros((4, 4))
        X[:3, :3], X[:3, 3] = _hat("SO3", x[:3]), x[3:]
        return X
    if group_name == "SE2":
        return np.array([[0, -x[0], x[1]], [x[0], 0, x[2]], [0, 0, 0.0]])
    X = np.zeros((len(x) + 1, len(x) + 1))  # translations
    X[:-1, -1] = x
    return X


def _vee(group_name, X):
    if group_name == "SO3":
        return np.array([X[2, 1], X[0, 2], X[1, 0]])
    if group_name == "SE3":
        return np.concatenate([_vee("SO3", X[:3, :3]), X[:3, 3]])
    if group_name == "SE2":
        return np.array([X[1, 0], X[0, 2], X[1, 2]])
    return X[:-1, -1]


def _cayley(X):
    """(I − X/2)⁻¹(I + X/2), by a numpy solve."""
    eye = np.eye(len(X))
    return np.linalg.solve(eye - X / 2, eye + X / 2)


def _cayley_inv(g):
    """X = 2(g − I)(g + I)⁻¹, the inverse of `_cayley`."""
    eye = np.eye(len(g))
    return 2 * np.linalg.solve((g + eye).T, (g - eye).T).T


# ------------------------------------------------------------------------------------ 1. the control port
@pytest.mark.parametrize("vehicle_type", VEHICLES)
def test_unconnected_control_port_raises_naming_the_vehicle_and_the_port(vehicle_type):
    vehicle = vehicle_type()
    builder = DiagramBuilder()
    builder.AddSystem(vehicle)
    simulator = Simulator(builder.Build())
    with pytest.raises(RuntimeError) as error:
        simulator.AdvanceTo(3 * vehicle.h)
    message = str(error.value)
    assert vehicle.get_name() in message and "'control'" in message and "not connected" in message
    assert "ConstantVectorSource" in message and "FixValue" in message


def test_fixed_zero_control_is_the_bare_loop_with_zero_control():
    """The helicopter with its port fixed at zero falls as the bare loop does (½ g t² ≈ 4.9 m in 1 s)."""
    helicopter = Helicopter()
    simulator = Simulator(helicopter)
    helicopter.GetInputPort("control").FixValue(simulator.get_mutable_context(), np.zeros(4))
    steps = round(1.0 / helicopter.h)
    simulator.AdvanceTo(steps * helicopter.h)
    state = simulator.get_context().get_discrete_state_vector().CopyToVector()
    bare = helicopter.simulate(helicopter.initial_state(), np.zeros((steps, 4)))[-1]
    np.testing.assert_array_equal(state, bare)
    assert helicopter.configuration(state)[2, 3] == pytest.approx(-0.5 * 9.81 * 1.0**2, rel=0.05)


# ------------------------------------------------------------------------------------ 2. collision geometry
def _scene_with_obstacle(vehicle, obstacle_radius, obstacle_at, **register):
    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph())
    builder.AddSystem(vehicle)
    source = builder.AddSystem(ConstantVectorSource(np.zeros(len(vehicle.control_names))))
    builder.Connect(source.get_output_port(), vehicle.GetInputPort("control"))
    vehicle.connect_geometry(builder, scene_graph, **register)
    user = scene_graph.RegisterSource("user")
    obstacle = GeometryInstance(RigidTransform(obstacle_at), Sphere(obstacle_radius), "ball")
    obstacle.set_proximity_properties(ProximityProperties())
    ball = scene_graph.RegisterAnchoredGeometry(user, obstacle)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return diagram, scene_graph, context, ball


def _pairs(scene_graph, diagram, context):
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    return query.ComputeSignedDistancePairwiseClosestPoints()


def test_vehicle_geometry_has_the_proximity_role_and_user_queries_measure_it():
    """Helicopter box (0.8, 0.25, 0.3) at (1, 0, 0) yawed 90°; ball of radius 0.5 at (5, 0, 0): the
    box's half extent along world x is then 0.125, so the distance is 5 − 1 − 0.125 − 0.5 = 3.375."""
    helicopter = Helicopter()
    diagram, scene_graph, context, ball = _scene_with_obstacle(helicopter, 0.5, [5.0, 0.0, 0.0])
    inspector = scene_graph.model_inspector()
    (body,) = helicopter.geometry_ids
    assert inspector.GetProperties(body, Role.kProximity) is not None
    assert inspector.GetProperties(body, Role.kIllustration) is not None
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = _rot(2, np.pi / 2), [1.0, 0.0, 0.0]
    helicopter.GetMyContextFromRoot(context).SetDiscreteState(helicopter.initial_state(g))
    (pair,) = _pairs(scene_graph, diagram, context)
    assert {pair.id_A, pair.id_B} == {body, ball}
    assert pair.distance == pytest.approx(5 - 1 - 0.125 - 0.5, abs=1e-9)
    # at the identity the half extent along x is 0.4
    helicopter.GetMyContextFromRoot(context).SetDiscreteState(helicopter.initial_state())
    (pair,) = _pairs(scene_graph, diagram, context)
    assert pair.distance == pytest.approx(5 - 0.4 - 0.5, abs=1e-9)


def test_several_shapes_with_poses_and_the_proximity_switch():
    point = PointMass(dimension=3)
    shapes = [(RigidTransform([1.0, 0.0, 0.0]), Sphere(0.2)), Sphere(0.1)]
    diagram, scene_graph, context, ball = _scene_with_obstacle(point, 0.5, [5.0, 0.0, 0.0], shape=shapes)
    offset, centre = point.geometry_ids
    distances = {(p.id_A if p.id_A != ball else p.id_B): p.distance for p in _pairs(scene_graph, diagram, context)}
    assert distances[offset] == pytest.approx(5 - 1 - 0.2 - 0.5, abs=1e-12)
    assert distances[centre] == pytest.approx(5 - 0.1 - 0.5, abs=1e-12)
    # moved to x = 2 by its state, the offset ball is 1.3 m away
    g = np.eye(4)
    g[0, 3] = 2.0
    point.GetMyContextFromRoot(context).SetDiscreteState(point.initial_state(g))
    distances = {(p.id_A if p.id_A != ball else p.id_B): p.distance for p in _pairs(scene_graph, diagram, context)}
    assert distances[offset] == pytest.approx(5 - 3 - 0.2 - 0.5, abs=1e-12)
    # illustration only: the queries do not see it
    hidden = PointMass(dimension=3)
    diagram, scene_graph, context, _ = _scene_with_obstacle(hidden, 0.5, [5.0, 0.0, 0.0], proximity=False)
    assert _pairs(scene_graph, diagram, context) == []
    with pytest.raises(TypeError, match="shape"):
        PointMass().register_geometry(SceneGraph(), shape=["not a shape"])
    with pytest.raises(ValueError, match=r"shape\[0\] pose .* not an element of SE3"):
        PointMass().register_geometry(SceneGraph(), shape=(2 * np.eye(4), Sphere(1.0)))
    one = PointMass()
    one.register_geometry(SceneGraph(), shape=(np.eye(4), Sphere(1.0)))  # one (pose, shape) pair
    assert len(one.geometry_ids) == 1


# ------------------------------------------------------------------------------------ 3. scalar types
@pytest.mark.parametrize("vehicle_type", VEHICLES)
def test_symbolic_input_is_one_clear_type_error(vehicle_type):
    vehicle = vehicle_type()
    state, m = vehicle.initial_state(), len(vehicle.control_names)
    symbolic_control = np.array([Variable(f"u{i}") for i in range(m)])
    symbolic_state = np.array([Expression(v) for v in state])
    name = {
        RigidBody: "RigidBody",
        Boat: "Boat",
        Helicopter: "Helicopter",
        PointMass: "PointMass",
        Car: "Car",
        Snakeboard: "Snakeboard",
    }[vehicle_type]
    for args, where in (((state, symbolic_control), "control"), ((symbolic_state, np.zeros(m)), "state")):
        with pytest.raises(
            TypeError, match=rf"^{name}\.step takes float or AutoDiffXd values, got symbolic \w+ entries in {where}"
        ):
            vehicle.step(*args)
    reason = "implicit \\(Newton iterations\\)" if vehicle_type in LIE else "branches on values"
    with pytest.raises(TypeError, match=reason):
        vehicle.simulate(state, symbolic_control[None])
    # float and AutoDiffXd still step, and agree
    control = np.full(m, 0.1)
    autodiff = vehicle.ToAutoDiffXd()
    value = ExtractValue(autodiff.step(InitializeAutoDiff(state).ravel(), control)).ravel()
    np.testing.assert_allclose(value, vehicle.step(state, control), atol=1e-12)


@pytest.mark.parametrize("vehicle_type", [Helicopter, Car])
def test_to_symbolic_says_the_conversions_are_float_and_autodiff_only(vehicle_type):
    vehicle = vehicle_type()
    for system in (vehicle, vehicle.ToAutoDiffXd()):
        with pytest.raises(SymbolicNotSupported, match="converts to float and AutoDiffXd only") as error:
            system.ToSymbolic()
        assert isinstance(error.value, TypeError) and isinstance(error.value, RuntimeError)  # as Drake's refusal
        assert system.ToSymbolicMaybe() is None


# ------------------------------------------------------------------------------------ 4. GoalRegion
@pytest.fixture(scope="module")
def point_mass_library():
    from dgmc_drake.planning import PointMassModel
    from dgmc_drake.planning.libraries import standard_library

    return standard_library(PointMassModel(), progress=False)


@pytest.fixture(scope="module")
def bugtrap():
    from dgmc_drake.geometry import load_scene
    from dgmc_drake.geometry.world import SceneWorld

    scene = load_scene("bugtrap")
    return scene, SceneWorld(scene)


def test_goal_region_takes_trim_objects_names_and_a_default(point_mass_library, bugtrap):
    from dgmc_drake.planning.roadmap import GoalRegion, Planner

    library, (scene, world) = point_mass_library, bugtrap
    model = library.model
    centre = scene.goal.configuration[:2, 2]
    rest = next(t for t in model.trims() if t.name == "rest")
    assert GoalRegion(centre, 0.6, (rest,)).trims == ("rest",)
    assert GoalRegion(centre, 0.6, [rest, "v0_1"]).trims == ("rest", "v0_1")
    assert GoalRegion(centre, 0.6, "rest").trims == ("rest",)  # one name, not its letters
    assert GoalRegion(centre, 0.6, rest).trims == ("rest",)
    start = model.element(scene.start.configuration[:2, 2])
    # the default is the library's rest trims: the trims whose reference velocity is zero
    default = Planner(library, world, start, GoalRegion(centre, 0.6))
    expected = tuple(t.name for t in model.trims() if not np.any(t.state[9:]))
    assert default.goal.trims == expected == ("rest",)
    Planner(library, world, start, GoalRegion(centre, 0.6, (library.trims["rest"],)))  # no "unhashable type"
    with pytest.raises(TypeError, match="trim names \\(str\\) or Trim objects.*int 0"):
        GoalRegion(centre, 0.6, (0,))
    with pytest.raises(TypeError, match="trim names"):
        GoalRegion(centre, 0.6, 3)
    with pytest.raises(ValueError, match="at least one trim"):
        GoalRegion(centre, 0.6, ())
    with pytest.raises(ValueError, match="goal trim 'hover'"):
        Planner(library, world, start, GoalRegion(centre, 0.6, "hover"))


# ------------------------------------------------------------------------------------ 5. retract and local
@pytest.mark.parametrize("vehicle_type", VEHICLES)
@pytest.mark.parametrize("chart", ["cay", "exp"])
def test_retract_and_local_are_exact_inverses(vehicle_type, chart):
    vehicle = vehicle_type()
    rng = np.random.default_rng(7)
    k = vehicle.group.dim
    expected = 2 * k if vehicle_type in LIE else 7 + (vehicle_type is Snakeboard)
    assert vehicle.tangent_size == expected
    for _ in range(5):
        x, y = _random_state(vehicle, rng), _random_state(vehicle, rng)
        delta = rng.normal(size=vehicle.tangent_size) * 0.7
        moved = vehicle.retract(x, delta, map=chart)
        assert np.abs(vehicle.local(moved, x, map=chart) - delta).max() < 1e-12
        assert np.abs(vehicle.retract(y, vehicle.local(x, y, map=chart), map=chart) - x).max() < 1e-12
        assert np.abs(vehicle.local(x, x, map=chart)).max() < 1e-14
        vehicle.step(moved)  # a state on the group: the step takes it


@pytest.mark.parametrize("vehicle_type", VEHICLES)
def test_retract_and_local_against_expm_logm_and_the_matrix_cayley_map(vehicle_type):
    vehicle = vehicle_type()
    name = vehicle.group.name
    rng = np.random.default_rng(3)
    x, y = _random_state(vehicle, rng), _random_state(vehicle, rng)
    delta = rng.normal(size=vehicle.tangent_size) * 0.7
    k = 3 if vehicle_type in (Car, Snakeboard) else vehicle.group.dim
    g, g_ref = vehicle.configuration(x), vehicle.configuration(y)
    relative = np.linalg.solve(g_ref, g)
    for chart, tau, tau_inv in (
        ("exp", scipy.linalg.expm, lambda m: np.real(scipy.linalg.logm(m))),
        ("cay", _cayley, _cayley_inv),
    ):
        moved = vehicle.retract(x, delta, map=chart)
        assert np.abs(vehicle.configuration(moved) - g @ tau(_hat(name, delta[:k]))).max() < 1e-12
        assert np.abs(vehicle.local(x, y, map=chart)[:k] - _vee(name, tau_inv(relative))).max() < 1e-9
    moved = vehicle.retract(x, delta)
    if vehicle_type in LIE:  # default: the vehicle's own map; the velocity is added
        assert np.abs(moved - vehicle.retract(x, delta, map=vehicle.map)).max() == 0
        assert np.abs(vehicle.velocity(moved) - vehicle.velocity(x) - delta[k:]).max() < 1e-15
    else:  # default exp; r and u added, ξ recomputed from the constraints (3.41), (3.42)
        assert np.abs(moved - vehicle.retract(x, delta, map="exp")).max() == 0
        r, u, xi = vehicle.shape(moved), vehicle.shape_velocity(moved), vehicle.velocity(moved)
        assert (
            np.abs(r - vehicle.shape(x) - delta[-4:-2]).max() < 1e-15
            and np.abs(u - vehicle.shape_velocity(x) - delta[-2:]).max() < 1e-15
        )
        if vehicle_type is Car:
            rho, l = vehicle.wheel_radius, vehicle.axle_distance
            np.testing.assert_allclose(xi, [rho / l * r[1] * u[0], rho * u[0], 0.0], atol=1e-15)
        else:
            c = -vehicle.velocity(x)[1] + delta[3]
            np.testing.assert_allclose(xi, [c * np.tan(r[1]) / vehicle.half_length, -c, 0.0], atol=1e-15)
            np.testing.assert_allclose(
                vehicle.momentum(moved),
                2 * vehicle.mass * vehicle.half_length * c + vehicle.rotor_inertia * np.sin(2 * r[1]) * u[0],
                rtol=1e-13,
            )


def test_membership_tolerance_is_documented():
    from dgmc_drake.lie import MEMBERSHIP_TOLERANCE
    from dgmc_drake.vehicles import LieGroupVehicle, NonholonomicVehicle, VehicleSystem

    assert MEMBERSHIP_TOLERANCE == 1e-6
    for cls in (LieGroupVehicle, NonholonomicVehicle):
        doc = cls.__doc__ + (__import__(cls.__module__, fromlist=["x"]).__doc__ or "")
        assert "MEMBERSHIP_TOLERANCE" in doc and "1e-6" in doc, cls
    assert "retract" in VehicleSystem.__doc__


@pytest.mark.parametrize(
    "vehicle_type, control", [(Helicopter, [9.0, 0.3, 0.05, -0.02]), (Car, [0.4, 0.3]), (Snakeboard, [0.2, -0.1])]
)
def test_finite_differences_through_retract_where_raw_entries_are_refused(vehicle_type, control):
    """∂ local(step(retract(x, δ)), x⁺)/∂δ at δ = 0: central differences through `retract` against
    AutoDiffXd through the same maps (Cayley chart, rational: it takes AutoDiffXd)."""
    vehicle = vehicle_type()
    x = _random_state(vehicle, np.random.default_rng(11))
    raw = x.copy()
    raw[0] += 1e-6  # a rotation entry: RᵀR − I is off by 2e-6
    with pytest.raises(ValueError, match=f"not an element of {vehicle.group.name}"):
        vehicle.step(raw, control)
    following = vehicle.step(x, control)
    m, eps = vehicle.tangent_size, 1e-6
    fd = np.empty((m, m))
    for i in range(m):
        e = np.zeros(m)
        e[i] = eps
        plus = vehicle.local(vehicle.step(vehicle.retract(x, e, map="cay"), control), following, map="cay")
        minus = vehicle.local(vehicle.step(vehicle.retract(x, -e, map="cay"), control), following, map="cay")
        fd[:, i] = (plus - minus) / (2 * eps)
    autodiff = vehicle.ToAutoDiffXd()
    delta = InitializeAutoDiff(np.zeros(m)).ravel()
    out = autodiff.local(autodiff.step(autodiff.retract(x, delta, map="cay"), control), following, map="cay")
    exact = ExtractGradient(out)
    assert np.abs(ExtractValue(out)).max() < 1e-12
    assert np.abs(fd - exact).max() < 1e-6 * max(1.0, np.abs(exact).max()), np.abs(fd - exact).max()


# ------------------------------------------------------------------------------------ 6. Plan.controls_piecewise
def test_plan_controls_piecewise_drives_the_vehicle_to_the_plans_end(point_mass_library, bugtrap):
    from dgmc_drake.planning.roadmap import GoalRegion, Planner

    library, (scene, world) = point_mass_library, bugtrap
    model = library.model
    planner = Planner(
        library,
        world,
        model.element(scene.start.configuration[:2, 2]),
        GoalRegion(scene.goal.configuration[:2, 2], 0.6, ("rest",)),
        seed=1,
        margin=0.05,
    )
    plan = planner.run(max_iterations=400)
    assert plan is not None and len(plan.segments) > 1
    signal = plan.controls_piecewise(model.vehicle)
    with pytest.raises(ValueError, match="steps at h = 0.05 s, the plan's primitives at h = 0.1 s"):
        plan.controls_piecewise(PointMass(dimension=2, h=0.05))
    with pytest.raises(ValueError, match="takes controls"):
        plan.controls_piecewise(Boat(h=model.h))
    h, controls = model.h, plan.controls
    for k in (0, 1, len(controls) // 2, len(controls) - 1):
        for fraction in (0.0, 0.5, 0.999):
            np.testing.assert_array_equal(signal.value((k + fraction) * h).ravel(), controls[k])
    vehicle = model.vehicle
    builder = DiagramBuilder()
    builder.AddSystem(vehicle)
    source = builder.AddSystem(TrajectorySource(signal))
    builder.Connect(source.get_output_port(), vehicle.GetInputPort("control"))
    simulator = Simulator(builder.Build())
    context = vehicle.GetMyContextFromRoot(simulator.get_mutable_context())
    context.SetDiscreteState(plan.states[0])
    simulator.AdvanceTo(plan.duration)  # updates at t_0..t_{K−1}
    final = context.get_discrete_state_vector().CopyToVector()
    assert np.abs(final - plan.states[-1]).max() < 1e-9
    np.testing.assert_array_equal(final, vehicle.simulate(plan.states[0], controls)[-1])  # the bare loop
    empty = type(plan)(library, [], 0.0)
    with pytest.raises(ValueError, match="no segments"):
        empty.controls_piecewise()


# ------------------------------------------------------------------------------------ 7. no dangling references
def test_docs_do_not_point_at_a_missing_design_document():
    """No docstring or comment of the package, the programs or the tutorials (nor the README or its docs/ pages) names
    DESIGN.md, which does not exist (tests that assert its absence may name it)."""
    others = ("dgmc_drake/optimization/", "dgmc_drake/geometry/constraints.py")  # fixed by their owners
    docs = sorted((REPO / "docs").glob("*.md"))  # the reference pages moved out of the README
    assert docs
    files = (
        [REPO / "README.md"]
        + docs
        + [p for folder in ("dgmc_drake", "programs", "tutorials") for p in sorted((REPO / folder).glob("**/*.py"))]
    )
    offenders = [
        p.relative_to(REPO).as_posix()
        for p in files
        if not p.relative_to(REPO).as_posix().startswith(others) and "DESIGN.md" in p.read_text(encoding="utf-8")
    ]
    assert not (REPO / "DESIGN.md").exists()
    assert offenders == []
