"""Vehicles on Lie groups: convergence to their continuous equations, and the Drake systems.

Reference: the continuous Euler–Poincaré equations of each vehicle (its `continuous_dynamics`,
written from the thesis' ODEs independently of the discrete update) integrated by solve_ivp
(DOP853, rtol 1e-10, atol 1e-12). The discrete controls are sampled at segment midpoints, the
quadrature point of the midpoint rule, so the expected order is 2 for both maps.
"""

import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, SceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain
from scipy.integrate import solve_ivp

from dgmc_drake.lie import SE3, SO3
from dgmc_drake.vehicles import Boat, Car, Helicopter, PointMass, RigidBody, Snakeboard

T = 2.0


def rigid_body_case(h, tau):
    return RigidBody(inertia=np.diag([1.0, 2.0, 3.5]), h=h, map=tau), lambda t: np.array(
        [np.sin(t), np.cos(2 * t), 0.5]
    )


def boat_case(h, tau):
    return Boat(wind=(0.4, -0.3), h=h, map=tau), lambda t: np.array([1.0 + np.sin(t), 0.5 + 0.3 * np.cos(3 * t)])


def helicopter_case(h, tau):
    # Near hover with the blades moving: collective ≈ g, small yaw and blade angles.
    return Helicopter(h=h, map=tau), lambda t: np.array(
        [9.81 + np.sin(t), 0.2 * np.cos(t), 0.05 * np.sin(2 * t), -0.04 * np.cos(t)]
    )


def point_mass_case(h, tau):
    # Below the speed limit (10 m/s), so the update is the plain variational one.
    return PointMass(dimension=3, max_speed=10.0, h=h), lambda t: np.array([np.sin(t), np.cos(2 * t), -0.5])


CASES = {"rigid_body": rigid_body_case, "boat": boat_case, "helicopter": helicopter_case, "point_mass": point_mass_case}
START = {
    "rigid_body": ([0.3, -0.2, 0.9], [1.0, 0.3, -2.0]),
    "boat": ([0.4, 1.0, -2.0], [0.2, 1.0, 0.1]),
    "helicopter": ([0.1, 0.2, -0.3, 1.0, 2.0, 3.0], [0.2, -0.1, 0.3, 2.0, 0.5, -0.2]),
    "point_mass": ([1.0, -2.0, 0.5], [0.5, 0.2, -0.1]),
}


def reference(vehicle, g0, nu0, control):
    n = vehicle.group.n

    def rhs(t, y):
        g_dot, xi_dot = vehicle.continuous_dynamics(y[: n * n].reshape(n, n), y[n * n :], control(t))
        return np.concatenate([g_dot.ravel(), xi_dot])

    solution = solve_ivp(rhs, (0, T), np.concatenate([g0.ravel(), nu0]), method="DOP853", rtol=1e-10, atol=1e-12)
    return solution.y[: n * n, -1].reshape(n, n), solution.y[n * n :, -1]


def discrete(vehicle, g0, nu0, control):
    state = vehicle.initial_state(g0, nu0)
    h = vehicle.h
    for k in range(int(round(T / h))):
        state = vehicle.step(state, control((k + 0.5) * h))
    return vehicle.configuration(state), vehicle.velocity(state)


@pytest.mark.parametrize("tau", ["cay", "exp"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_second_order_convergence_to_the_continuous_equations(name, tau):
    errors = []
    for h in (0.02, 0.01, 0.005):
        vehicle, control = CASES[name](h, tau)
        x0, nu0 = START[name]
        g0 = vehicle.group.exp(np.array(x0))
        g_ref, nu_ref = reference(vehicle, g0, np.array(nu0), control)
        g, nu = discrete(vehicle, g0, np.array(nu0), control)
        scale = 1 + max(np.abs(g_ref).max(), np.abs(nu_ref).max())
        errors.append(max(np.abs(g - g_ref).max(), np.abs(nu - nu_ref).max()) / scale)
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.85) & (orders < 2.15)), (errors, orders)
    # Relative errors at h = 0.005 measured: boat 3e-7, rigid body 2e-4, helicopter 3e-3 (its small
    # inertia and the rotor lever make it fast).
    assert errors[-1] < 5e-3


def test_leaf_system_matches_the_bare_integrator_step_for_step():
    # A rigid body under a damping controller (an ordinary Drake MatrixGain on the velocity port).
    body = RigidBody(h=0.01)
    builder = DiagramBuilder()
    plant = builder.AddSystem(body)
    gain = builder.AddSystem(MatrixGain(-0.5 * np.eye(3)))
    builder.Connect(plant.GetOutputPort("velocity"), gain.get_input_port())
    builder.Connect(gain.get_output_port(), plant.GetInputPort("control"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    x0 = body.initial_state(SO3.exp(np.array([0.3, -0.2, 0.9])), [1.0, 0.3, -2.0])
    context.SetDiscreteState(x0)
    bare = [x0]
    for _ in range(50):
        bare.append(body.step(bare[-1], -0.5 * body.velocity(bare[-1])))
    for k in (1, 10, 50):
        simulator.AdvanceTo(k * body.h)
        # Periodic updates at t = 0, h, …, (k−1)h have happened by t = kh.
        np.testing.assert_array_equal(context.get_discrete_state_vector().CopyToVector(), bare[k])
    pose = plant.GetOutputPort("pose").Eval(context)
    np.testing.assert_allclose(pose.rotation().matrix(), body.configuration(bare[50]), atol=0)


@pytest.mark.parametrize("vehicle_type", [RigidBody, Boat, Helicopter, PointMass, Car, Snakeboard])
def test_each_vehicle_simulates_in_a_diagram_and_draws_in_meshcat(vehicle_type, meshcat):
    vehicle = vehicle_type()
    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph())
    plant = builder.AddSystem(vehicle)
    control = {
        RigidBody: [0.1, 0.0, -0.1],
        Boat: [1.0, 0.8],
        Helicopter: [9.81, 0.0, 0.02, 0.0],
        PointMass: [1.0, -0.5],
        Car: [0.1, 0.3],
        Snakeboard: [0.05, 0.02],
    }[vehicle_type]
    source = builder.AddSystem(ConstantVectorSource(np.array(control)))
    builder.Connect(source.get_output_port(), plant.GetInputPort("control"))
    vehicle.connect_geometry(builder, scene_graph)
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(20 * vehicle.h)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    expected = vehicle.simulate(vehicle.initial_state(), np.tile(control, (20, 1)))[-1]
    np.testing.assert_array_equal(plant.GetOutputPort("state").Eval(context), expected)
    assert meshcat.HasPath(f"/drake/visualizer/{vehicle.get_name()}_body/{vehicle.get_name()}_shape")


@pytest.mark.parametrize(
    "vehicle",
    [
        RigidBody(h=0.02, map="exp"),
        Boat(wind=(0.3, -0.1)),
        Helicopter(mass=1.3),
        PointMass(dimension=3),
        Car(axle_distance=0.6),
        Snakeboard(rotor_inertia=0.2),
    ],
    ids=lambda v: v.get_name(),
)
def test_a_pickled_vehicle_is_rebuilt_from_its_parameters_and_steps_identically(vehicle):
    import pickle

    vehicle.set_name(f"my_{vehicle.get_name()}")
    copy = pickle.loads(pickle.dumps(vehicle))
    assert type(copy) is type(vehicle) and copy is not vehicle and copy.get_name() == vehicle.get_name()
    assert repr(copy.parameters()) == repr(vehicle.parameters())
    rng = np.random.default_rng(3)
    controls = 0.1 * rng.normal(size=(10, len(vehicle.control_names)))
    if isinstance(vehicle, Helicopter):
        controls[:, 0] += vehicle.mass * vehicle.gravity
    np.testing.assert_array_equal(
        copy.simulate(copy.initial_state(), controls), vehicle.simulate(vehicle.initial_state(), controls)
    )


def test_a_pickled_autodiff_vehicle_is_rebuilt_in_a_fresh_process():
    """A worker process has never instantiated the AutoDiff template: the pickle must name the template
    and the scalar type, not the lazily made instantiation class."""
    import pickle
    import subprocess
    import sys

    from pydrake.autodiffutils import AutoDiffXd

    from dgmc_drake.vehicles import Boat_

    boat = Boat_[AutoDiffXd](wind=(0.2, 0.0))
    data = pickle.dumps(boat)
    assert repr(pickle.loads(data).parameters()) == repr(boat.parameters())
    check = (
        "import pickle, sys; v = pickle.loads(sys.stdin.buffer.read()); "
        "print(type(v).__name__, v.get_name(), [float(w) for w in v.parameters()['wind']])"
    )
    out = subprocess.run([sys.executable, "-c", check], input=data, capture_output=True, check=True).stdout.decode()
    assert out.split() == ["Boat_𝓣AutoDiffXd𝓤", "boat", "[0.2,", "0.0]"]


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat(MeshcatParams(host="localhost"))


def test_parameters_are_validated():
    with pytest.raises(ValueError, match="mass must be a positive finite number, got -1"):
        Helicopter(mass=-1)
    with pytest.raises(ValueError, match="inertia must be symmetric"):
        Helicopter(inertia=[[1, 0.2, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match="damping must be positive definite"):
        Boat(damping=np.diag([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="h must be a positive finite number, got -0.1"):
        RigidBody(h=-0.1)
    with pytest.raises(ValueError, match="tau: map name must be one of"):
        Boat(map="rk4")
    with pytest.raises(ValueError, match=r"control must have shape \(\.\.\., 2\)"):
        Boat().step(Boat().initial_state(), [1.0])
    with pytest.raises(ValueError, match=r"state must have shape \(\.\.\., 22\)"):
        Helicopter().step(np.zeros(5))
    with pytest.raises(ValueError, match="wind must be a finite"):
        Boat(wind=(np.nan, 0.0))


def test_helicopter_covectors_follow_the_rotor_geometry():
    # Thrust of m·u_c along n(φ) = R_y(φ_p) R_x(φ_r) e_z applied at the hub r_t = (0, 0, d_t):
    # the wrench (r_t × F, F), computed here from the geometry with Drake's rotations.
    from pydrake.math import RotationMatrix

    helicopter = Helicopter(mass=2.0)
    pitch, roll = 0.3, -0.2
    n = (RotationMatrix.MakeYRotation(pitch) @ RotationMatrix.MakeXRotation(roll)).matrix() @ [0, 0, 1]
    force = 2.0 * n
    torque = np.cross([0, 0, helicopter.rotor_height], force)
    np.testing.assert_allclose(
        helicopter.control_covectors(pitch, roll)[:, 0], np.concatenate([torque, force]), atol=1e-15
    )
    tail = 2.0 * np.array([0, -1, 0])
    np.testing.assert_allclose(
        helicopter.control_covectors(pitch, roll)[:, 1],
        np.concatenate([np.cross([-helicopter.tail_arm, 0, 0], tail), tail]),
        atol=1e-15,
    )
    # Hover: collective g with level blades balances gravity exactly.
    state = helicopter.initial_state()
    for _ in range(10):
        state = helicopter.step(state, [helicopter.gravity, 0, 0, 0])
    np.testing.assert_allclose(state, helicopter.initial_state(), atol=1e-14)
    assert SE3.is_element(helicopter.configuration(state))


def test_point_mass_is_exact_for_constant_force_and_respects_its_speed_limit():
    mass = PointMass(dimension=2, mass=2.0, max_speed=3.0, h=0.1)
    state = mass.initial_state(mass.group.exp(np.array([1.0, -1.0])), [0.5, 0.0])
    force = np.array([0.4, 0.2])
    states = mass.simulate(state, np.tile(force, (20, 1)))
    t = 2.0  # still below the limit: |v| = |(0.5, 0) + F t/m| < 3
    np.testing.assert_allclose(
        mass.position(states[-1]), [1.0, -1.0] + np.array([0.5, 0.0]) * t + force * t**2 / 4, atol=1e-13
    )
    states = mass.simulate(states[-1], np.tile([5.0, -5.0], (200, 1)))
    speeds = np.linalg.norm([mass.velocity(x) for x in states], axis=1)
    assert speeds.max() <= 3.0 + 1e-12 and abs(speeds[-1] - 3.0) < 1e-12
    steps = np.linalg.norm(np.diff([mass.position(x) for x in states], axis=0), axis=1)
    assert steps.max() <= 3.0 * mass.h + 1e-12
    with pytest.raises(ValueError, match="dimension must be 2 or 3, got 4"):
        PointMass(dimension=4)
    with pytest.raises(ValueError, match="max_speed must be a positive finite number"):
        PointMass(max_speed=0.0)


@pytest.mark.parametrize("vehicle_type", [RigidBody, Boat, Helicopter, PointMass, Car, Snakeboard])
def test_autodiff_versions_give_the_derivatives_of_the_step(vehicle_type):
    # ToAutoDiffXd (TemplateSystem): the periodic update on AutoDiffXd equals the float step in value,
    # and its derivatives (implicit function theorem through Newton) equal central differences of it
    # (step 1e-7 keeps perturbed rotations within the membership tolerance; FD error ≈ 1e-9).
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    vehicle = vehicle_type()
    controls = {
        RigidBody: [0.1, 0.2, 0.3],
        Boat: [1.0, 0.5],
        Helicopter: [9.0, 0.3, 0.05, -0.02],
        PointMass: [0.3, -0.1],
        Car: [0.05, 0.3],
        Snakeboard: [0.04, 0.02],
    }
    if vehicle_type is Car:
        x0 = vehicle.initial_state(shape=[0.1, 0.2], shape_velocity=[3.0, 0.5])
    elif vehicle_type is Snakeboard:
        x0 = vehicle.initial_state(shape=[0.1, 0.3], shape_velocity=[2.0, 0.2], momentum=0.4)
    else:
        x0 = vehicle.initial_state(velocity=0.3 * np.arange(1, vehicle.group.dim + 1) / vehicle.group.dim)
    u0 = np.array(controls[vehicle_type])
    autodiff = vehicle.ToAutoDiffXd()
    context = autodiff.CreateDefaultContext()
    z = InitializeAutoDiff(np.concatenate([x0, u0])).ravel()
    context.SetDiscreteState(z[: len(x0)])
    autodiff.get_input_port(0).FixValue(context, z[len(x0) :])
    updated = autodiff.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    np.testing.assert_allclose(ExtractValue(updated).ravel(), vehicle.step(x0, u0), atol=1e-15)
    eps, n = 1e-7, len(x0)
    numeric = np.zeros((n, n + len(u0)))
    for i in range(n + len(u0)):
        e = np.zeros(n + len(u0))
        e[i] = eps
        plus, minus = np.concatenate([x0, u0]) + e, np.concatenate([x0, u0]) - e
        numeric[:, i] = (vehicle.step(plus[:n], plus[n:]) - vehicle.step(minus[:n], minus[n:])) / (2 * eps)
    np.testing.assert_allclose(ExtractGradient(updated), numeric, atol=2e-8)


def test_drake_linearizes_the_helicopter_at_hover():
    # Drake's Linearize (which converts the system to AutoDiffXd) at the hover equilibrium gives the
    # discrete (A, B) of the step, checked against central differences of `step`.
    from pydrake.systems.primitives import Linearize

    helicopter = Helicopter()
    hover = np.array([helicopter.gravity, 0.0, 0.0, 0.0])
    context = helicopter.CreateDefaultContext()
    helicopter.get_input_port(0).FixValue(context, hover)
    linear = Linearize(
        helicopter,
        context,
        input_port_index=helicopter.GetInputPort("control").get_index(),
        output_port_index=helicopter.GetOutputPort("state").get_index(),
    )
    assert linear.time_period() == helicopter.h
    x0, eps = helicopter.initial_state(), 1e-7
    A = np.column_stack(
        [
            (helicopter.step(x0 + eps * e, hover) - helicopter.step(x0 - eps * e, hover)) / (2 * eps)
            for e in np.eye(len(x0))
        ]
    )
    B = np.column_stack(
        [(helicopter.step(x0, hover + eps * e) - helicopter.step(x0, hover - eps * e)) / (2 * eps) for e in np.eye(4)]
    )
    np.testing.assert_allclose(linear.A(), A, atol=2e-8)
    np.testing.assert_allclose(linear.B(), B, atol=2e-8)
    assert np.abs(linear.B()[16 + 3, 2]) > 0.1  # blade pitch accelerates forward flight


@pytest.mark.parametrize("vehicle_type", [RigidBody, Boat, Helicopter, PointMass, Car, Snakeboard])
def test_parameters_are_json_ready_for_result_files(vehicle_type):
    import json

    from dgmc_drake.results import to_jsonable

    parameters = json.loads(json.dumps(to_jsonable(vehicle_type(h=0.02).parameters())))
    assert parameters["h"] == 0.02


def test_named_state_slices_match_the_accessors():
    """`state_index(name)` against the vehicles' own accessors (configuration, velocity, shape, ...)."""
    from dgmc_drake.vehicles import Boat, Car, Helicopter, Snakeboard

    for vehicle in (Boat(), Helicopter(), Car(), Snakeboard()):
        state = np.arange(vehicle.state_size, dtype=float)
        n = vehicle.group.n
        assert np.array_equal(state[vehicle.state_index("configuration")].reshape(n, n), vehicle.configuration(state))
        assert np.array_equal(state[vehicle.state_index("velocity")], vehicle.velocity(state))
        with pytest.raises(ValueError, match="has no state entry 'nope'; its names: configuration, velocity"):
            vehicle.state_index("nope")
    for vehicle in (Car(), Snakeboard()):
        state = np.arange(vehicle.state_size, dtype=float)
        assert np.array_equal(state[vehicle.state_index("shape")], vehicle.shape(state))
        assert np.array_equal(state[vehicle.state_index("shape_velocity")], vehicle.shape_velocity(state))
        for i, (r, u) in enumerate(zip(vehicle.shape_names, vehicle.shape_velocity_names)):
            assert state[vehicle.state_index(r)] == vehicle.shape(state)[i]
            assert state[vehicle.state_index(u)] == vehicle.shape_velocity(state)[i]
    car = Car()
    assert (car.state_index("steering"), car.state_index("wheel_rate"), car.state_index("steering_rate")) == (
        13,
        14,
        15,
    )
