"""Recognisable visual models of the vehicles, for Meshcat: named parts in the body frame, sized from
each vehicle's own parameters, and a pure function that poses the moving ones.

    visual = vehicle_visual(car)                      # a `VehicleVisual`: parts and their dimensions
    poses = part_poses(visual, g, shape)              # {part name: RigidTransform}, world frame
    draw_vehicle(meshcat, "/car", shapes, color, visual=visual)          # dgmc_drake.viz.scene_draw
    animate(meshcat, "/car", configurations, times, planar=True, visual=visual,
            shape=knot_shapes(car, states))

The visual model is separate from the collision geometry (the scene's vehicle `Shape`s, which the
distance constraints and the clearance checks use). Per vehicle (body frame x forward, z up):

- car: body (chassis and cabin) over the rear axle at the origin and the front axle at x = l (the axle
  distance), four wheels of the car's wheel radius ρ at y = ±track/2; the front two turn by the steering
  angle δ = arctan σ, σ = tan(steering) the car's second shape variable. The car is a bicycle model,
  so both front wheels turn by the same δ (no Ackermann geometry).
- snakeboard: deck, two wheel trucks at x = ±l (the half length) and a rotor bar. Its constraints
  (Sec. 3.4.2) make the truck at x = +l point along −φ and the one at x = −l along +φ, φ the steering
  shape variable; the rotor turns by ψ, the rotor shape variable, about the board's z axis.
- helicopter: fuselage (the collision box's size, drawn as an ellipsoid), mast, tail boom to the tail
  rotor at x = −d_r (the tail arm), tail fin, main rotor disc of ``rotor_radius`` with two blades at the
  hub (0, 0, d_t) (the rotor height), tilted by the blade pitch and roll, R_y(φ_p) R_x(φ_r) as the
  thrust direction n(φ) of `Helicopter`.
- boat: a hull tapered to a bow at +x (the collision box's length, beam and depth) and two thruster
  pods on a stern crossbar at y = ±c (the thruster offset).
- quadruped: body box over the four hips (±hip_x, ±hip_y), each leg a thigh l₁ and a shank l₂ with a
  foot, posed by its (abduction, flexion, knee) angles exactly as `Quadruped.forward` places the foot.
- rigid body: the inertia ellipsoid of `RigidBody.default_shape` and its three body axes (red x,
  green y, blue z).
- point mass: a sphere (the collision sphere's radius when the collision geometry is one sphere).
"""

from dataclasses import dataclass, field

import numpy as np
import trimesh
from pydrake.math import RigidTransform, RotationMatrix

from dgmc_drake.vehicles.quadruped import LEGS, Quadruped

WHEEL = (0.12, 0.12, 0.12, 1.0)
ROTOR_DISC = (0.55, 0.55, 0.55, 0.35)
BLADES = (0.2, 0.2, 0.2, 1.0)
AXIS_COLOURS = ((0.85, 0.1, 0.1, 1.0), (0.1, 0.7, 0.1, 1.0), (0.1, 0.2, 0.85, 1.0))
KINDS = ("car", "snakeboard", "helicopter", "boat", "quadruped", "rigid_body", "point_mass")


@dataclass(frozen=True)
class VisualPart:
    """One part: a trimesh mesh in the part's own frame and its colour (RGBA; None: the vehicle's colour)."""

    name: str
    mesh: trimesh.Trimesh = field(repr=False)
    color: tuple = None


@dataclass(frozen=True)
class VehicleVisual:
    """A vehicle's visual model: ``kind`` (one of `KINDS`), its ``parts``, the ``dimensions`` (m, rad)
    they were built from, the names of the ``shape`` entries that pose the ``moving`` parts (empty for
    rigid models), and ``space``: how a configuration places the body ("planar": SE(2) 3×3 at a plane
    height; "spatial": SE(3) 4×4; "rotation": SO(3) 3×3; "body_pose": the quadruped's (x, y, z, ψ);
    "translation": a point mass's 3×3 or 4×4 translation)."""

    kind: str
    parts: tuple
    dimensions: dict
    shape_names: tuple = ()
    moving: tuple = ()
    space: str = "planar"

    @property
    def names(self):
        return tuple(p.name for p in self.parts)

    def part(self, name):
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(f"{self.kind} has no part {name!r}; its parts are {list(self.names)}")


# ---------------------------------------------------------------------------------------- meshes
def _box(size, centre=(0.0, 0.0, 0.0)):
    return trimesh.creation.box(extents=size, transform=trimesh.transformations.translation_matrix(centre))


def _cylinder(radius, length, axis="z", centre=(0.0, 0.0, 0.0), sections=24):
    """A cylinder of ``length`` along a body axis, centred at ``centre``."""
    turn = {
        "x": trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]),
        "y": trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]),
        "z": np.eye(4),
    }[axis]
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=sections, transform=turn)
    mesh.apply_translation(centre)
    return mesh


def _segment(radius, start, end, sections=16):
    return trimesh.creation.cylinder(radius=radius, segment=[start, end], sections=sections)


def _ellipsoid(semi_axes, centre=(0.0, 0.0, 0.0)):
    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.apply_scale(semi_axes)
    mesh.apply_translation(centre)
    return mesh


def _sphere(radius, centre=(0.0, 0.0, 0.0)):
    return _ellipsoid((radius, radius, radius), centre)


def _join(*meshes):
    return trimesh.util.concatenate(list(meshes))


def hull_mesh(length, beam, depth):
    """A boat hull: the convex hull of a deck outline (square stern, sides tapering from 0.15·length ahead
    of the middle to a bow point at x = length/2) at z = depth/2 and a narrower keel outline at
    z = −depth/2."""
    L, B, D = length, beam, depth
    deck = [
        (-L / 2, B / 2),
        (0.15 * L, B / 2),
        (0.35 * L, 0.3 * B),
        (L / 2, 0.0),
        (0.35 * L, -0.3 * B),
        (0.15 * L, -B / 2),
        (-L / 2, -B / 2),
    ]
    keel = [(-0.45 * L, 0.3 * B), (0.1 * L, 0.3 * B), (0.38 * L, 0.0), (0.1 * L, -0.3 * B), (-0.45 * L, -0.3 * B)]
    points = [(x, y, D / 2) for x, y in deck] + [(x, y, -D / 2) for x, y in keel]
    return trimesh.convex.convex_hull(np.array(points))


# ---------------------------------------------------------------------------------------- builders
def car_visual(car, track=None):
    """The car (module docstring): wheelbase l = ``car.axle_distance``, wheel radius ρ = ``car.wheel_radius``,
    ``track`` (m, default 0.6 l: the width of `Car.default_shape`)."""
    l, rho = float(car.axle_distance), float(car.wheel_radius)
    track = 0.6 * l if track is None else _positive(track, "track")
    body = _join(
        _box((1.4 * l, 0.48 * l, 0.16 * l), (0.5 * l, 0.0, 0.06 * l)),
        _box((0.6 * l, 0.42 * l, 0.14 * l), (0.35 * l, 0.0, 0.21 * l)),
    )
    wheel = _cylinder(rho, 0.12 * l, axis="y")
    parts = [VisualPart("body", body)] + [
        VisualPart(f"{axle}_{side}_wheel", wheel, WHEEL) for axle in ("rear", "front") for side in ("left", "right")
    ]
    return VehicleVisual(
        "car",
        tuple(parts),
        {"wheelbase": l, "track": track, "wheel_radius": rho},
        shape_names=("wheel_angle", "steering"),
        moving=("front_left_wheel", "front_right_wheel"),
    )


def snakeboard_visual(board):
    """The snakeboard (module docstring): trucks at x = ±l, l = ``board.half_length``."""
    l = float(board.half_length)
    wheel_radius = 0.08 * l
    deck = _box((2.3 * l, 0.3 * l, 0.04 * l), (0.0, 0.0, 1.6 * wheel_radius))
    truck = _join(
        _box((0.05 * l, 0.34 * l, 0.03 * l)),
        *(_cylinder(wheel_radius, 0.06 * l, axis="y", centre=(0.0, s * 0.2 * l, 0.0)) for s in (1, -1)),
    )
    rotor = _join(_box((0.6 * l, 0.06 * l, 0.04 * l)), _cylinder(0.05 * l, 0.08 * l, centre=(0.0, 0.0, -0.04 * l)))
    parts = (
        VisualPart("deck", deck),
        VisualPart("front_truck", truck, WHEEL),
        VisualPart("rear_truck", truck, WHEEL),
        VisualPart("rotor", rotor, (0.85, 0.1, 0.1, 1.0)),
    )
    return VehicleVisual(
        "snakeboard",
        parts,
        {"half_length": l, "wheel_radius": wheel_radius, "rotor_height": 1.6 * wheel_radius + 0.06 * l},
        shape_names=("rotor_angle", "steering_angle"),
        moving=("front_truck", "rear_truck", "rotor"),
    )


def helicopter_visual(helicopter, rotor_radius=0.6):
    """The helicopter (module docstring): hub at d_t = ``rotor_height``, tail rotor at x = −d_r =
    −``tail_arm``; ``rotor_radius`` (m, default 0.6: the rotor disc of the canyon and urban scenes'
    collision geometry; the model has no rotor radius)."""
    d_t, d_r = float(helicopter.rotor_height), float(helicopter.tail_arm)
    radius = _positive(rotor_radius, "rotor_radius")
    size = np.array(helicopter.default_shape().size())
    top = size[2] / 2
    fuselage = _join(
        _ellipsoid(size / 2), _cylinder(0.03, max(d_t - top, 0.02) + 0.02, centre=(0.0, 0.0, (top + d_t) / 2))
    )
    tail_radius = 0.25 * radius
    boom = _join(
        _segment(0.035, (-0.3 * size[0], 0.0, 0.0), (-d_r, 0.0, 0.0)),
        _box((0.12, 0.02, 0.18), (-d_r + 0.02, 0.0, 0.09)),
    )
    disc = _cylinder(radius, 0.01, sections=48)
    blades = _join(_box((2 * radius, 0.05, 0.012)), _box((0.05, 2 * radius, 0.012)))
    tail_rotor = _join(_cylinder(tail_radius, 0.008, axis="y", sections=32), _box((2 * tail_radius, 0.012, 0.03)))
    parts = (
        VisualPart("fuselage", fuselage),
        VisualPart("tail_boom", boom),
        VisualPart("main_rotor", disc, ROTOR_DISC),
        VisualPart("blades", blades, BLADES),
        VisualPart("tail_rotor", tail_rotor, BLADES),
    )
    return VehicleVisual(
        "helicopter",
        parts,
        {
            "rotor_radius": radius,
            "rotor_height": d_t,
            "tail_arm": d_r,
            "tail_rotor_radius": tail_radius,
            "fuselage": tuple(size),
        },
        shape_names=("blade_pitch", "blade_roll"),
        moving=("main_rotor", "blades"),
        space="spatial",
    )


def boat_visual(boat):
    """The boat (module docstring): the collision box's size for the hull, thrusters at y = ±c."""
    L, B, D = (float(v) for v in boat.default_shape().size())
    c = float(boat.thruster_offset)
    stern = -0.45 * L
    thrusters = _join(
        _box((0.06, 2 * c, 0.04), (stern, 0.0, 0.25 * D)),
        *(_cylinder(0.05, 0.22, axis="x", centre=(stern, s * c, 0.0)) for s in (1, -1)),
    )
    parts = (VisualPart("hull", hull_mesh(L, B, D)), VisualPart("thrusters", thrusters, WHEEL))
    return VehicleVisual("boat", parts, {"length": L, "beam": B, "depth": D, "thruster_offset": c})


def quadruped_visual(robot):
    """The quadruped (module docstring): hips at (±hip_x, ±hip_y, 0), thigh l₁ and shank l₂ per leg."""
    hx, hy, l1, l2 = robot.hip_x, robot.hip_y, robot.thigh, robot.shank
    body = _box((2 * hx + 0.04, 2 * hy + 0.01, 0.04), (0.0, 0.0, 0.01))
    thigh = _join(_sphere(0.011), _segment(0.008, (0.0, 0.0, 0.0), (0.0, 0.0, -l1)))
    shank = _join(_sphere(0.009), _segment(0.006, (0.0, 0.0, 0.0), (0.0, 0.0, -l2)), _sphere(0.01, (0.0, 0.0, -l2)))
    parts = [VisualPart("body", body)]
    for leg in LEGS:
        parts += [VisualPart(f"{leg}_thigh", thigh, (0.25, 0.25, 0.25, 1.0)), VisualPart(f"{leg}_shank", shank, WHEEL)]
    moving = tuple(p.name for p in parts[1:])
    names = tuple(f"{leg}_{joint}" for leg in LEGS for joint in ("abduction", "flexion", "knee"))
    return VehicleVisual(
        "quadruped",
        tuple(parts),
        {"hip_x": hx, "hip_y": hy, "thigh": l1, "shank": l2},
        shape_names=names,
        moving=moving,
        space="body_pose",
    )


def rigid_body_visual(body):
    """The rigid body (module docstring): its inertia ellipsoid and body axes 1.3 × its longest semi-axis."""
    shape = body.default_shape()
    semi = np.array([shape.a(), shape.b(), shape.c()])
    length = 1.3 * semi.max()
    axes = [_segment(0.02 * length, (0.0, 0.0, 0.0), length * np.eye(3)[i]) for i in range(3)]
    parts = (VisualPart("body", _ellipsoid(semi)),) + tuple(
        VisualPart(f"{axis}_axis", mesh, colour) for axis, mesh, colour in zip("xyz", axes, AXIS_COLOURS)
    )
    return VehicleVisual("rigid_body", parts, {"semi_axes": tuple(semi), "axis_length": length}, space="rotation")


def point_mass_visual(point_mass, collision=None):
    """A sphere: the collision sphere's radius when ``collision`` is one sphere `Shape`, else
    `PointMass.default_shape`'s."""
    spheres = [s for s in (collision or ()) if s.type == "sphere"]
    radius = (
        float(spheres[0].params["radius"])
        if len(spheres) == 1 and len(collision) == 1
        else point_mass.default_shape().radius()
    )
    return VehicleVisual("point_mass", (VisualPart("body", _sphere(radius)),), {"radius": radius}, space="translation")


def vehicle_visual(vehicle, collision=None, **sizes):
    """The `VehicleVisual` of a vehicle (a `Car`, `Snakeboard`, `Helicopter`, `Boat`, `RigidBody`,
    `PointMass` or `Quadruped`); ``collision`` (the scene's vehicle `Shape`s) sizes the point mass;
    ``sizes`` go to the builder (``track`` of the car, ``rotor_radius`` of the helicopter)."""
    from dgmc_drake.vehicles import Boat, Car, Helicopter, PointMass, RigidBody, Snakeboard

    if isinstance(vehicle, Quadruped):
        return quadruped_visual(vehicle, **sizes)
    if isinstance(vehicle, PointMass):
        return point_mass_visual(vehicle, collision, **sizes)
    for cls, build in (
        (Car, car_visual),
        (Snakeboard, snakeboard_visual),
        (Helicopter, helicopter_visual),
        (Boat, boat_visual),
        (RigidBody, rigid_body_visual),
    ):
        if isinstance(vehicle, cls):
            return build(vehicle, **sizes)
    raise TypeError(f"no visual model for {type(vehicle).__name__}; vehicles with one: {', '.join(KINDS)}")


# ---------------------------------------------------------------------------------------- posing
def _rz(angle):
    return RotationMatrix.MakeZRotation(float(angle))


def _car_poses(d, shape):
    l, half = d["wheelbase"], d["track"] / 2
    steer = float(np.arctan(shape[1])) if shape is not None else 0.0
    return {
        "body": RigidTransform(),
        "rear_left_wheel": RigidTransform([0.0, half, 0.0]),
        "rear_right_wheel": RigidTransform([0.0, -half, 0.0]),
        "front_left_wheel": RigidTransform(_rz(steer), [l, half, 0.0]),
        "front_right_wheel": RigidTransform(_rz(steer), [l, -half, 0.0]),
    }


def _snakeboard_poses(d, shape):
    l = d["half_length"]
    psi, phi = (float(v) for v in shape) if shape is not None else (0.0, 0.0)
    return {
        "deck": RigidTransform(),
        "front_truck": RigidTransform(_rz(-phi), [l, 0.0, 0.0]),
        "rear_truck": RigidTransform(_rz(phi), [-l, 0.0, 0.0]),
        "rotor": RigidTransform(_rz(psi), [0.0, 0.0, d["rotor_height"]]),
    }


def _helicopter_poses(d, shape):
    pitch, roll = (float(v) for v in shape) if shape is not None else (0.0, 0.0)
    # n(φ) = R_y(φ_p) R_x(φ_r) e_z: the rotor disc is normal to the thrust.
    tilt = RotationMatrix.MakeYRotation(pitch) @ RotationMatrix.MakeXRotation(roll)
    hub = [0.0, 0.0, d["rotor_height"]]
    return {
        "fuselage": RigidTransform(),
        "tail_boom": RigidTransform(),
        "main_rotor": RigidTransform(tilt, hub),
        "blades": RigidTransform(tilt, hub),
        "tail_rotor": RigidTransform([-d["tail_arm"], 0.05, 0.0]),
    }


def _quadruped_poses(d, shape):
    angles = np.zeros((4, 3)) if shape is None else np.asarray(shape, dtype=float).reshape(4, 3)
    hips = np.array(
        [
            [d["hip_x"], d["hip_y"], 0.0],
            [d["hip_x"], -d["hip_y"], 0.0],
            [-d["hip_x"], d["hip_y"], 0.0],
            [-d["hip_x"], -d["hip_y"], 0.0],
        ]
    )
    poses = {"body": RigidTransform()}
    for leg, hip, (abduction, flexion, knee) in zip(LEGS, hips, angles):
        # Quadruped.forward: the thigh along Rx(abduction) Ry(−flexion) (0, 0, −1), the shank along
        # Rx(abduction) Ry(knee − flexion) (0, 0, −1).
        thigh = RotationMatrix.MakeXRotation(abduction) @ RotationMatrix.MakeYRotation(-flexion)
        shank = RotationMatrix.MakeXRotation(abduction) @ RotationMatrix.MakeYRotation(knee - flexion)
        poses[f"{leg}_thigh"] = RigidTransform(thigh, hip)
        poses[f"{leg}_shank"] = RigidTransform(shank, hip + thigh.multiply([0.0, 0.0, -d["thigh"]]))
    return poses


def _static_poses(visual):
    return {name: RigidTransform() for name in visual.names}


_POSERS = {
    "car": _car_poses,
    "snakeboard": _snakeboard_poses,
    "helicopter": _helicopter_poses,
    "quadruped": _quadruped_poses,
}


def body_pose(visual, configuration, plane_height=0.0):
    """X_WB, the body frame in the world, of a configuration (see `VehicleVisual.space`), or the
    `RigidTransform` itself."""
    if isinstance(configuration, RigidTransform):
        return configuration
    g = np.asarray(configuration, dtype=float)
    space = visual.space
    if space == "translation":
        space = "planar" if g.shape == (3, 3) else "spatial"
    if space == "body_pose":
        if g.shape != (4,):
            raise ValueError(f"a quadruped's configuration is its body pose (x, y, z, ψ), got shape {g.shape}")
        return RigidTransform(_rz(g[3]), g[:3])
    from dgmc_drake.geometry.world import embed, polar

    if space == "rotation":
        if g.shape != (3, 3):
            raise ValueError(f"a {visual.kind} configuration is a 3×3 rotation, got shape {g.shape}")
        return RigidTransform(RotationMatrix(polar(g)), np.zeros(3))
    R, p = embed(g, space == "planar", plane_height)
    return RigidTransform(RotationMatrix(R), p)


def part_poses(visual, configuration=None, shape=None, plane_height=0.0):
    """{part name: X_WP} for a configuration and the shape entries `visual.shape_names` (None: the
    neutral pose: wheels straight, rotor untilted, legs straight down). ``configuration`` None gives
    the poses in the body frame, X_BP. Pure: no Meshcat."""
    if shape is not None:
        shape = np.asarray(shape, dtype=float).ravel()
        if shape.shape != (len(visual.shape_names),):
            raise ValueError(
                f"shape for a {visual.kind} has {len(visual.shape_names)} entries "
                f"{list(visual.shape_names)}, got {shape.size}"
            )
    poser = _POSERS.get(visual.kind)
    poses = poser(visual.dimensions, shape) if poser is not None else _static_poses(visual)
    if configuration is None:
        return poses
    X_WB = body_pose(visual, configuration, plane_height)
    return {name: X_WB @ X for name, X in poses.items()}


def knot_shapes(vehicle, states=None, controls=None, knots=None):
    """The shape entries of the vehicle's visual at each knot, (K+1, m), or None for rigid models: the
    car's and snakeboard's shape r from their states (`vehicle.shape`); the helicopter's blade angles
    from its controls (the control parameters, per segment: knot k takes segment k's, the last knot
    the last segment's; ``knots`` the count K+1, default len(controls) + 1)."""
    from dgmc_drake.vehicles import Car, Helicopter, Snakeboard

    if isinstance(vehicle, (Car, Snakeboard)):
        if states is None:
            return None
        return np.array([vehicle.shape(x) for x in np.asarray(states, dtype=float)])
    if isinstance(vehicle, Helicopter):
        if controls is None or len(controls) == 0:
            return None
        controls = np.atleast_2d(np.asarray(controls, dtype=float))
        columns = [vehicle.control_names.index(n) for n in vehicle.control_parameter_names]
        blades = controls[:, columns]
        knots = len(controls) + 1 if knots is None else int(knots)
        if len(blades) < knots:
            blades = np.vstack([blades, np.repeat(blades[-1:], knots - len(blades), axis=0)])
        return blades[:knots]
    return None


def quadruped_shapes(robot, bodies, feet):
    """(K+1, 4, 3) joint angles of the quadruped at each pose (`Quadruped.leg_angles`, reach not enforced:
    a drawing of a pose a little out of reach shows it, it does not fail)."""
    return np.array(
        [
            [robot.leg_angles(body, foot, leg, tolerance=np.inf) for leg, foot in enumerate(pose_feet)]
            for body, pose_feet in zip(np.asarray(bodies, float), np.asarray(feet, float))
        ]
    )


def _positive(value, name):
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive, got {value!r}")
    return value


__all__ = [
    "KINDS",
    "VisualPart",
    "VehicleVisual",
    "vehicle_visual",
    "car_visual",
    "snakeboard_visual",
    "helicopter_visual",
    "boat_visual",
    "quadruped_visual",
    "rigid_body_visual",
    "point_mass_visual",
    "hull_mesh",
    "part_poses",
    "body_pose",
    "knot_shapes",
    "quadruped_shapes",
]
