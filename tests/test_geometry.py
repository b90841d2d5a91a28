"""Scenes, SceneGraph distances and clearance constraints (dgmc_drake.geometry), each checked against an
independent computation: trimesh proximity (tests/clearance_check.py), the raw height grid, and
central differences of the constraint values."""

import textwrap

import numpy as np
import pytest
import trimesh
from clearance_check import central_differences, terrain_surface
from clearance_check import clearance as trimesh_clearance

from dgmc_drake.geometry import (
    SceneError,
    SceneWorld,
    add_clearance_constraints,
    builtin_scenes,
    heightmap_height,
    load_scene,
)
from dgmc_drake.geometry.constraints import ClearanceEvaluator
from dgmc_drake.geometry.meshes import heightmap_grid, heightmap_normal
from dgmc_drake.geometry.scene import Shape
from dgmc_drake.geometry.terrain import canyon_heights, rough_terrain_heights
from dgmc_drake.lie import SE2, SE3
from dgmc_drake.optimization.initialization import through_points

SPHERE = (Shape("sphere", {"radius": 0.3}),)


@pytest.fixture(scope="module")
def canyon():
    return load_scene("canyon")


@pytest.fixture(scope="module")
def canyon_world(canyon):
    return SceneWorld(canyon)


def test_builtin_scenes_load_and_their_ends_are_clear():
    names = builtin_scenes()
    assert set(names) >= {"canyon", "urban", "parking", "tunnel", "bugtrap", "rough-terrain"}
    for name in names:
        scene = load_scene(name)
        # every scene has a start; the task scenes without a fixed goal (coverage; moving-goal, whose goal
        # is its target's track) have none
        assert scene.name == name and scene.obstacles and scene.start is not None
        assert scene.goal is not None or name in ("coverage", "moving-goal"), name
        if scene.vehicle_geometry and len(scene.colliding) < 50:
            world = SceneWorld(scene)
            assert world.clearance(scene.start.configuration) > 0.3, name
            if scene.goal is not None:
                assert world.clearance(scene.goal.configuration) > 0.3, name


def test_shipped_height_grids_are_the_generators_output(canyon):
    assert np.array_equal(canyon.obstacle("terrain").shape.params["heights"], canyon_heights())
    rough = load_scene("rough-terrain").obstacle("terrain").shape.params
    assert np.array_equal(rough["heights"], rough_terrain_heights())
    doubled = rough_terrain_heights(5, 2.0)  # twice the unrounded heights, rounded once: within a rounding step
    assert np.abs(doubled - 2 * rough["heights"]).max() <= 1e-4 + 1e-12
    with pytest.raises(ValueError, match="roughness"):
        rough_terrain_heights(5, 0.0)
    assert rough["heights"].shape == (76, 31)


def _write(tmp_path, text, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize(
    "text, key",
    [
        ("obstacles: [{type: box, size: [1, 1]}]", "obstacles[0].size"),
        ("obstacles: [{type: box, size: [1, -1, 1]}]", "obstacles[0].size[1]"),
        ("obstacles: [{type: cone, radius: 1}]", "obstacles[0].type"),
        ("obstacles: [{type: sphere}]", "missing required key 'radius'"),
        ("obstacles: [{type: sphere, radius: 1, colour: [1, 0, 0]}]", "obstacles[0].colour"),
        ("obstacles: [{type: sphere, radius: 1, color: [2, 0, 0]}]", "obstacles[0].color"),
        (
            "obstacles: [{type: polygon, vertices: [[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]], z: [0, 1]}]",
            "strictly convex",
        ),
        ("obstacles: [{type: polygon, vertices: [[0, 0], [1, 0], [0, 1]], z: [1, 0]}]", "obstacles[0].z"),
        ("obstacles: [{type: mesh, file: missing.obj}]", "obstacles[0].file"),
        ("obstacles: [{type: heightmap, heights: [[0, 1], [0]], resolution: 1}]", "obstacles[0].heights"),
        ("obstacles: [{type: heightmap, heights: [[0, 1], [0, 1]], resolution: 1, base: 0.5}]", "obstacles[0].base"),
        ("obstacles: [{name: a, type: sphere, radius: 1}, {name: a, type: sphere, radius: 2}]", "obstacles[1].name"),
        ("obstacles: []\nstart: {position: [0, 0]}", "start.position"),
        ("obstacles: []\nplanar: yes please", "planar"),
        ("obstacles: {}", "obstacles"),
        ("obstacle: []", "obstacle"),
        (
            "obstacles: [{type: box, size: [1, 1, 1], waypoints: {time: [1, 0], position: [[0, 0, 0], [1, 1, 1]]}}]",
            "waypoints.time",
        ),
        ("obstacles: [\n", "not valid YAML"),
        ("!!python/object/apply:os.system ['echo hacked']", "not valid YAML"),
        ("obstacles: [{type: sphere, radius: 1%s}]" % ("0" * 400), "obstacles[0].radius"),
        ("obstacles: [{name: a/b, type: sphere, radius: 1}]", "obstacles[0].name"),
        (
            "obstacles: [{type: polygon, vertices: [[1, 0], [-0.809, 0.588], [0.309, -0.951], [0.309, 0.951], "
            "[-0.809, -0.588]], z: [0, 1]}]",
            "simple polygon",
        ),
        ("obstacles: []\nvehicle: []", "vehicle"),
        (
            "obstacles: []\nvehicle: {geometry: [{type: heightmap, heights: [[0, 0], [0, 0]], resolution: 1}]}",
            "vehicle.geometry[0].type",
        ),
        ("obstacles: [{type: heightmap, heights: strings.npy, resolution: 1}]", "obstacles[0].heights"),
        ("obstacles: [{type: heightmap, heights: [[0, 1], [0, 1]], resolution: 1, surface: spline}]", "surface"),
    ],
)
def test_malformed_scenes_name_the_file_and_the_key(tmp_path, text, key):
    np.save(tmp_path / "strings.npy", np.array([["a", "b"], ["c", "d"]]))
    path = _write(tmp_path, text, "bad_scene.yaml")
    with pytest.raises(SceneError) as error:
        load_scene(path)
    assert "bad_scene.yaml" in str(error.value) and key in str(error.value)


def test_unknown_scene_names_the_builtin_ones():
    with pytest.raises(SceneError, match="canyon"):
        load_scene("atlantis")


def test_heightmap_height_is_the_triangulated_grid(canyon):
    params = canyon.obstacle("terrain").shape.params
    surface = terrain_surface(params)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.1, 59.9, 200), rng.uniform(-23.9, 23.9, 200)
    z = heightmap_height(params, x, y)
    # the vertical ray through (x, y) meets the independent surface mesh at z
    hits, rays, _ = surface.ray.intersects_location(
        np.column_stack([x, y, np.full(200, 100.0)]), np.tile([0, 0, -1.0], (200, 1))
    )
    top = np.full(200, -np.inf)
    for point, ray in zip(hits, rays):
        top[ray] = max(top[ray], point[2])
    assert np.abs(top - z).max() < 1e-9
    assert np.isnan(heightmap_height(params, -1.0, 0.0))


def _cubic(params):
    return {**params, "surface": "cubic"}


def test_cubic_surface_is_the_interpolating_spline():
    """Not-a-knot cubic splines reproduce cubics: a tensor-product cubic sampled on the grid comes back
    exactly between the vertices, with its gradient."""
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=4), rng.normal(size=4)
    params = {"resolution": 0.5, "origin": np.array([1.0, -2.0]), "base": -50.0, "surface": "cubic"}
    X, Y = np.meshgrid(1.0 + 0.5 * np.arange(9), -2.0 + 0.5 * np.arange(7), indexing="ij")
    params["heights"] = np.polyval(a, X) * np.polyval(b, Y)
    x, y = rng.uniform(1.0, 5.0, 300), rng.uniform(-2.0, 1.0, 300)
    assert np.abs(heightmap_height(params, x, y) - np.polyval(a, x) * np.polyval(b, y)).max() < 1e-9
    gradient = np.column_stack(
        [np.polyval(np.polyder(a), x) * np.polyval(b, y), np.polyval(a, x) * np.polyval(np.polyder(b), y)]
    )
    expected = np.column_stack([-gradient, np.ones(300)])
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    assert np.abs(heightmap_normal(params, x, y) - expected).max() < 1e-9
    assert np.isnan(heightmap_height(params, 0.9, 0.0)) and np.isnan(heightmap_normal(params, 3.0, 1.1)).all()


def test_cubic_surface_meets_the_vertices_with_a_continuous_slope():
    params = _cubic(load_scene("rough-terrain").obstacle("terrain").shape.params)
    X, Y, Z = heightmap_grid(params)
    assert np.abs(heightmap_height(params, X.ravel(), Y.ravel()) - Z.ravel()).max() < 1e-12
    # across the cell edge x = x_i the slope has no jump; the triangulation's does
    r, e = params["resolution"], 1e-7
    x, y = X[20:50, 10], Y[20:50, 10] + 0.3 * r

    def slope(surface, side):
        n = heightmap_normal({**params, "surface": surface}, x + side * e, y)
        return -n[:, 0] / n[:, 2]

    assert np.abs(slope("cubic", 1) - slope("cubic", -1)).max() < 1e-5
    assert np.abs(slope("linear", 1) - slope("linear", -1)).max() > 0.1
    # the normal is the height's central-difference gradient
    rng = np.random.default_rng(4)
    x, y, h = rng.uniform(0.1, 2.9, 100), rng.uniform(-0.5, 0.5, 100), 1e-6
    dz_dx = (heightmap_height(params, x + h, y) - heightmap_height(params, x - h, y)) / (2 * h)
    dz_dy = (heightmap_height(params, x, y + h) - heightmap_height(params, x, y - h)) / (2 * h)
    n = heightmap_normal(params, x, y)
    assert np.abs(-n[:, 0] / n[:, 2] - dz_dx).max() < 1e-6 and np.abs(-n[:, 1] / n[:, 2] - dz_dy).max() < 1e-6
    # and it is the not-a-knot tensor spline built one axis at a time
    from scipy.interpolate import make_interp_spline

    along_x = make_interp_spline(X[:, 0], Z, k=3, axis=0)(x)  # (points, ny): the x-splines at each point's x
    other = [make_interp_spline(Y[0], row, k=3)(v) for row, v in zip(along_x, y)]
    assert np.abs(heightmap_height(params, x, y) - other).max() < 1e-12


def test_cubic_surface_follows_its_grid_when_changed_in_place():
    params = _cubic(load_scene("rough-terrain").obstacle("terrain").shape.params)
    params["heights"] = params["heights"].copy()
    before = float(heightmap_height(params, 1.23, 0.11))
    params["heights"] += 0.5
    assert float(heightmap_height(params, 1.23, 0.11)) == pytest.approx(before + 0.5, abs=1e-12)


def test_scenegraph_holds_the_triangulation_of_a_cubic_surface(tmp_path):
    text = "obstacles: [{name: ground, type: heightmap, heights: [[0, 0.4, 0], [0.3, -0.2, 0.5], [0, 0.6, 0.1]], "
    text += "resolution: 1, surface: %s}]\nvehicle: {geometry: [{type: sphere, radius: 0.1}]}\n"
    worlds = {s: SceneWorld(load_scene(_write(tmp_path, text % s, f"{s}.yaml"))) for s in ("linear", "cubic")}
    assert worlds["cubic"].obstacles[0].shape.params["surface"] == "cubic"
    for point in ([0.7, 0.6, 0.9], [1.2, 1.3, 0.1], [0.5, 1.5, -0.1]):  # above, near and below the surface
        configuration = np.eye(4)
        configuration[:3, 3] = point
        assert worlds["cubic"].clearance(configuration) == worlds["linear"].clearance(configuration)


def test_terrain_distance_is_exact_for_non_convex_terrain(canyon):
    """A sphere above the canyon: SceneGraph's distance to the union of 1440 prisms equals trimesh's
    distance from its centre to the terrain surface, minus the radius (GJK tolerance ~1e-6)."""
    world = SceneWorld(canyon, vehicle_geometry=SPHERE)
    params = canyon.obstacle("terrain").shape.params
    surface = terrain_surface(params)
    rng = np.random.default_rng(1)
    centres = []
    while len(centres) < 60:
        x, y = rng.uniform(8, 52), rng.uniform(-16, 16)
        z = heightmap_height(params, x, y) + rng.uniform(0.5, 4.0)
        centres.append([x, y, z])
    centres = np.array(centres)
    _, expected, _ = trimesh.proximity.closest_point(surface, centres)
    got = [world.clearance(np.block([[np.eye(3), c[:, None]], [np.zeros((1, 3)), 1.0]])) for c in centres]
    assert np.abs(np.array(got) - (expected - 0.3)).max() < 1e-5
    # the convex hull of the terrain (what SceneGraph would make of one mesh) swallows nearly all of them
    hull = trimesh.convex.convex_hull(surface.vertices)
    assert hull.contains(centres).mean() > 0.9


def test_concave_mesh_is_split_into_convex_pieces(tmp_path):
    """A U-shaped block: a sphere in its notch is clear of it, which its convex hull would deny."""
    u = trimesh.util.concatenate(
        [
            trimesh.creation.box([1, 3, 1]).apply_translation([-1.5, 0, 0]),
            trimesh.creation.box([1, 3, 1]).apply_translation([1.5, 0, 0]),
            trimesh.creation.box([4, 1, 1]).apply_translation([0, -1.0, 0]),
        ]
    )
    u.export(tmp_path / "u.obj")
    scene_text = """
        obstacles:
          - {name: u, type: mesh, file: u.obj, convex: %s}
        vehicle: {geometry: [{type: sphere, radius: 0.2}]}
    """
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.9, 0.0]  # in the notch: 0.8 m from each arm, above the base
    split = SceneWorld(load_scene(_write(tmp_path, scene_text % "false")))
    hull = SceneWorld(load_scene(_write(tmp_path, scene_text % "true", "hull.yaml")))
    assert split.pieces[0] > 1 and hull.pieces[0] == 1
    assert hull.clearance(pose) < 0
    assert 0.2 < split.clearance(pose) < 0.85


def _se3_evaluator(world, influence=3.0):
    mask = np.ones(16, bool)
    mask[12:] = False
    return ClearanceEvaluator(world, np.eye(16)[:, mask], np.where(mask, 0.0, np.eye(4).ravel()), influence), mask


@pytest.mark.parametrize("off_group", [0.0, 1e-3])
def test_clearance_gradient_matches_central_differences_in_3d(canyon, canyon_world, off_group):
    """Box fuselage and 16-gon rotor against terrain prisms (polytope pairs: SceneGraph's distances are
    exact to rounding, so a 1e-6 step works), on the group and off it, as lifted iterates are. Off the
    group the value's first-order correction nᵀ(R − R̂)c is differentiated with n held: exact to
    O(|R − R̂| · curvature) (0.014 at 0.02 off, measured), hence the looser tolerance there."""
    evaluator, mask = _se3_evaluator(canyon_world)
    params = canyon.obstacle("terrain").shape.params
    rng = np.random.default_rng(2)
    checked = 0
    while checked < 8:
        g = SE3.exp(rng.normal(size=6))
        x, y = rng.uniform(10, 50), rng.uniform(-14, 14)
        g[:3, 3] = [x, y, heightmap_height(params, x, y) + rng.uniform(0.9, 2.0)]
        g[:3, :3] += off_group * rng.normal(size=(3, 3))
        z = g.ravel()[mask]
        values, J = evaluator.evaluate(z)
        if not 0.1 < values[0] < 2.5:
            continue
        assert np.abs(J - central_differences(evaluator, z)).max() < (2e-3 if off_group else 1e-5)
        checked += 1


def test_clearance_gradient_matches_central_differences_in_the_plane():
    """The car's box against walls (box), disks (spheres on the plane) and polygons (convex prisms), SE(2)."""
    scene = load_scene("tunnel")
    world = SceneWorld(scene)
    evaluator = ClearanceEvaluator(world, np.eye(9), np.zeros(9), 3.0)
    rng = np.random.default_rng(3)
    active = set()
    for _ in range(25):
        g = SE2.exp([rng.uniform(-np.pi, np.pi), 0, 0])
        g[:2, 2] = [rng.uniform(1, 11), rng.uniform(-1.2, 1.2)]
        values, J = evaluator.evaluate(g.ravel())
        if values.min() < 0.05:
            continue
        active |= {world.names[i] for i in np.flatnonzero(values < 3.0)}
        assert np.abs(J - central_differences(evaluator, g.ravel())).max() < 1e-5
    assert {"wall_south", "disk_2", "triangle", "quad"} <= active


def test_curved_shapes_get_approximate_distances_and_polytopes_exact_ones(tmp_path):
    """Why the planar scenes draw disks as spheres on the plane, and rotors as polygons: against the
    analytic distances, the sphere's and the 48-gon's are exact to rounding, while the cylinder's and the
    capsule's are GJK approximations (here 2.8e-7 and 1.9e-6 off; elsewhere the cylinder's also wobbles at
    ~1e-6 from one pose to the next, which stalled SNOPT on the tunnel)."""
    text = """
        planar: true
        obstacles: [%s]
        vehicle: {geometry: [{type: box, size: [0.7, 0.3, 0.15]}]}
    """
    r = 0.4
    angles = np.linspace(0, 2 * np.pi, 49)[:-1]
    gon = ", ".join(f"[{r * np.cos(a):.17g}, {r * np.sin(a):.17g}]" for a in angles)
    shapes = {
        "cylinder": "{type: cylinder, radius: 0.4, length: 2.0}",
        "capsule": "{type: capsule, radius: 0.4, length: 2.0}",
        "polygon": "{type: polygon, vertices: [%s], z: [-1, 1]}" % gon,
        "sphere": "{type: sphere, radius: 0.4}",
    }
    R = SE2.exp([0.4, 0, 0])
    errors, wobble = {}, {}
    for kind, entry in shapes.items():
        world = SceneWorld(load_scene(_write(tmp_path, text % entry, f"{kind}.yaml")))
        d = []
        for s in np.linspace(-1e-5, 1e-5, 21):
            g = R.copy()
            g[:2, 2] = [0.2, 0.95 + s]
            d.append(world.clearance(g))
        trend = np.polyval(np.polyfit(np.arange(21), d, 2), np.arange(21))
        wobble[kind] = np.abs(np.array(d) - trend).max()
        # exact answers in the box's frame: the disk's centre to the rectangle, minus r; the 48-gon's
        # vertices and edges against the rectangle's (2-D polygon distance, vertex–edge both ways)
        box = np.array([[-0.35, -0.15], [0.35, -0.15], [0.35, 0.15], [-0.35, 0.15]])
        centre = R[:2, :2].T @ (-np.array([0.2, 0.95]))
        if kind == "polygon":
            gon_points = (np.column_stack([r * np.cos(angles), r * np.sin(angles)]) - [0.2, 0.95]) @ R[:2, :2]
            exact = min(_point_polygon_distance(gon_points, box), _point_polygon_distance(box, gon_points))
        else:
            exact = np.linalg.norm(centre - np.clip(centre, [-0.35, -0.15], [0.35, 0.15])) - r
        errors[kind] = abs(d[10] - exact)
    assert wobble["polygon"] < 1e-12 and errors["polygon"] < 1e-12
    assert wobble["sphere"] < 1e-12 and errors["sphere"] < 1e-12
    assert errors["cylinder"] < 1e-5 and errors["capsule"] < 1e-5


def test_a_disk_as_a_polygon_has_a_kink_where_the_car_lies_along_an_edge_and_as_a_sphere_none(tmp_path):
    """The tunnel's disks are spheres: a 24-gon's distance to the car's box, as a function of the car's
    heading, has a kink where the box's side lies parallel to an edge (the closest vertex changes), which
    is where an optimum skirting the disk comes to rest and SNOPT then cannot certify it. The sphere's
    one-sided derivatives agree, and its value is the disk–rectangle distance."""
    text = """
        planar: true
        obstacles: [%s]
        vehicle: {geometry: [{type: box, size: [0.7, 0.3, 0.15], position: [0.25, 0, 0]}]}
    """
    r = 0.4
    angles = 2 * np.pi * np.arange(24) / 24
    gon = ", ".join(f"[{r * np.cos(a):.17g}, {r * np.sin(a):.17g}]" for a in angles)
    normal = np.pi / 24  # the outward normal of the edge between the vertices at 0 and 15 degrees
    apothem = r * np.cos(normal)
    heading = normal + np.pi / 2  # the body's y axis points at the disk: its left side (y = 0.15) faces it
    centre = (apothem + 0.1 + 0.15) * np.array([np.cos(normal), np.sin(normal)])

    def clearance(world, turn):
        g = SE2.exp([heading + turn, 0, 0])
        g[:2, 2] = centre - g[:2, :2] @ [0.25, 0.0]  # turned about the box's centre
        return world.clearance(g)

    e = 1e-5
    jumps = {}
    for kind, entry in {
        "polygon": "{type: polygon, vertices: [%s], z: [-1, 1]}" % gon,
        "sphere": "{type: sphere, radius: 0.4}",
    }.items():
        world = SceneWorld(load_scene(_write(tmp_path, text % entry, f"{kind}.yaml")))
        d0 = clearance(world, 0.0)
        jumps[kind] = (clearance(world, e) - d0) / e - (d0 - clearance(world, -e)) / e
        exact = {"polygon": 0.1, "sphere": 0.1 + apothem - r}[kind]
        assert abs(d0 - exact) < 1e-12
    assert jumps["polygon"] < -0.05  # a concave kink: the distance is largest along the edge
    assert abs(jumps["sphere"]) < 1e-4


def test_a_disk_inside_the_tunnel_car_is_pushed_out_sideways_not_through_the_roof(tmp_path):
    """A sphere's signed distance inside a box is to the box's nearest face. The tunnel's car box is taller
    than wide, so a disk whose centre lies inside its outline is resolved in the plane (a distance that
    changes as the car moves sideways); 0.15 m tall, the roof was nearer and the distance flat."""
    text = """
        planar: true
        plane_height: 0.1
        obstacles: [{type: sphere, radius: 0.05, position: [0, 0, 0.1]}]
        vehicle: {geometry: [{type: box, size: [0.7, 0.3, %s], position: [0.25, 0, 0]}]}
    """
    assert load_scene("tunnel").vehicle_geometry[0].params["size"][2] == 0.4

    def clearance(world, y):
        g = np.eye(3)
        g[:2, 2] = [-0.25, -y]  # the disk's centre at (0, y) from the box's centre
        return world.clearance(g)

    e = 1e-6
    for height, exact, slope in ((0.4, -(0.05 + 0.10), 1.0), (0.15, -(0.05 + 0.075), 0.0)):
        world = SceneWorld(load_scene(_write(tmp_path, text % height, f"car{height}.yaml")))
        assert clearance(world, 0.05) == pytest.approx(exact, abs=1e-12)
        assert (clearance(world, 0.05 + e) - clearance(world, 0.05 - e)) / (2 * e) == pytest.approx(slope, abs=1e-6)


def _point_polygon_distance(points, polygon):
    """min distance from points to the edges of a polygon (2-D)."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    best = np.inf
    for p in points:
        t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
        best = min(best, float(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1).min()))
    return best


def test_moving_obstacle_time_derivative(tmp_path):
    scene = load_scene(
        _write(
            tmp_path,
            """
        obstacles:
          - {name: other, type: box, size: [1, 1, 1], waypoints: {time: [0, 10], position: [[5, 0, 0], [-5, 0, 0]]}}
        vehicle: {geometry: [{type: sphere, radius: 0.5}]}
    """,
        )
    )
    world = SceneWorld(scene)
    mask = np.ones(16, bool)
    mask[12:] = False
    k = 4
    evaluator = ClearanceEvaluator(
        world, np.eye(16)[:, mask], np.where(mask, 0.0, np.eye(4).ravel()), 10.0, time_index=k
    )
    z = np.concatenate([np.eye(4)[:3].ravel(), [0.5]])  # vehicle at the origin, t = 4 · 0.5 = 2 s: box centre at x = 3
    values, J = evaluator.evaluate(z)
    assert abs(values[0] - 2.0) < 1e-6  # 3 − 0.5 (half box) − 0.5 (sphere)
    assert abs(J[0, -1] - k * (-1.0)) < 1e-6  # the box approaches at 1 m/s
    assert np.abs(J - central_differences(evaluator, z)).max() < 1e-5


def test_add_clearance_constraints_rejects_bad_requests(canyon_world):
    from dgmc_drake.optimization import DmocProblem
    from dgmc_drake.vehicles import Boat, Helicopter

    problem = DmocProblem(Helicopter(), 4, (np.eye(4), np.zeros(6)), (np.eye(4), np.zeros(6)), duration=1.0)
    with pytest.raises(ValueError, match="safety_distance"):
        add_clearance_constraints(problem, canyon_world, -1.0)
    with pytest.raises(ValueError, match="influence_distance"):
        add_clearance_constraints(problem, canyon_world, 1.0, 0.5)
    with pytest.raises(ValueError, match="knots"):
        add_clearance_constraints(problem, canyon_world, 0.5, knots=[0])
    boat = DmocProblem(Boat(), 4, (np.eye(3), np.zeros(3)), (np.eye(3), np.zeros(3)), duration=1.0)
    with pytest.raises(ValueError, match="3-D"):
        add_clearance_constraints(boat, canyon_world, 0.5)


def test_dmoc_with_clearance_goes_round_a_disk(tmp_path):
    """A boat (SE(2)) from rest to rest past a rock (a 24-gon) on the straight line; the solution's clearance,
    checked by trimesh, respects d_s, and the constraint is active."""
    from dgmc_drake.optimization import DmocProblem
    from dgmc_drake.vehicles import Boat

    rock = [[float(3.0 + 0.5 * np.cos(a)), float(0.05 + 0.5 * np.sin(a))] for a in np.linspace(0, 2 * np.pi, 25)[:-1]]
    scene = load_scene(
        _write(
            tmp_path,
            """
        planar: true
        obstacles: [{name: rock, type: polygon, vertices: %s, z: [-0.5, 0.5]}]
        vehicle: {geometry: [{type: box, size: [1.2, 0.5, 0.2]}]}
    """
            % rock,
        )
    )
    world = SceneWorld(scene)
    goal = np.eye(3)
    goal[0, 2] = 6.0
    problem = DmocProblem(Boat(), 24, (np.eye(3), np.zeros(3)), (goal, np.zeros(3)), duration=8.0)
    constraints = add_clearance_constraints(problem, world, 0.3)
    guess = through_points(problem, [[3.0, 1.5]])  # passes the rock on its north side
    assert world.min_clearance(guess.g) > 0.3
    solution = problem.solve("snopt", initial_guess=guess)
    assert solution.success, solution.status
    knots = world.min_clearance(solution.trajectory.g)
    assert abs(knots - 0.3) < 1e-6  # active
    independent = trimesh_clearance(scene, world.vehicle_geometry, solution.trajectory.g, spacing=0.05)
    assert knots - 1e-6 <= independent < knots + 5e-3
    assert len(constraints.bindings) == 24


def test_degenerate_mesh_is_a_scene_error(tmp_path):
    (tmp_path / "line.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    scene = load_scene(
        _write(
            tmp_path,
            "obstacles: [{name: flat, type: mesh, file: line.obj}]\n"
            "vehicle: {geometry: [{type: sphere, radius: 0.1}]}\n",
            "flat.yaml",
        )
    )
    with pytest.raises(SceneError, match="flat.yaml: obstacle 'flat'"):
        SceneWorld(scene)


def test_through_points_checks_the_points_shape():
    from dgmc_drake.optimization import DmocProblem
    from dgmc_drake.vehicles import Boat

    goal = np.eye(3)
    goal[0, 2] = 4.0
    problem = DmocProblem(Boat(), 8, (np.eye(3), np.zeros(3)), (goal, np.zeros(3)), duration=4.0)
    with pytest.raises(ValueError, match=r"shape \(P, 2\)"):
        through_points(problem, np.zeros((2, 3)))
    guess = through_points(problem, [[2.0, 1.0]])
    assert np.allclose(guess.g[-1], goal) and guess.g[:, 1, 2].max() > 0.5


@pytest.mark.parametrize(
    "kind, step, on_group, off_group",
    [("cylinder", 1e-3, 5e-3, 5e-3), ("capsule", 1e-3, 5e-3, 5e-3), ("polygon", 1e-6, 1e-6, 1e-3)],
)
def test_curved_obstacle_gradients_are_only_as_good_as_gjk(tmp_path, kind, step, on_group, off_group):
    """The car's box against a disk drawn three ways, on SE(2) and 1e-4 off it (DiscreteUpdateProblem
    iterates are free 3×3 matrices). The polygon's gradient matches central differences to 1e-6 on the
    group, and to the off-group correction's second-order term off it (measured up to 2e-4); for the
    cylinder and the capsule GJK's witness direction is off the true gradient by up to ~1e-3 (measured
    7e-5 to 1.2e-3), and the cylinder's value wobbles by ~1e-6 at some poses, so their differences need
    a 1e-3 step and their check a 5e-3 tolerance."""
    angles = np.linspace(0, 2 * np.pi, 49)[:-1]
    entry = {
        "cylinder": "{type: cylinder, radius: 0.4, length: 2.0}",
        "capsule": "{type: capsule, radius: 0.4, length: 2.0}",
        "polygon": "{type: polygon, vertices: [%s], z: [-1, 1]}"
        % ", ".join(f"[{0.4 * np.cos(a):.17g}, {0.4 * np.sin(a):.17g}]" for a in angles),
    }[kind]
    world = SceneWorld(
        load_scene(
            _write(
                tmp_path,
                f"""
        planar: true
        obstacles: [{entry}]
        vehicle: {{geometry: [{{type: box, size: [0.7, 0.3, 0.15]}}]}}
    """,
                f"{kind}.yaml",
            )
        )
    )
    evaluator = ClearanceEvaluator(world, np.eye(9), np.zeros(9), 5.0)
    rng = np.random.default_rng(7)
    for _ in range(10):
        g = SE2.exp([rng.uniform(-np.pi, np.pi), 0, 0])
        angle = rng.uniform(0, 2 * np.pi)
        g[:2, 2] = rng.uniform(0.9, 1.6) * np.array([np.cos(angle), np.sin(angle)])
        for off, tolerance in ((0.0, on_group), (1e-4, off_group)):
            z = g.copy()
            z[:2, :2] += off * rng.normal(size=(2, 2))
            values, J = evaluator.evaluate(z.ravel())
            assert values[0] > 0.05
            assert np.abs(J - central_differences(evaluator, z.ravel(), step)).max() < tolerance


def test_terrain_penetration_restores_upwards(canyon):
    """Inside the terrain the prisms' own answer is wrong (depth to internal walls, sideways normals);
    the world reports the deepest vertex's signed distance to the surface plane under it instead."""
    world = SceneWorld(canyon, vehicle_geometry=(Shape("box", {"size": np.array([0.4, 0.4, 0.4])}),))
    params = canyon.obstacle("terrain").shape.params
    for x, y, below in ((31.3, 0.7, 3.0), (41.5, 3.2, 1.0), (20.0, -5.0, 0.5)):
        g = np.eye(4)
        g[:3, 3] = [x, y, heightmap_height(params, x, y) - below]
        R, p = world.pose(g)
        found = world.proximities(R, p)[0]
        assert found.distance < -0.3 * below and found.normal[2] > 0.3  # depth along the slope's normal
        # its gradient still matches central differences (one surface triangle under the deepest vertex)
        evaluator, mask = _se3_evaluator(world, influence=10.0)
        z = g.ravel()[mask]
        values, J = evaluator.evaluate(z)
        assert np.abs(J - central_differences(evaluator, z)).max() < 1e-5
