"""Obstacles from Drake and back (`dgmc_drake.geometry.drake_scene`).

Every conversion is checked against the user's own SceneGraph: the original Drake shapes registered by
hand in a separate diagram with a vehicle frame whose pose each test sets, queried pair by pair
(`ComputeSignedDistancePairClosestPoints`); our `SceneWorld` on the converted scene must give the same
distances to 1e-6 m at random vehicle poses. The half space, which Drake cannot measure against a box,
is checked against the plane's equation.
"""

import re
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
from pydrake.common import MemoryFile
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import (
    Box,
    Capsule,
    Convex,
    Cylinder,
    Ellipsoid,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    HalfSpace,
    InMemoryMesh,
    Mesh,
    MeshcatCone,
    ProximityProperties,
    Role,
    SceneGraph,
    SourceId,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from dgmc_drake import limits
from dgmc_drake.geometry import (
    SceneError,
    SceneWorld,
    add_clearance_constraints,
    add_scene_to_diagram,
    load_scene,
    scene_from_model_file,
    scene_from_scene_graph,
    scene_from_shapes,
    shape_mesh,
)
from dgmc_drake.geometry.scene import scenes_folder

FOREST = scenes_folder() / "forest.sdf"
TOLERANCE = 1e-6
DISK = np.column_stack([0.6 * np.cos(2 * np.pi * np.arange(16) / 16), 0.6 * np.sin(2 * np.pi * np.arange(16) / 16)])


def _obj(vertices, faces):
    return "".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in vertices) + "".join(
        f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces
    )


def _rotor():
    """The 16-gon rotor prism (z 0.18 to 0.22) as a Drake Convex, written here from its corners."""
    bottom = [(x, y, 0.18) for x, y in DISK]
    top = [(x, y, 0.22) for x, y in DISK]
    faces = [(0, j + 1, j) for j in range(1, 15)] + [(16, 16 + j, 17 + j) for j in range(1, 15)]
    faces += [f for j in range(16) for f in ((j, (j + 1) % 16, 16 + (j + 1) % 16), (j, 16 + (j + 1) % 16, 16 + j))]
    return Convex(InMemoryMesh(mesh_file=MemoryFile(_obj(bottom + top, faces), ".obj", "rotor")))


VEHICLE = [(Box(0.8, 0.25, 0.3), RigidTransform()), (_rotor(), RigidTransform())]
"""The helicopter's fuselage and rotor as Drake shapes in the body frame."""


class UserGraph:
    """A user's own diagram: a SceneGraph holding the given geometries (or a Parser-loaded model) and a
    vehicle frame with ``VEHICLE`` in proximity; `distances` sets the vehicle's pose and queries pairs."""

    def __init__(self, obstacles=(), model=None, build=None, vehicle=VEHICLE):
        builder = DiagramBuilder()
        if model is not None:
            plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
            Parser(plant).AddModels(str(model))
            plant.Finalize()
        else:
            self.scene_graph = builder.AddSystem(SceneGraph())
        sg = self.scene_graph
        self.obstacles = {}
        if obstacles:
            source = sg.RegisterSource("user_obstacles")
            for name, shape, X in obstacles:
                instance = GeometryInstance(X, shape, name)
                instance.set_proximity_properties(ProximityProperties())
                self.obstacles[name] = [sg.RegisterAnchoredGeometry(source, instance)]
        self.registration = build(builder, sg) if build is not None else None
        self.fixed = (
            [self.registration] if isinstance(self.registration, SourceId) else []
        )  # e.g. a vehicle's own source
        self.vehicle_source = sg.RegisterSource("user_vehicle")
        self.frame = sg.RegisterFrame(self.vehicle_source, GeometryFrame("user_vehicle_body"))
        self.vehicle = []
        for i, (shape, X) in enumerate(vehicle):
            instance = GeometryInstance(X, shape, f"user_vehicle_{i}")
            instance.set_proximity_properties(ProximityProperties())
            self.vehicle.append(sg.RegisterGeometry(self.vehicle_source, self.frame, instance))
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.sg_context = sg.GetMyContextFromRoot(self.context)
        self.query(np.eye(3), np.zeros(3))  # the vehicle's pose port fixed, as a connected diagram has it
        if model is not None:
            inspector = sg.model_inspector()
            for g in inspector.GetAllGeometryIds(Role.kProximity):
                if g not in self.vehicle:
                    self.obstacles.setdefault(inspector.GetName(g), []).append(g)

    def query(self, R, p, t=0.0):
        self.context.SetTime(t)
        poses = FramePoseVector()
        poses.set_value(self.frame, RigidTransform(RotationMatrix(R), p))
        self.scene_graph.get_source_pose_port(self.vehicle_source).FixValue(self.sg_context, poses)
        for source in self.fixed:
            others = FramePoseVector()
            for frame in self.scene_graph.model_inspector().FramesForSource(source):
                others.set_value(frame, RigidTransform([0.0, 0.0, -50.0]))
            self.scene_graph.get_source_pose_port(source).FixValue(self.sg_context, others)
        return self.scene_graph.get_query_output_port().Eval(self.sg_context)

    def distances(self, R, p, groups=None, t=0.0):
        """{obstacle: min over its geometries and the vehicle's of the pair's signed distance}."""
        query = self.query(R, p, t)
        groups = self.obstacles if groups is None else groups
        return {
            name: min(query.ComputeSignedDistancePairClosestPoints(v, g).distance for v in self.vehicle for g in ids)
            for name, ids in groups.items()
        }


def random_poses(rng, count, lower, upper):
    """``count`` (R, p): uniformly random rotations, positions uniform in the box [lower, upper]."""
    for _ in range(count):
        q = rng.normal(size=4)
        yield RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix(), rng.uniform(lower, upper)


def ours(world, R, p, t=0.0):
    return {o.name: c.distance for o, c in zip(world.obstacles, world.proximities(R, p, t))}


def compare(world, user, names, rng, count, lower, upper, groups=None, t=None):
    """max |SceneWorld − user SceneGraph| over ``count`` random poses; ``names`` maps our obstacle names
    to the user's."""
    worst = 0.0
    for k, (R, p) in enumerate(random_poses(rng, count, lower, upper)):
        time = 0.0 if t is None else t[k]
        theirs = user.distances(R, p, groups, time)
        mine = ours(world, R, p, time)
        assert sorted(mine) == sorted(names)
        for name, user_name in names.items():
            worst = max(worst, abs(mine[name] - theirs[user_name]))
    return worst


# ---------------------------------------------------------------------------------------- conversions


def _shapes(tmp_path):
    rotor_like = np.array(
        [[0, 0, 0], [1.2, 0, 0], [0, 0.8, 0], [0, 0, 1.0], [0.2, 0.2, 0.2]], float
    )  # one point inside
    tetra = [(0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)]
    obj = tmp_path / "rock.obj"
    obj.write_text(_obj(rotor_like[:4] * [1.0, 1.3, 0.7], tetra))
    memory = Convex(InMemoryMesh(mesh_file=MemoryFile(_obj(rotor_like, tetra + [(0, 1, 4)]), ".obj", "gem")), 1.5)
    rng = np.random.default_rng(3)
    poses = [
        RigidTransform(RollPitchYaw(rng.uniform(-1, 1, 3)), p)
        for p in ([0, 0, 0], [4, 0, 1], [0, 4, 0], [-4, 0, 0], [0, -4, 1], [4, 4, 0], [-4, -4, 2], [-4, 4, -1])
    ]
    shapes = [
        Box(1.0, 2.0, 0.5),
        Sphere(0.7),
        Cylinder(0.4, 2.0),
        Capsule(0.3, 1.5),
        Ellipsoid(0.6, 1.0, 0.4),
        memory,
        Mesh(str(obj), 2.0),
        Convex(str(obj), 0.8),
    ]
    return [(f"{type(s).__name__.lower()}_{i}", s, X) for i, (s, X) in enumerate(zip(shapes, poses))]


def test_shapes_match_the_users_scene_graph(tmp_path):
    obstacles = _shapes(tmp_path)
    scene = scene_from_shapes(obstacles, name="shapes", vehicle_geometry=VEHICLE)
    assert [o.shape.type for o in scene.obstacles] == [
        "box",
        "sphere",
        "cylinder",
        "capsule",
        "ellipsoid",
        "mesh",
        "mesh",
        "mesh",
    ]
    assert scene.obstacles[4].shape.params["radii"].tolist() == [0.6, 1.0, 0.4]
    assert all(o.shape.params["convex"] for o in scene.obstacles[5:])
    assert len(scene.obstacles[5].shape.params["vertices"]) == 4  # the hull: the inner point is gone, scale 1.5 applied
    assert np.allclose(np.ptp(scene.obstacles[5].shape.params["vertices"], axis=0), [1.8, 1.2, 1.5])
    user = UserGraph(obstacles)
    world = SceneWorld(scene)
    worst = compare(world, user, {n: n for n, _, _ in obstacles}, np.random.default_rng(0), 24, [-6, -6, -3], [6, 6, 4])
    assert worst <= TOLERANCE, worst


def test_half_space_is_a_cube_under_the_plane():
    """Exact within the footprint: the box's and rotor's lowest vertex above a tilted plane (Drake cannot
    measure a box against a HalfSpace), and a sphere against the HalfSpace in the user's SceneGraph."""
    X = RigidTransform(RollPitchYaw(0.2, -0.1, 0.7), [1.0, -2.0, 0.5])
    n, q = X.rotation().matrix()[:, 2], X.translation()
    scene = scene_from_shapes(
        [("ground", HalfSpace(), X)], vehicle_geometry=VEHICLE, bounds=([-10, -10, 0], [10, 10, 10])
    )
    cube = scene.obstacles[0].shape
    side = 2 * np.linalg.norm([20, 20, 10])
    assert cube.type == "box" and np.allclose(cube.params["size"], side)
    top = shape_mesh(cube).vertices
    assert np.allclose(np.sort((top - q) @ n)[-4:], 0.0, atol=1e-9)  # four corners on the plane
    assert np.linalg.norm(np.cross((np.array([0.0, 0.0, 5.0]) - (cube.position + n * side / 2)), n)) < 1e-9  # centred
    assert np.allclose(scene_from_shapes([("g", HalfSpace(), X)]).obstacles[0].shape.params["size"], 200.0)
    world = SceneWorld(scene)
    corners = np.array([[sx * 0.4, sy * 0.125, sz * 0.15] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    rim = np.concatenate([np.column_stack([DISK, np.full(16, z)]) for z in (0.18, 0.22)])
    vertices = np.concatenate([corners, rim])
    rng = np.random.default_rng(1)
    worst = 0.0
    for R, p in random_poses(rng, 20, [-8, -8, 2], [8, 8, 9]):
        expected = float(np.min((vertices @ R.T + p - q) @ n))
        worst = max(worst, abs(world.proximities(R, p)[0].distance - expected))
    assert worst <= TOLERANCE, worst
    ball = [(Sphere(0.5), RigidTransform([0.1, 0.2, 0.3]))]
    user = UserGraph([("ground", HalfSpace(), X)], vehicle=ball)
    world = SceneWorld(
        scene_from_shapes([("ground", HalfSpace(), X)], vehicle_geometry=ball, bounds=([-10, -10, 0], [10, 10, 10]))
    )
    worst = compare(world, user, {"ground": "ground"}, rng, 20, [-8, -8, 2], [8, 8, 9])
    assert worst <= TOLERANCE, worst


def test_model_file_matches_the_same_world_built_by_hand():
    """forest.sdf through Drake's Parser, against the same trees built by hand from the file's numbers
    (read here with the XML library) in a SceneGraph of our own."""
    scene = scene_from_model_file(FOREST, vehicle_geometry=VEHICLE)
    assert scene.name == "forest" and scene.path == FOREST and 20 <= len(scene.obstacles) <= 60
    assert {o.shape.type for o in scene.obstacles} == {"box", "cylinder", "capsule", "ellipsoid", "sphere"}
    by_hand = []
    root = ElementTree.parse(FOREST).getroot()
    for link in root.iter("link"):
        X_WL = RigidTransform([float(v) for v in (link.findtext("pose") or "0 0 0 0 0 0").split()[:3]])
        for collision in link.iter("collision"):
            xyz = [float(v) for v in collision.findtext("pose").split()[:3]]
            geometry = collision.find("geometry")[0]
            numbers = [float(v) for v in " ".join(e.text for e in geometry).split()]
            shape = {
                "box": lambda v: Box(*v),
                "cylinder": lambda v: Cylinder(*v),
                "capsule": lambda v: Capsule(*v),
                "sphere": lambda v: Sphere(*v),
                "ellipsoid": lambda v: Ellipsoid(*v),
            }[geometry.tag](numbers)
            by_hand.append((f"{link.get('name')}/{collision.get('name')}", shape, X_WL.multiply(RigidTransform(xyz))))
    assert len(by_hand) == len(scene.obstacles)
    names = {}
    for o in scene.obstacles:
        match = re.fullmatch(r"forest::(?:(tree_\d+)::)?(\w+)", o.name)
        names[o.name] = f"{match.group(1) or 'ground'}/{match.group(2)}"
    assert sorted(names.values()) == sorted(n for n, _, _ in by_hand)
    trunk = scene.obstacle("forest::tree_01::trunk")
    assert trunk.color[0] > trunk.color[1]  # the visual's bark colour, not the default
    user = UserGraph(by_hand)
    world = SceneWorld(scene)
    worst = compare(world, user, names, np.random.default_rng(2), 20, [5, -9, 1], [40, 9, 7])
    assert worst <= TOLERANCE, worst


def test_a_users_scene_graph_is_read_without_the_vehicle():
    from dgmc_drake.vehicles import Helicopter

    obstacles = [
        ("pole", Cylinder(0.3, 4.0), RigidTransform([3.0, 0.0, 2.0])),
        ("rock", Sphere(1.0), RigidTransform([0.0, 4.0, 1.0])),
    ]
    helicopter = Helicopter()
    user = UserGraph(obstacles, build=lambda builder, sg: helicopter.register_geometry(sg))
    full = scene_from_scene_graph(user.scene_graph, user.context, name="user")  # the root context works too
    inspector = user.scene_graph.model_inspector()
    own = [
        inspector.GetName(g)
        for g in inspector.GetAllGeometryIds(Role.kProximity)
        if inspector.BelongsToSource(g, user.registration)
    ]  # the helicopter's own geometry, if it has the role
    assert sorted(o.name for o in full.obstacles) == sorted(["pole", "rock", "user_vehicle_0", "user_vehicle_1", *own])
    heli = helicopter.get_name()
    for exclude in (
        [user.vehicle_source, user.registration],
        [user.frame, user.registration],
        [*user.vehicle, user.registration],
        ["user_vehicle_0", "user_vehicle_1", heli],
        ["user_vehicle", heli],
        ["user_vehicle_body", heli],
    ):
        scene = scene_from_scene_graph(user.scene_graph, user.sg_context, exclude=exclude, vehicle_geometry=VEHICLE)
        assert [o.name for o in scene.obstacles] == ["pole", "rock"], exclude
    world = SceneWorld(scene)
    worst = compare(
        world, user, {"pole": "pole", "rock": "rock"}, np.random.default_rng(4), 20, [-3, -3, -1], [6, 6, 4]
    )
    assert worst <= TOLERANCE, worst


def test_a_plant_at_its_current_poses():
    """A MultibodyPlant's free body, moved in its context, is read where it is now (through the plant's own
    query port, from the plant's context or the diagram's)."""
    model = """<?xml version="1.0"?><sdf version="1.9"><model name="yard">
      <link name="crate"><collision name="c"><geometry><box><size>1 2 3</size></box></geometry></collision></link>
      <link name="post"><collision name="c"><geometry><cylinder><radius>0.2</radius><length>2</length></cylinder>\
</geometry></collision></link>
      <joint name="fix" type="fixed"><parent>world</parent><child>post</child></joint></model></sdf>"""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    Parser(plant).AddModelsFromString(model, "sdf")
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    X = RigidTransform(RollPitchYaw(0.3, 0.2, 0.1), [5.0, -1.0, 2.0])
    plant.SetFreeBodyPose(plant_context, plant.GetBodyByName("crate"), X)
    for system, ctx in ((plant, plant_context), (plant, context), (scene_graph, context)):
        scene = scene_from_scene_graph(system, ctx)
        assert [o.name for o in scene.obstacles] == ["yard::crate::c", "yard::post::c"]  # repeated names: frame-scoped
        crate = scene.obstacles[0].shape
        assert np.allclose(crate.position, X.translation()) and np.allclose(crate.rotation, X.rotation().matrix())
        assert np.allclose(crate.params["size"], [1, 2, 3])
    assert [o.name for o in scene_from_scene_graph(plant, context, exclude="yard::crate").obstacles] == [
        "yard::post::c"
    ]
    assert scene_from_scene_graph(plant, context, exclude="yard::").obstacles == ()


# ------------------------------------------------------------------------------------- into a diagram


def _scene_file(tmp_path):
    (tmp_path / "ell.obj").write_text(
        _obj(
            [
                [0, 0, 0],
                [3, 0, 0],
                [3, 1, 0],
                [1, 1, 0],
                [1, 3, 0],
                [0, 3, 0],
                [0, 0, 1],
                [3, 0, 1],
                [3, 1, 1],
                [1, 1, 1],
                [1, 3, 1],
                [0, 3, 1],
            ],
            [
                (0, 2, 1),
                (0, 3, 2),
                (0, 5, 3),
                (3, 5, 4),
                (6, 7, 8),
                (6, 8, 9),
                (6, 9, 11),
                (9, 10, 11),
                (0, 1, 7),
                (0, 7, 6),
                (1, 2, 8),
                (1, 8, 7),
                (2, 3, 9),
                (2, 9, 8),
                (3, 4, 10),
                (3, 10, 9),
                (4, 5, 11),
                (4, 11, 10),
                (5, 0, 6),
                (5, 6, 11),
            ],
        )
    )
    path = tmp_path / "mixed.yaml"
    path.write_text("""
name: mixed
obstacles:
  - {name: crate, type: box, size: [1, 2, 1], position: [3, 0, 0.5], rpy: [0, 0, 0.4], color: [0.8, 0.2, 0.2, 1]}
  - {name: ball, type: sphere, radius: 0.6, position: [-3, 1, 1]}
  - {name: bush, type: ellipsoid, radii: [1.0, 0.6, 0.8], position: [0, -4, 1], rpy: [0.3, 0, 0]}
  - {name: wall, type: polygon, vertices: [[-1, 3], [1, 3], [1, 4], [-1, 4]], z: [0, 2]}
  - {name: ell, type: mesh, file: ell.obj, convex: false, position: [-6, -6, 0]}
  - {name: hill, type: heightmap, heights: [[0, 0.5, 0], [0.5, 1.5, 0.5], [0, 0.5, 0]], resolution: 2, \
origin: [4, 4], base: -1}
  - {name: goal, type: cylinder, radius: 1, length: 0.1, position: [0, 0, 0.05], collide: false}
  - name: car
    type: box
    size: [1.5, 0.8, 0.6]
    waypoints: {time: [0, 2, 4], position: [[-4, 0, 0.3], [0, 2, 0.3], [4, 2, 1.3]]}
vehicle:
  geometry: [{type: box, size: [0.8, 0.25, 0.3]}]
""")
    return load_scene(path)


def test_add_scene_to_diagram_matches_scene_world(tmp_path):
    scene = _scene_file(tmp_path)
    world = SceneWorld(scene, vehicle_geometry=scene_from_shapes([], vehicle_geometry=VEHICLE).vehicle_geometry)
    user = UserGraph(build=lambda builder, sg: add_scene_to_diagram(scene, builder, sg))
    registration = user.registration
    assert sorted(registration.proximity_ids) == sorted(o.name for o in scene.colliding)
    assert len(registration.proximity_ids["hill"]) == 8 and len(registration.proximity_ids["ell"]) >= 2
    assert list(registration.frame_ids) == ["car"] and registration.poses is not None
    assert set(registration.illustration_ids) == {o.name for o in scene.obstacles}
    inspector = user.scene_graph.model_inspector()
    assert inspector.NumGeometriesWithRole(Role.kIllustration) == len(scene.obstacles)
    ids = {name: ids for name, ids in registration.proximity_ids.items()}
    times = np.random.default_rng(5).uniform(-1, 5, 24)
    rng = np.random.default_rng(6)
    worst = 0.0
    closest = []
    for k, (R, p) in enumerate(random_poses(rng, 24, [-7, -7, 0.5], [7, 7, 4])):
        theirs = user.distances(R, p, ids, times[k])
        mine = ours(world, R, p, times[k])
        # inside the terrain SceneWorld reports the depth below its surface instead of the prisms' (see world.py)
        worst = max(worst, max(abs(mine[n] - theirs[n]) for n in ids if n != "hill" or theirs[n] >= 0))
        closest.append(min(mine.values()))
    assert worst <= TOLERANCE, worst
    assert min(closest) < 0.3  # the poses come near the obstacles (one penetrates)
    query = user.query(np.eye(3), [0.0, 0.0, 30.0], 1.0)
    pairs = query.ComputeSignedDistancePairwiseClosestPoints()
    assert all((pair.id_A in user.vehicle) != (pair.id_B in user.vehicle) for pair in pairs)  # scene pairs filtered
    # and back: the user's SceneGraph read without the vehicle is the scene at t = 0
    back = scene_from_scene_graph(user.scene_graph, user.context, exclude=user.vehicle_source)
    assert len(back.obstacles) == sum(map(len, ids.values()))


# ------------------------------------------------------------------------------------------- refusals


def test_refusals_name_the_geometry_and_the_field(tmp_path):
    with pytest.raises(SceneError, match=r"obstacles\[1\] \(cone\): its shape MeshcatCone is not supported"):
        scene_from_shapes([("a", Sphere(1.0), RigidTransform()), ("cone", MeshcatCone(1.0), RigidTransform())])
    with pytest.raises(SceneError, match=r"obstacles\[0\] \(x\): its shape a str, not a Drake shape"):
        scene_from_shapes([("x", "box", RigidTransform())])
    with pytest.raises(
        SceneError, match=r"obstacles\[0\] \(x\): a pose must be a RigidTransform or a 4×4 matrix, got shape \(3,\)"
    ):
        scene_from_shapes([("x", Sphere(1.0), [1, 2, 3])])
    with pytest.raises(SceneError, match=r"vehicle_geometry\[0\]: a HalfSpace cannot be vehicle geometry"):
        scene_from_shapes([], vehicle_geometry=[(HalfSpace(), RigidTransform())])
    with pytest.raises(TypeError, match=r"scene_from_shapes\(\) got an unexpected keyword argument 'bound'"):
        scene_from_shapes([], bound=([0, 0, 0], [1, 1, 1]))
    with pytest.raises(SceneError, match=r"bounds: lower"):
        scene_from_shapes([], bounds=([0, 0, 0], [1, -1, 1]))
    with pytest.raises(SceneError, match=rf"more than {limits.MAX_OBSTACLES} obstacles \(limits.MAX_OBSTACLES\)"):
        sphere = Sphere(1.0)
        scene_from_shapes((f"s{i}", sphere, RigidTransform([3.0 * i, 0, 0])) for i in range(limits.MAX_OBSTACLES + 1))
    user = UserGraph([("pole", Cylinder(0.3, 4.0), RigidTransform([3.0, 0.0, 2.0]))])
    other = UserGraph([("pole", Cylinder(0.3, 4.0), RigidTransform())])
    with pytest.raises(SceneError, match=r"exclude\[1\]: must be a SourceId, FrameId, GeometryId or a name, got a int"):
        scene_from_scene_graph(user.scene_graph, user.context, exclude=[user.vehicle_source, 7])
    with pytest.raises(SceneError, match=r"exclude\[0\]: no source, frame or geometry is named 'helicopter'"):
        scene_from_scene_graph(user.scene_graph, user.context, exclude=["helicopter"])
    with pytest.raises(SceneError, match=r"exclude\[0\]: geometry id \d+ is not registered with this SceneGraph"):
        scene_from_scene_graph(user.scene_graph, user.context, exclude=[other.vehicle[0]])
    with pytest.raises(SceneError, match=r"context: neither a context of this SceneGraph"):
        scene_from_scene_graph(user.scene_graph, other.context)
    with pytest.raises(SceneError, match=r"scene_graph: must be a SceneGraph or a MultibodyPlant, got a str"):
        scene_from_scene_graph("sg", user.context)


def test_too_many_geometries_in_a_scene_graph(monkeypatch):
    user = UserGraph([(f"post{i}", Cylinder(0.3, 4.0), RigidTransform([3.0 * i, 0.0, 2.0])) for i in range(4)])
    monkeypatch.setattr(limits, "MAX_OBSTACLES", 5)
    with pytest.raises(SceneError, match=r"scene-graph: 6 proximity geometries, more than 5 \(limits.MAX_OBSTACLES\)"):
        scene_from_scene_graph(user.scene_graph, user.context)
    assert len(scene_from_scene_graph(user.scene_graph, user.context, exclude=user.vehicle_source).obstacles) == 4


def test_model_file_refusals_do_not_quote_the_file(tmp_path):
    bad = tmp_path / "bad.sdf"
    bad.write_text(
        '<?xml version="1.0"?><sdf version="1.9"><model name="m"><link name="l">'
        '<collision name="c"><geometry><box><size>SECRET-TEXT</size></box></geometry></collision></link></model></sdf>'
    )
    with pytest.raises(SceneError, match=r"^bad.sdf: Drake's Parser refused it") as refused:
        scene_from_model_file(bad)
    assert "SECRET" not in str(refused.value)
    with pytest.raises(SceneError, match=r"world.obj: a model file must end in one of \['.sdf', '.urdf', '.xml'\]"):
        scene_from_model_file(tmp_path / "world.obj")
    with pytest.raises(SceneError, match=r"missing.sdf: file not found"):
        scene_from_model_file(tmp_path / "missing.sdf")


def test_names_are_unique_short_and_safe():
    long = "model::" + "a" * 100 + "::collision"
    scene = scene_from_shapes(
        [
            (long, Sphere(1.0), RigidTransform()),
            ("a/b", Sphere(1.0), RigidTransform([3, 0, 0])),
            ("a_b", Sphere(1.0), RigidTransform([6, 0, 0])),
            ("tab\there", Sphere(1.0), RigidTransform([9, 0, 0])),
            ("", Sphere(1.0), RigidTransform([12, 0, 0])),
        ]
    )
    names = [o.name for o in scene.obstacles]
    assert len(set(names)) == len(names) and all(len(n) <= 64 and n.isprintable() and "/" not in n for n in names)
    assert names[0].startswith("model::aaa") and names[0].endswith("::collision")
    assert names[1:] == ["a_b", "a_b#2", "tab_here", "geometry4"]


def test_ellipsoid_in_a_yaml_scene(tmp_path):
    path = tmp_path / "e.yaml"
    path.write_text("obstacles: [{type: ellipsoid, radii: [1, 2, 0.5], position: [0, 0, 1]}]\n")
    scene = load_scene(path)
    assert scene.obstacles[0].name == "ellipsoid0" and scene.obstacles[0].shape.params["radii"].tolist() == [1, 2, 0.5]
    assert np.allclose(shape_mesh(scene.obstacles[0].shape).bounds, [[-1, -2, 0.5], [1, 2, 1.5]], atol=0.05)
    path.write_text("obstacles: [{type: ellipsoid, radii: [1, 2]}]\n")
    with pytest.raises(SceneError, match=r"e.yaml: obstacles\[0\].radii: must have 3 entries, got 2"):
        load_scene(path)
    path.write_text("obstacles: [{type: ellipsoid, radii: [1, -2, 1]}]\n")
    with pytest.raises(SceneError, match=r"e.yaml: obstacles\[0\].radii\[1\]: must be positive"):
        load_scene(path)


def test_ellipsoid_is_drawn():
    from dgmc_drake.viz.scene_draw import draw_scene

    class Recorder:
        def __init__(self):
            self.meshes = {}

        def SetTriangleMesh(self, path, vertices, faces, rgba):
            self.meshes[path] = np.asarray(vertices).T

        def SetProperty(self, *args):
            pass

        def SetCameraPose(self, *args):
            pass

    X = RigidTransform(RollPitchYaw(0.0, 0.0, np.pi / 2), [1.0, 2.0, 3.0])
    recorder = Recorder()
    draw_scene(recorder, scene_from_shapes([("bush", Ellipsoid(1.0, 0.5, 0.25), X)]))
    V = recorder.meshes["/scene/bush/shape"]
    assert np.allclose(V.min(0), [0.5, 1.0, 2.75], atol=0.03) and np.allclose(V.max(0), [1.5, 3.0, 3.25], atol=0.03)


# --------------------------------------------------------------------------------------- DMOC in it


def _forest_flight(d_s, between_knots=None):
    """(problem, solution): a short helicopter flight past a trunk through forest.sdf (loaded by Drake's
    Parser) with clearance d_s, at the knots or between them, the canyon program's bounds; solved."""
    from dgmc_drake.optimization import DmocProblem
    from dgmc_drake.optimization.initialization import through_points
    from dgmc_drake.programs.helicopter_canyon import CONTROL_BOUNDS, rate_bounds
    from dgmc_drake.vehicles import Helicopter

    start, goal = np.eye(4), np.eye(4)
    start[:3, 3], goal[:3, 3] = (
        [5.0, 0.5, 3.0],
        [25.0, 1.0, 3.0],
    )  # the straight line runs through the trunk at x = 15.1
    scene = scene_from_model_file(FOREST, vehicle_geometry=VEHICLE, start=start, goal=goal)
    problem = DmocProblem(
        Helicopter(),
        12,
        (start, np.zeros(6)),
        (goal, np.zeros(6)),
        duration=(2.0, 12.0),
        velocity_bounds=rate_bounds(1.0),
        control_bounds=CONTROL_BOUNDS,
    )
    add_clearance_constraints(problem, SceneWorld(scene), d_s, between_knots=between_knots)
    solution = problem.solve("snopt", initial_guess=through_points(problem, np.array([[15.0, -1.8, 3.3]])))
    assert solution.success, solution.status
    return problem, solution


def test_dmoc_through_the_forest_keeps_clear_in_the_users_scene_graph():
    """A short flight past a trunk through forest.sdf (loaded by Drake's Parser), solved with clearance
    constraints; every knot's clearance is re-measured in a separate Parser-built SceneGraph."""
    d_s = 0.5
    _, solution = _forest_flight(d_s)
    user = UserGraph(model=FOREST)
    clearances = [min(user.distances(g[:3, :3], g[:3, 3]).values()) for g in solution.trajectory.g]
    assert min(clearances) >= d_s - TOLERANCE, min(clearances)
    assert min(clearances) < d_s + 0.05  # the trunk is in the way: the constraint is active


def test_helicopter_forest_program(tmp_path, capsys):
    """`dgmc run helicopter-forest` at a small N: solved through the SDF's forest, its knots clear in a
    Parser-built SceneGraph of the test's own; a model file that is not there is refused with exit code 2."""
    from dgmc_drake.cli import main
    from dgmc_drake.results import read_result

    out = tmp_path / "forest.json"
    assert main(["run", "helicopter-forest", "--N", "16", "--out", str(out)]) == 0
    record = read_result(out)
    assert record["success"] and record["model_file"] == "forest.sdf" and record["collision_geometries"] == 43
    assert "43 collision geometries" in capsys.readouterr().out
    g = np.array(record["configurations"]).reshape(-1, 4, 4)
    assert np.allclose(g[0][:3, 3], [3, 0, 3]) and np.abs(g[-1][:3, 3] - [47, 0, 3]).max() < 1e-6
    user = UserGraph(model=FOREST)
    clearance = min(min(user.distances(k[:3, :3], k[:3, 3]).values()) for k in g)
    assert record["min_clearance"] - 1e-9 <= clearance and clearance >= 0.5 - TOLERANCE
    assert main(["run", "helicopter-forest", "--model", str(tmp_path / "missing.sdf")]) == 2
    assert "missing.sdf: file not found" in capsys.readouterr().err


def test_dmoc_through_the_forest_keeps_clear_between_the_knots_in_the_users_scene_graph():
    """The issue's workflow end to end: forest.sdf through Drake's Parser, DMOC with the clearance guaranteed
    along the path (`between_knots`), and the user's own Parser-built SceneGraph measuring the path
    g_k τ(s h ξ_k) at 10 samples per segment, not only the knots: all ≥ d_s."""
    from dgmc_drake.geometry.constraints import segment_configurations

    d_s = 0.5
    problem, solution = _forest_flight(d_s, between_knots=4)
    trajectory = solution.trajectory
    path = segment_configurations(problem.maps, trajectory.g, trajectory.xi, trajectory.h, 10).reshape(-1, 4, 4)
    user = UserGraph(model=FOREST)
    clearances = [min(user.distances(g[:3, :3], g[:3, 3]).values()) for g in path]
    assert min(clearances) >= d_s - TOLERANCE, min(clearances)
