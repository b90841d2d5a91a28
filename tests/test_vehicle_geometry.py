"""The vehicles' visual models (`dgmc_drake.viz.vehicle_geometry`): each builds with its named parts,
the sizes come from the vehicle's parameters, and the moving parts are posed as the vehicle's own
model says — checked against independent computations (the car's and snakeboard's no-slip
constraints from their body velocities, the helicopter's thrust direction from its control covector,
the quadruped's foot from `Quadruped.forward`) — and `animate` sets those poses per frame."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from dgmc_drake.geometry.scene import Shape
from dgmc_drake.vehicles import Boat, Car, Helicopter, PointMass, RigidBody, Snakeboard
from dgmc_drake.vehicles.quadruped import LEGS, Quadruped
from dgmc_drake.viz.scene_draw import animate, draw_vehicle
from dgmc_drake.viz.vehicle_geometry import KINDS, body_pose, knot_shapes, part_poses, quadruped_shapes, vehicle_visual

VEHICLES = {
    "car": lambda: Car(axle_distance=0.8, wheel_radius=0.15),
    "snakeboard": lambda: Snakeboard(half_length=0.4),
    "helicopter": lambda: Helicopter(rotor_height=0.25, tail_arm=0.7),
    "boat": lambda: Boat(thruster_offset=0.3),
    "quadruped": lambda: Quadruped(hip_x=0.12, thigh=0.08, shank=0.09),
    "rigid_body": lambda: RigidBody(),
    "point_mass": lambda: PointMass(),
}
PARTS = {
    "car": {"body", "rear_left_wheel", "rear_right_wheel", "front_left_wheel", "front_right_wheel"},
    "snakeboard": {"deck", "front_truck", "rear_truck", "rotor"},
    "helicopter": {"fuselage", "tail_boom", "main_rotor", "blades", "tail_rotor"},
    "boat": {"hull", "thrusters"},
    "quadruped": {"body"} | {f"{leg}_{link}" for leg in LEGS for link in ("thigh", "shank")},
    "rigid_body": {"body", "x_axis", "y_axis", "z_axis"},
    "point_mass": {"body"},
}


def se2(theta, x, y):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def extents(mesh):
    return np.ptp(np.asarray(mesh.vertices), axis=0)


@pytest.mark.parametrize("kind", KINDS)
def test_every_vehicle_builds_its_named_parts(kind):
    visual = vehicle_visual(VEHICLES[kind]())
    assert visual.kind == kind and set(visual.names) == PARTS[kind]
    assert set(visual.moving) <= set(visual.names)
    for part in visual.parts:
        assert len(part.mesh.faces) > 0 and part.mesh.is_watertight, part.name
    shape = np.full(len(visual.shape_names), 0.2) if visual.shape_names else None
    assert set(part_poses(visual, None, shape)) == PARTS[kind]


def test_car_wheels_sit_at_the_track_and_wheelbase_and_the_front_ones_steer():
    car = VEHICLES["car"]()
    visual = vehicle_visual(car, track=0.5)
    l, half, rho = 0.8, 0.25, 0.15
    sigma = 0.7
    poses = part_poses(visual, None, (3.0, sigma))
    expected = {
        "rear_left_wheel": (0, half),
        "rear_right_wheel": (0, -half),
        "front_left_wheel": (l, half),
        "front_right_wheel": (l, -half),
    }
    for name, (x, y) in expected.items():
        np.testing.assert_allclose(poses[name].translation(), [x, y, 0.0], atol=1e-12)
        size = extents(visual.part(name).mesh)
        np.testing.assert_allclose(size[[0, 2]], 2 * rho, rtol=0.02)  # radius ρ, axle along y
    # Independently: the front axle's velocity from the car's body velocity ξ = ((ρ/l)σψ̇, ρψ̇, 0) is
    # (v, ωl); a steered wheel rolls along it (its x axis parallel to it).
    omega, v, _ = car.body_velocity((0.0, sigma), (2.0, 0.0))
    front = np.array([v, omega * l, 0.0])
    for name in ("front_left_wheel", "front_right_wheel"):
        rolling = poses[name].rotation().matrix()[:, 0]
        assert abs(np.cross(rolling, front / np.linalg.norm(front))[2]) < 1e-12 and rolling @ front > 0
    for name in ("rear_left_wheel", "rear_right_wheel"):
        np.testing.assert_allclose(poses[name].rotation().matrix(), np.eye(3), atol=1e-15)
    straight = part_poses(visual, None, (3.0, 0.0))
    np.testing.assert_allclose(straight["front_left_wheel"].rotation().matrix(), np.eye(3), atol=1e-15)
    # In the world: the pose g applied to the body-frame centres, at the plane height.
    g = se2(0.9, 2.0, -1.0)
    world = part_poses(visual, g, (0.0, sigma), plane_height=0.1)
    centre = g @ np.array([l, -half, 1.0])
    np.testing.assert_allclose(world["front_right_wheel"].translation(), [centre[0], centre[1], 0.1], atol=1e-12)
    assert visual.dimensions == {"wheelbase": l, "track": 0.5, "wheel_radius": rho}


def test_car_track_defaults_to_its_body_width_and_bad_sizes_are_named():
    visual = vehicle_visual(Car())
    assert visual.dimensions["track"] == pytest.approx(0.6 * 0.5)
    with pytest.raises(ValueError, match="track"):
        vehicle_visual(Car(), track=-1.0)
    with pytest.raises(ValueError, match="shape for a car has 2 entries"):
        part_poses(visual, None, (0.1, 0.2, 0.3))


def test_snakeboard_trucks_roll_along_the_board_velocity_and_the_rotor_turns_by_psi():
    board = VEHICLES["snakeboard"]()
    visual = vehicle_visual(board)
    l = 0.4
    for phi in (-0.6, 0.0, 0.45):
        psi = 1.3
        poses = part_poses(visual, None, (psi, phi))
        omega, vx, vy = 1.7 * board.direction(phi)  # ξ = c (tan φ/l, −1, 0), c = 1.7
        for name, x in (("front_truck", l), ("rear_truck", -l)):
            np.testing.assert_allclose(poses[name].translation()[:2], [x, 0.0], atol=1e-12)
            velocity = np.array([vx, vy + omega * x, 0.0])  # of the truck centre (x, 0)
            heading = poses[name].rotation().matrix()[:, 0]
            assert abs(np.cross(heading, velocity)[2]) < 1e-12 * max(1.0, np.linalg.norm(velocity))
        np.testing.assert_allclose(
            poses["rotor"].rotation().matrix(), RotationMatrix.MakeZRotation(psi).matrix(), atol=1e-15
        )
    assert extents(visual.part("deck").mesh)[0] > 2 * l  # the deck spans both trucks


def test_helicopter_rotor_disc_is_normal_to_the_thrust_and_the_tail_rotor_at_the_tail_arm():
    heli = VEHICLES["helicopter"]()
    visual = vehicle_visual(heli, rotor_radius=0.7)
    pitch, roll = 0.15, -0.1
    poses = part_poses(visual, None, (pitch, roll))
    np.testing.assert_allclose(poses["main_rotor"].translation(), [0.0, 0.0, 0.25], atol=1e-12)
    thrust = heli.control_covectors(pitch, roll)[3:, 0] / heli.mass  # n(φ), the force part of f¹
    np.testing.assert_allclose(poses["main_rotor"].rotation().matrix()[:, 2], thrust, atol=1e-12)
    np.testing.assert_allclose(extents(visual.part("main_rotor").mesh)[:2], 1.4, rtol=1e-3)
    tail = poses["tail_rotor"].translation()
    assert tail[0] == pytest.approx(-0.7) and tail[2] == pytest.approx(0.0)
    size = heli.default_shape().size()
    fuselage = np.asarray(visual.part("fuselage").mesh.vertices)  # the body box's size, and its mast up to the hub
    np.testing.assert_allclose(np.ptp(fuselage[:, :2], axis=0), size[:2], rtol=0.02)
    assert fuselage[:, 2].min() == pytest.approx(-size[2] / 2, rel=0.02) and fuselage[:, 2].max() >= 0.25
    flat = part_poses(visual, None, None)
    np.testing.assert_allclose(flat["main_rotor"].rotation().matrix(), np.eye(3), atol=1e-15)
    X = RigidTransform(RotationMatrix.MakeZRotation(0.4), [1.0, 2.0, 3.0])
    g = X.GetAsMatrix4()
    np.testing.assert_allclose(
        part_poses(visual, g, (pitch, roll))["tail_rotor"].translation(), X.multiply(tail), atol=1e-12
    )


def test_boat_hull_tapers_to_a_bow_and_the_thrusters_sit_at_the_offset():
    boat = VEHICLES["boat"]()
    visual = vehicle_visual(boat)
    hull = np.asarray(visual.part("hull").mesh.vertices)
    L, B, D = boat.default_shape().size()
    np.testing.assert_allclose(np.ptp(hull, axis=0), [L, B, D], atol=1e-12)
    bow = hull[np.argmax(hull[:, 0])]
    assert bow[0] == pytest.approx(L / 2) and bow[1] == pytest.approx(0.0)
    width = lambda x: np.ptp(visual.part("hull").mesh.section([1, 0, 0], [x, 0, 0]).vertices[:, 1])  # noqa: E731
    assert width(0.0) == pytest.approx(B) and width(0.42 * L) < 0.5 * B
    pods = np.asarray(visual.part("thrusters").mesh.vertices)
    assert pods[:, 1].max() == pytest.approx(0.3 + 0.05) and pods[:, 0].max() < 0  # at the stern
    world = part_poses(visual, se2(np.pi / 2, 1.0, 2.0), None)
    np.testing.assert_allclose(world["hull"].rotation().matrix()[:, 0], [0.0, 1.0, 0.0], atol=1e-12)


def test_quadruped_legs_put_each_foot_where_its_kinematics_does():
    robot = VEHICLES["quadruped"]()
    visual = vehicle_visual(robot)
    rng = np.random.default_rng(3)
    body = np.array([0.3, -0.2, 0.14, 0.7])
    angles = rng.uniform(-0.5, 0.5, (4, 3)) + np.array([0.0, 0.3, 0.8])
    poses = part_poses(visual, body, angles)
    for leg, name in enumerate(LEGS):
        shank = poses[f"{name}_shank"]
        foot = shank.multiply([0.0, 0.0, -robot.shank])
        np.testing.assert_allclose(foot, robot.forward(body, leg, angles[leg]), atol=1e-12)
        thigh = poses[f"{name}_thigh"]
        np.testing.assert_allclose(thigh.translation(), robot.hips(body)[leg], atol=1e-12)
        np.testing.assert_allclose(thigh.multiply([0.0, 0.0, -robot.thigh]), shank.translation(), atol=1e-12)
    feet = robot.nominal_feet(body)[None]
    solved = quadruped_shapes(robot, body[None], feet)[0]
    posed = part_poses(visual, body, solved)
    for leg, name in enumerate(LEGS):
        np.testing.assert_allclose(posed[f"{name}_shank"].multiply([0.0, 0.0, -robot.shank]), feet[0, leg], atol=1e-9)
    with pytest.raises(ValueError, match="body pose"):
        body_pose(visual, np.eye(4))


def test_rigid_body_and_point_mass_sizes():
    body = RigidBody(inertia=np.diag([2.0, 3.0, 4.0]))
    visual = vehicle_visual(body)
    shape = body.default_shape()
    np.testing.assert_allclose(
        extents(visual.part("body").mesh), 2 * np.array([shape.a(), shape.b(), shape.c()]), rtol=1e-6
    )
    R = RotationMatrix.MakeXRotation(0.5).matrix()
    np.testing.assert_allclose(part_poses(visual, R)["z_axis"].rotation().matrix(), R, atol=1e-12)
    sphere = (Shape("sphere", {"radius": 0.3}),)
    assert vehicle_visual(PointMass(), collision=sphere).dimensions["radius"] == 0.3
    assert vehicle_visual(PointMass()).dimensions["radius"] == PointMass().default_shape().radius()
    with pytest.raises(TypeError, match="no visual model"):
        vehicle_visual(object())


def test_knot_shapes_from_states_and_controls():
    car = Car()
    states = car.simulate(car.initial_state(shape_velocity=(5.0, 0.0)), np.tile([0.5, 1.0], (6, 1)))
    np.testing.assert_allclose(knot_shapes(car, states), states[:, 12:14])
    heli = Helicopter()
    controls = np.array([[5.0, 0.0, 0.1, -0.2], [5.0, 0.0, 0.3, 0.4]])
    np.testing.assert_allclose(knot_shapes(heli, controls=controls), [[0.1, -0.2], [0.3, 0.4], [0.3, 0.4]])
    assert knot_shapes(Boat(), states) is None and knot_shapes(car) is None


class Recorder:
    """Stands in for Meshcat and its animation: records transforms and objects."""

    def __init__(self):
        self.transforms, self.frames, self.objects = {}, {}, []

    def SetTransform(self, *args):
        if len(args) == 3:
            frame, path, X = args
            self.frames[(frame, path)] = X
        else:
            path, X = args
            self.transforms[path] = X

    def SetTriangleMesh(self, path, vertices, faces, rgba):
        self.objects.append((path, rgba.rgba[3]))

    def SetAnimation(self, animation):
        self.animation = animation


def test_draw_and_animate_pose_the_steered_wheels_per_frame():
    car = Car()
    visual = vehicle_visual(car)
    meshcat = Recorder()
    draw_vehicle(meshcat, "/car", (), (0.9, 0.75, 0.1, 1.0), visual=visual)
    assert {p for p, _ in meshcat.objects} == {f"/car/body/{n}" for n in visual.names}
    g = [se2(0.0, x, 0.0) for x in (0.0, 1.0, 2.0)]
    shape = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, -0.5]])
    frames = Recorder()
    animate(
        meshcat,
        "/car",
        g,
        [0.0, 1.0, 2.0],
        planar=True,
        plane_height=0.1,
        fps=2,
        visual=visual,
        shape=shape,
        animation=frames,
    )
    assert meshcat.animation is frames
    for frame, t in enumerate([0.0, 0.5, 1.0, 1.5, 2.0]):
        sigma = np.interp(t, [0.0, 1.0, 2.0], shape[:, 1])
        for name in visual.moving:
            R = frames.frames[(frame, f"/car/body/{name}")].rotation().matrix()
            assert np.arctan2(R[1, 0], R[0, 0]) == pytest.approx(np.arctan(sigma))
        np.testing.assert_allclose(frames.frames[(frame, "/car/body")].translation(), [t, 0.0, 0.1], atol=1e-12)
    assert not any(path.endswith("rear_left_wheel") for _, path in frames.frames)  # static parts are not animated
    with pytest.raises(ValueError, match="knots"):
        animate(meshcat, "/car", g, [0.0, 1.0, 2.0], planar=True, visual=visual, shape=shape[:2], animation=Recorder())


def test_draw_vehicle_without_a_visual_draws_the_collision_shapes():
    meshcat = Recorder()
    draw_vehicle(meshcat, "/v", (Shape("sphere", {"radius": 0.3}), Shape("sphere", {"radius": 0.1})), (1, 0, 0, 1))
    assert [p for p, _ in meshcat.objects] == ["/v/body/0", "/v/body/1"]
