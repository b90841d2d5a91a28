"""Closed loop on the group: the vehicles' tangent linearisation against central differences on the group,
LQR about the helicopter's hover and a turning trim in a Simulator Diagram, TVLQR along a trajectory (its
Riccati recursion against Drake's DARE, and its tracking under a perturbed start), and clear errors."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import DiscreteTimeLinearQuadraticRegulator
from pydrake.systems.framework import DiagramBuilder

from dgmc_drake.control import OrnsteinUhlenbeckForce, TangentLqr, Tvlqr, check_stabilizable
from dgmc_drake.vehicles import Boat, Car, Helicopter, PointMass, RigidBody, Snakeboard

VEHICLES = [Helicopter(), Helicopter(map="exp"), Boat(), Car(), Snakeboard(), RigidBody(), PointMass(dimension=3)]


def _local_difference(vehicle, state, control, step=1e-6):
    """(A, B) by central differences of local(step(retract(x, ±εe), u), step(x, u)) (and of u ± εe)."""
    reference = vehicle.step(state, control)
    d, m = vehicle.tangent_size, len(control)

    def out(x, u):
        return vehicle.local(vehicle.step(x, u), reference)

    A = np.column_stack(
        [
            (out(vehicle.retract(state, step * e), control) - out(vehicle.retract(state, -step * e), control))
            / (2 * step)
            for e in np.eye(d)
        ]
    )
    B = np.column_stack(
        [(out(state, control + step * e) - out(state, control - step * e)) / (2 * step) for e in np.eye(m)]
    )
    return A, B


@pytest.mark.parametrize("vehicle", VEHICLES, ids=lambda v: f"{v.get_name()}-{getattr(v, 'map', '')}")
def test_linearize_matches_central_differences_on_the_group(vehicle):
    """Exact through AutoDiffXd: within 1e-6 relative of central differences taken by retract/local, at a
    random state and control."""
    rng = np.random.default_rng(4)
    base = (
        vehicle.initial_state()
        if not isinstance(vehicle, (Car, Snakeboard))
        else vehicle.initial_state(shape=(0.2, 0.3), shape_velocity=(1.0, 0.2))
    )
    state = vehicle.retract(base, 0.3 * rng.normal(size=vehicle.tangent_size))
    control = rng.normal(size=len(vehicle.control_names))
    A, B = vehicle.linearize(state, control)
    assert A.shape == (vehicle.tangent_size,) * 2 and B.shape == (vehicle.tangent_size, len(control))
    A_fd, B_fd = _local_difference(vehicle, state, control)
    assert np.abs(A - A_fd).max() <= 1e-6 * max(1.0, np.abs(A).max())
    assert np.abs(B - B_fd).max() <= 1e-6 * max(1.0, np.abs(B).max())


def test_linearize_follows_a_changed_model():
    """After `Boat.set_wind` the linearisation is that of a boat built with the new wind (no stale copy)."""
    boat = Boat()
    x, u = np.concatenate([np.eye(3).ravel(), [0.1, 0.5, 0.0]]), np.array([1.0, 2.0])
    boat.linearize(x, u)
    boat.set_wind((3.0, -2.0))
    A, B = boat.linearize(x, u)
    A_new, B_new = Boat(wind=(3.0, -2.0)).linearize(x, u)
    assert np.array_equal(A, A_new) and np.array_equal(B, B_new)


def test_linearize_refuses_states_off_the_group_and_non_finite_input():
    heli = Helicopter()
    x = heli.initial_state()
    off = x.copy()
    off[0] += 1e-3
    with pytest.raises(ValueError, match="configuration"):
        heli.linearize(off, np.zeros(4))
    with pytest.raises(ValueError):
        heli.linearize(x, [np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="control"):
        heli.linearize(x, np.zeros(3))


def _hover_weights():
    return np.concatenate([np.full(6, 10.0), np.ones(6)]), np.ones(4)


def _closed_loop(vehicle, controller, start, duration):
    """The vehicle's state after ``duration`` s in a Diagram with ``controller`` closing the loop."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(vehicle)
    builder.AddSystem(controller)
    builder.Connect(plant.GetOutputPort("state"), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("control"), plant.GetInputPort("control"))
    simulator = Simulator(builder.Build())
    plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()).SetDiscreteState(start)
    simulator.AdvanceTo(duration)
    return plant.GetMyContextFromRoot(simulator.get_context()).get_discrete_state_vector().CopyToVector()


@pytest.mark.parametrize("v, omega", [((0.0, 0.0, 0.0), 0.0), ((3.0, 0.0, 0.0), 0.5)], ids=["hover", "turning-trim"])
def test_lqr_recovers_the_helicopter_from_an_offset_in_a_diagram(v, omega):
    """About the hover and about a turning trim (3 m/s, 0.5 rad/s): from 1 m and 0.3 rad off, the closed loop
    returns to the reference within 1e-3 in 8 s; open loop, the offset stays or grows. One gain serves the whole
    trim (the helicopter's dynamics are invariant under yaw and translation)."""
    heli = Helicopter()
    trim = heli.trim(np.array(v), omega, model="discrete")
    x0, u0 = trim.state(), trim.controls
    Q, R = _hover_weights()
    lqr = TangentLqr(heli, x0, u0, Q, R)
    assert lqr.equilibrium == (omega == 0.0 and not any(v))
    assert lqr.invariance_error(5) < 1e-12
    assert np.abs(np.linalg.eigvals(lqr.A - lqr.B @ lqr.K)).max() < 1
    offset = np.concatenate([[0.1, -0.1, 0.3], [1.0, -0.5, 0.8], np.zeros(6)])
    start = heli.retract(x0, offset)
    steps = int(round(8.0 / heli.h))
    closed = _closed_loop(Helicopter(), lqr, start, 8.0)
    assert np.abs(heli.local(closed, lqr.reference(steps))).max() < 1e-3
    opened = heli.simulate(start, np.tile(u0, (steps, 1)))[-1]
    assert np.abs(heli.local(opened, lqr.reference(steps))).max() > 0.5


def test_tvlqr_recursion_converges_to_drakes_dare_on_a_long_hover():
    """Along a long hover (an LTI nominal) the recursion's first gain is the infinite-horizon one that Drake's
    DiscreteTimeLinearQuadraticRegulator gives for the same (A, B, Q, R)."""
    heli = Helicopter(h=0.05)
    trim = heli.trim(np.zeros(3), 0.0, model="discrete")
    Q, R = _hover_weights()
    tvlqr = Tvlqr(heli, trim.state(), np.tile(trim.controls, (400, 1)), Q, R)
    A, B = heli.linearize(trim.state(), trim.controls)
    K, S = DiscreteTimeLinearQuadraticRegulator(A, B, np.diag(Q), np.diag(R))
    assert np.abs(tvlqr.gains[0] - K).max() < 1e-6 * np.abs(K).max()
    assert np.abs(tvlqr.S[0] - S).max() < 1e-6 * np.abs(S).max()
    np.testing.assert_allclose(tvlqr.states, np.tile(trim.state(), (401, 1)), atol=1e-12)


def test_tvlqr_tracks_a_maneuver_from_a_perturbed_start():
    """The boat's turn under its own thrust: from a start 0.36 m and 0.2 rad off, TVLQR ends within 1 mm of the
    nominal's end (to 1e-3 in every local coordinate), where the open-loop controls miss by more than 1 m."""
    boat = Boat(h=0.1)
    start = np.concatenate([np.eye(3).ravel(), np.zeros(3)])
    controls = np.column_stack([np.linspace(4.0, -4.0, 60), np.linspace(2.0, -2.0, 60)])
    Q, R = np.concatenate([np.full(3, 20.0), np.ones(3)]), 0.1 * np.ones(2)
    tvlqr = Tvlqr(boat, start, controls, Q, R, Qf=100 * np.eye(6))
    assert tvlqr.gains.shape == (60, 2, 6) and tvlqr.N == 60
    perturbed = boat.retract(start, np.array([0.2, 0.3, -0.2, 0.0, 0.0, 0.0]))
    closed = _closed_loop(Boat(h=0.1), tvlqr, perturbed, 6.0)
    end = tvlqr.states[-1]
    assert np.abs(boat.local(closed, end)).max() < 1e-3
    opened = boat.simulate(perturbed, controls)[-1]
    assert np.linalg.norm(boat.local(opened, end)[1:3]) > 1.0


def test_control_bounds_clip_the_output():
    heli = Helicopter()
    trim = heli.trim(np.zeros(3), 0.0, model="discrete")
    Q, R = _hover_weights()
    lower, upper = trim.controls - 0.1, trim.controls + 0.1
    lqr = TangentLqr(heli, trim.state(), trim.controls, Q, R, control_bounds=(lower, upper))
    far = heli.retract(trim.state(), np.concatenate([np.zeros(3), [5.0, -5.0, 5.0], np.zeros(6)]))
    u = lqr.control(far)
    assert (
        np.all(u >= lower - 1e-15)
        and np.all(u <= upper + 1e-15)
        and np.any(np.isclose(u, lower) | np.isclose(u, upper))
    )


def test_riccati_preconditions_and_bad_weights_are_clear_errors():
    heli = Helicopter()
    trim = heli.trim(np.zeros(3), 0.0, model="discrete")
    x0, u0 = trim.state(), trim.controls
    A, B = heli.linearize(x0, u0)
    Q, R = _hover_weights()
    with pytest.raises(ValueError, match="not stabilisable"):
        check_stabilizable(A, np.zeros_like(B), np.diag(Q))
    with pytest.raises(ValueError, match="not detectable"):
        check_stabilizable(A, B, np.zeros((12, 12)))
    with pytest.raises(ValueError, match="Q must be 12×12"):
        TangentLqr(heli, x0, u0, np.eye(3), R)
    with pytest.raises(ValueError, match="R must be positive definite"):
        TangentLqr(heli, x0, u0, Q, np.zeros(4))
    with pytest.raises(ValueError, match="symmetric"):
        TangentLqr(heli, x0, u0, np.triu(np.ones((12, 12))), R)
    with pytest.raises(ValueError, match="controls"):
        Tvlqr(heli, x0, np.zeros((5, 3)), Q, R)
    with pytest.raises(ValueError, match="control_bounds"):
        TangentLqr(heli, x0, u0, Q, R, control_bounds=(np.ones(4), np.zeros(4)))
    with pytest.raises(ValueError, match="control_bounds"):
        Tvlqr(heli, x0, np.tile(u0, (5, 1)), Q, R, control_bounds=(np.zeros(3), np.ones(3)))
    with pytest.raises(ValueError, match="start_time"):
        TangentLqr(heli, x0, u0, Q, R, start_time=np.inf)
    off = x0.copy()
    off[1] += 1e-3
    with pytest.raises(ValueError, match="configuration"):
        Tvlqr(heli, off, np.tile(u0, (5, 1)), Q, R)


def test_ornstein_uhlenbeck_force_has_its_law_and_depends_on_seed_and_step_alone():
    """Stationary standard deviation σ and lag-one correlation a = exp(−h/τ) over 100,000 steps (an exact
    discretisation); the same seed gives the same sequence whatever order the steps are asked in."""
    gust = OrnsteinUhlenbeckForce(3, [1.0, 2.0, 0.5], 0.1, 0.02, seed=7)
    f = gust.sample(100_000)
    np.testing.assert_allclose(f.std(axis=0), [1.0, 2.0, 0.5], rtol=0.05)
    assert abs(np.corrcoef(f[:-1, 1], f[1:, 1])[0, 1] - np.exp(-0.2)) < 0.02
    backwards = OrnsteinUhlenbeckForce(3, [1.0, 2.0, 0.5], 0.1, 0.02, seed=7)
    assert np.array_equal(backwards.value(500), f[500]) and np.array_equal(backwards.value(3), f[3])
    assert not np.allclose(OrnsteinUhlenbeckForce(3, 1.0, 0.1, 0.02, seed=8).sample(10), f[:10])
    for bad in ({"size": 0}, {"sigma": -1.0}, {"correlation_time": 0.0}, {"seed": -1}, {"h": np.nan}):
        arguments = {"size": 3, "sigma": 1.0, "correlation_time": 1.0, "h": 0.02, "seed": 0, **bad}
        with pytest.raises(ValueError, match=next(iter(bad))):
            OrnsteinUhlenbeckForce(**arguments)


@pytest.mark.parametrize("make", [Helicopter, lambda: Boat(h=0.1)], ids=["helicopter", "boat"])
def test_the_disturbance_port_steps_as_the_world_force_model(make):
    """A vehicle whose ``disturbance`` port takes the gust steps in a Diagram exactly as `step` with
    ``external=world_force_model(f_k)`` by hand; unconnected, the port means no disturbance. The boat's
    model's derivative in δ matches central differences on the group."""
    from pydrake.systems.primitives import ConstantVectorSource

    vehicle = make()
    u = np.ones(len(vehicle.control_names))
    x0 = vehicle.initial_state()
    steps = 40
    for connected in (True, False):
        builder = DiagramBuilder()
        plant = builder.AddSystem(make())
        source = builder.AddSystem(ConstantVectorSource(u))
        builder.Connect(source.get_output_port(0), plant.GetInputPort("control"))
        if connected:
            gust = builder.AddSystem(OrnsteinUhlenbeckForce(vehicle.disturbance_size, 1.0, 1.0, vehicle.h, seed=2))
            builder.Connect(gust.GetOutputPort("force"), plant.GetInputPort("disturbance"))
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(steps * vehicle.h)
        x = plant.GetMyContextFromRoot(simulator.get_context()).get_discrete_state_vector().CopyToVector()
        by_hand = x0
        forces = OrnsteinUhlenbeckForce(vehicle.disturbance_size, 1.0, 1.0, vehicle.h, seed=2)
        for k in range(steps):
            by_hand = vehicle.step(by_hand, u, vehicle.world_force_model(forces.value(k)) if connected else None)
        np.testing.assert_allclose(x, by_hand, atol=1e-12)
    if isinstance(vehicle, Boat):
        from dgmc_drake.lie import SE2

        g, w = SE2.exp(np.array([0.4, 1.0, -2.0])), np.array([0.7, -0.3])
        _, d_g, _ = vehicle.world_force_model(w)(g, np.zeros(3))
        numeric = np.column_stack(
            [
                (
                    vehicle.world_force_model(w)(g @ SE2.exp(1e-6 * e), np.zeros(3))[0]
                    - vehicle.world_force_model(w)(g @ SE2.exp(-1e-6 * e), np.zeros(3))[0]
                )
                / 2e-6
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(d_g, numeric, atol=1e-8)


def test_hover_lqr_holds_the_helicopter_in_gusts():
    """σ = 1 m/s² gusts correlated over 2 s for 10 s: LQR keeps the helicopter within 1 m of its hover; with
    the hover controls held open loop it drifts more than 10 m."""
    from pydrake.systems.primitives import ConstantVectorSource

    heli = Helicopter()
    hover = heli.trim(np.zeros(3), 0.0, model="discrete")
    Q, R = _hover_weights()
    worst = {}
    for closed in (True, False):
        builder = DiagramBuilder()
        plant = builder.AddSystem(Helicopter())
        gust = builder.AddSystem(OrnsteinUhlenbeckForce(3, 1.0, 2.0, heli.h, seed=3))
        builder.Connect(gust.GetOutputPort("force"), plant.GetInputPort("disturbance"))
        if closed:
            controller = builder.AddSystem(TangentLqr(heli, hover.state(), hover.controls, Q, R))
            builder.Connect(plant.GetOutputPort("state"), controller.GetInputPort("state"))
        else:
            controller = builder.AddSystem(ConstantVectorSource(hover.controls))
        builder.Connect(controller.get_output_port(0), plant.GetInputPort("control"))
        simulator = Simulator(builder.Build())
        context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
        plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()).SetDiscreteState(hover.state())
        worst[closed] = 0.0
        for t in np.arange(0.5, 10.01, 0.5):
            simulator.AdvanceTo(t)
            x = context.get_discrete_state_vector().CopyToVector()
            worst[closed] = max(worst[closed], float(np.linalg.norm(x[:16].reshape(4, 4)[:3, 3])))
    assert worst[True] < 1.0 and worst[False] > 10.0


def test_tvlqr_flies_the_stored_canyon_optimum_through_gusts():
    """The canyon flight (tutorials/data/canyon.json, the DMOC optimum with its path guarantee) in σ = 1 m/s²
    gusts correlated over 1 s, seeds 0–2: open loop, the helicopter hits the terrain and misses the goal by
    more than 50 m; TVLQR along the same controls keeps clear of the terrain along the whole path (20 samples
    per step) and ends within 1 m of the goal."""
    import json
    from pathlib import Path

    from dgmc_drake.geometry import SceneWorld, load_scene, segment_twists
    from dgmc_drake.lie import SE3
    from dgmc_drake.programs._scenes import path_min_clearance

    record = json.loads((Path(__file__).resolve().parent.parent / "tutorials" / "data" / "canyon.json").read_text())
    h = record["time"][1] - record["time"][0]
    heli = Helicopter(h=h)
    g = np.array(record["configurations"]).reshape(-1, 4, 4)
    controls = np.hstack(
        [np.array(record["controls"]), np.array(record["control_parameters"])[: len(record["controls"])]]
    )
    start = np.concatenate([g[0].ravel(), np.zeros(6)])
    Q = np.r_[np.full(6, 10.0), np.ones(6)]
    tvlqr = Tvlqr(heli, start, controls, Q, np.ones(4), Qf=10 * np.diag(Q))
    assert np.abs(tvlqr.states[:, :16].reshape(-1, 4, 4) - g).max() < 1e-4  # the nominal is the stored flight
    world = SceneWorld(load_scene("canyon"))
    for seed in range(3):
        gust = OrnsteinUhlenbeckForce(3, 1.0, 1.0, h, seed=seed)
        for closed in (False, True):
            x, states = start, [start]
            for k in range(len(controls)):
                x = heli.step(
                    x, tvlqr.control(x, k * h) if closed else controls[k], heli.world_force_model(gust.value(k))
                )
                states.append(x)
            G = np.array(states)[:, :16].reshape(-1, 4, 4)
            clearance = path_min_clearance(world, SE3.unchecked.tau("cay"), G, segment_twists(SE3, "cay", G), h)
            miss = float(np.linalg.norm(G[-1, :3, 3] - g[-1, :3, 3]))
            if closed:
                assert clearance > 0 and miss < 1.0, (seed, clearance, miss)
            else:
                assert clearance < 0 and miss > 50.0, (seed, clearance, miss)
