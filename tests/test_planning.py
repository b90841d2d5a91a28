"""Trims, primitives, the library on disk and the roadmap planners (thesis Ch. 4).

Independent checks: the thesis' own trim numbers (Sec. 4.4.3); the continuous equations of motion
evaluated along the trim's G'-orbit; the vehicle's integrator stepping each trim and re-simulating every
primitive and every plan segment; plan clearance re-checked with trimesh (tests/clearance_check.py),
not with the planner's SceneGraph queries.
"""

import json

import numpy as np
import pytest
import trimesh
from clearance_check import clearance as trimesh_clearance
from clearance_check import obstacle_mesh

from dgmc_drake.geometry import load_scene
from dgmc_drake.geometry.world import SceneWorld
from dgmc_drake.planning import CarModel, HelicopterModel, PointMassModel, PrimitiveLibrary, build_library, library_key
from dgmc_drake.planning.roadmap import GoalRegion, Planner
from dgmc_drake.vehicles import Helicopter


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


# ---------------------------------------------------------------------------------------------- trims
@pytest.mark.parametrize(
    "v, omega_deg, roll_deg, collective", [((15, 0, 0), 30, -53.19, 5.89), ((10, 0, 0), 15, -15.48, 9.45)]
)
def test_helicopter_trim_reproduces_the_thesis_numbers(v, omega_deg, roll_deg, collective):
    trim = Helicopter().trim(v, np.radians(omega_deg))
    assert np.degrees(trim.roll) == pytest.approx(roll_deg, abs=0.01)
    assert trim.pitch == pytest.approx(0.0, abs=1e-15)
    # The thesis prints 5.89 for the first; g cos θ cos φ at its own roll of −53.19° is 5.879.
    assert trim.collective == pytest.approx(collective, abs=0.015)
    assert np.allclose(trim.xi, [0, 0, np.radians(omega_deg), *v])
    assert np.allclose(trim.controls, [trim.collective, 0, 0, 0])


def test_helicopter_trim_with_sideways_velocity_pitches():
    trim = Helicopter().trim((5, 2, 0), 0.5)
    assert trim.pitch == pytest.approx(-np.arcsin(2 * 0.5 / 9.81), rel=1e-12)
    assert trim.roll == pytest.approx(-np.arcsin(5 * 0.5 / (9.81 * np.cos(trim.pitch))), rel=1e-12)


@pytest.mark.parametrize(
    "v, omega, message",
    [
        ((0, 20, 0), 0.5, "v_y omega_z"),
        ((20, 0, 0), 0.5, "v_x omega_z"),
        ((1, 2), 0.1, "3-vector"),
        ((1, 0, np.nan), 0.1, "3-vector"),
        ((1, 0, 0), "fast", "omega_z"),
    ],
)
def test_helicopter_trim_refuses_infeasible_and_bad_requests(v, omega, message):
    with pytest.raises(ValueError, match=message):
        Helicopter().trim(v, omega)


def test_helicopter_trim_refuses_an_unknown_model():
    with pytest.raises(ValueError, match="model"):
        Helicopter().trim((1, 0, 0), 0.0, model="magic")


@pytest.mark.parametrize("v, omega", [((15, 0, 0), np.radians(30)), ((3, 1, 0.5), -0.4), ((0, 0, 0), 0.5)])
def test_continuous_trim_is_a_relative_equilibrium_of_the_continuous_model(v, omega):
    """ξ̇ = 0 from (2.3) at every attitude of the orbit R_z(ψ) R₀, and ġ = g ξ̂ stays in the orbit."""
    helicopter = Helicopter()
    trim = helicopter.trim(v, omega, model="continuous")
    for heading in (0.0, 1.0, -2.5):
        g = trim.configuration(heading, (1.0, 2.0, 3.0))
        g_dot, xi_dot = helicopter.continuous_dynamics(g, trim.xi, trim.controls)
        assert np.abs(xi_dot).max() < 1e-10
        # the rotation moves along the orbit: Ṙ = ω_z ẑ × R
        assert np.allclose(
            g_dot[:3, :3], omega * np.cross(np.eye(3)[2], g[:3, :3], axisa=0, axisb=0, axisc=0), atol=1e-12
        )


@pytest.mark.parametrize(
    "v, omega", [((15, 0, 0), np.radians(30)), ((3, 0, 1.5), 0.5), ((0, 0, 0), -0.5), ((6, 0, 0), 0.0)]
)
def test_discrete_trim_is_steady_under_the_vehicle_integrator(v, omega):
    helicopter = Helicopter(h=0.1)
    trim = helicopter.trim(v, omega, model="discrete")
    state = trim.state(0.7, (1.0, -2.0, 5.0))
    states = helicopter.simulate(state, np.tile(trim.controls, (200, 1)))
    assert np.abs(states[:, 16:] - trim.node_velocity).max() < 1e-9
    R = states[:, :16].reshape(-1, 4, 4)[:, :3, :3]
    # roll and pitch stay: the body's image of the world vertical is constant
    assert np.abs(R[:, 2, :] - R[0, 2, :]).max() < 1e-9
    # yaw advances at ω_z (to the map's O(h²))
    heading = np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    assert heading[-1] - heading[0] == pytest.approx(200 * 0.1 * omega, rel=1e-3, abs=1e-12)


def test_thesis_trim_drifts_when_turning_banked_and_holds_straight():
    """The closed form balances forces at the first attitude only: a banked turn about the body z-axis
    rotates gravity in the body frame (measured: the body velocity is off by metres per second within
    2 s); straight flight (ω_z = 0) is exact."""
    helicopter = Helicopter(h=0.01)
    banked = helicopter.trim((15, 0, 0), np.radians(30))
    states = helicopter.simulate(banked.state(), np.tile(banked.controls, (200, 1)))
    assert np.abs(states[-1, 16:] - banked.xi).max() > 1.0
    straight = helicopter.trim((6, 0, 1), 0.0)
    states = helicopter.simulate(straight.state(), np.tile(straight.controls, (200, 1)))
    assert np.abs(states[:, 16:] - straight.xi).max() < 1e-10


def test_car_trims_are_steady_forward_and_reverse():
    model = CarModel()
    for trim in model.trims():
        states = model.simulate(trim.state, np.tile(trim.controls, (40, 1)))
        assert np.abs(states[:, 9:] - trim.state[9:])[:, [0, 1, 2, 4, 5, 6]].max() < 1e-12, trim.name
    names = {t.name for t in model.trims()}
    assert {
        "forward_left",
        "forward_right",
        "reverse_left",
        "reverse_right",
        "forward_straight",
        "reverse_straight",
        "rest",
    } <= names


# ---------------------------------------------------------------------------------------------- library
@pytest.fixture(scope="module")
def point_mass_library(tmp_path_factory):
    path = tmp_path_factory.mktemp("library") / "point_mass.json"
    model = PointMassModel()
    return build_library(model, path, seeds=2, progress=False), path


def test_library_primitives_are_steps_of_the_integrator_and_compatible(point_mass_library):
    library, _ = point_mass_library
    model = library.model
    assert not library.failed
    kinds = [p.kind for p in library.primitives]
    assert kinds.count("trim") == 9 * 5 and kinds.count("maneuver") == 8 * 4
    for p in library.primitives:
        again = model.simulate(library.trims[p.start].state, p.controls)
        assert np.abs(again - p.states).max() < 1e-12
        # the end is the end trim's reference placed by the displacement
        assert np.abs(model.place(p.displacement, library.trims[p.end].state) - p.states[-1]).max() < 1e-9
        assert p.cost == pytest.approx(model.h * (np.sum(p.controls**2) + model.time_weight * p.steps))
    # coasting times τ_min 2^i
    coasts = sorted(p.steps for p in library.primitives if p.kind == "trim" and p.start == "v0_3")
    assert coasts == [2, 4, 8, 16, 32]
    first = next(i for i, p in enumerate(library.primitives) if p.name == "rest->v0_2")
    follow = [i for i, p in enumerate(library.primitives) if library.compatible(first, i)]
    assert follow and all(library.primitives[i].start == "v0_2" for i in follow)


def test_maneuvers_are_the_best_of_their_seeds(point_mass_library):
    library, _ = point_mass_library
    for p in library.primitives:
        if p.kind == "maneuver":
            assert len(p.info["seeds"]) == 2 and p.info["seed"] in (0, 1)


def test_library_round_trips_through_json_and_refuses_a_stale_file(point_mass_library, tmp_path):
    library, path = point_mass_library
    data = json.loads(path.read_text())  # plain JSON, nothing executed
    assert data["key"] == library.key == library_key(PointMassModel(), 2, 5, 2, "snopt")
    loaded = PrimitiveLibrary.load(PointMassModel(), path)
    assert len(loaded) == len(library)
    for a, b in zip(loaded.primitives, library.primitives):
        assert a.name == b.name and np.array_equal(a.states, b.states) and np.array_equal(a.controls, b.controls)
    # another model (a different speed) must not take this file
    with pytest.raises(ValueError, match="stale"):
        PrimitiveLibrary.load(PointMassModel(speeds=(1.5,)), path)
    with pytest.raises(ValueError, match="not a"):
        bad = tmp_path / "bad.json"
        bad.write_text('{"format": 99}')
        PrimitiveLibrary.load(PointMassModel(), bad)
    # build_library on a stale file rebuilds and rewrites it
    copy = tmp_path / "copy.json"
    copy.write_text(path.read_text())
    rebuilt = build_library(PointMassModel(speeds=(1.5,)), copy, seeds=1, coasting_levels=2, progress=False)
    assert json.loads(copy.read_text())["key"] == rebuilt.key != library.key


def test_stopping_table_reaches_rest_from_every_trim(point_mass_library):
    library, _ = point_mass_library
    table = library.stopping(("rest",))
    assert set(table) == set(library.trims)
    sequence, displacement, cost = table["v0_0"]
    assert [library.primitives[i].name for i in sequence] == ["v0_0->rest"]
    assert np.allclose(displacement, library.primitives[sequence[0]].displacement)


# ---------------------------------------------------------------------------------------------- planner
@pytest.fixture(scope="module")
def bugtrap():
    scene = load_scene("bugtrap")
    return scene, SceneWorld(scene)


def _bugtrap_planner(library, world, scene, seed, **options):
    model = library.model
    goal = GoalRegion(scene.goal.configuration[:2, 2], 0.6, ("rest",))
    return Planner(
        library, world, model.element(scene.start.configuration[:2, 2]), goal, seed=seed, margin=0.05, **options
    )


def _independent_check(plan, scene, margin):
    """Clearance by trimesh at every knot (and no knot's centre inside an obstacle), each segment
    re-simulated by the integrator, the end at rest in the goal region."""
    configurations = plan.configurations
    assert trimesh_clearance(scene, scene.vehicle_geometry, configurations[::2], spacing=0.05) >= margin - 1e-3
    centres = np.column_stack(
        [configurations[:, 0, -1], configurations[:, 1, -1], np.full(len(configurations), scene.plane_height)]
    )
    for obstacle in scene.colliding:
        mesh = obstacle_mesh(obstacle)
        assert not np.any(trimesh.proximity.signed_distance(mesh, centres) > 0), obstacle.name
    worst, jump = plan.resimulation_error()
    assert worst < 1e-9 and jump < 1e-6


def test_bugtrap_plan_is_feasible_reaches_the_goal_and_improves(point_mass_library, bugtrap):
    library, _ = point_mass_library
    scene, world = bugtrap
    planner = _bugtrap_planner(library, world, scene, seed=1)
    plan = planner.run(max_iterations=400)
    assert plan is not None, "no path into the bug trap in 400 iterations"
    _independent_check(plan, scene, margin=0.05)
    end = plan.states[-1]
    assert np.linalg.norm(end[[2, 5]] - scene.goal.configuration[:2, 2]) <= 0.6 + 1e-9  # position entries of the 3x3
    assert np.abs(end[9:]).max() < 1e-9  # at rest
    costs = [c for _, c, _ in planner.history]
    assert costs == sorted(costs, reverse=True) and plan.cost == pytest.approx(costs[-1])
    # the plan's cost is the sum of its primitives' costs
    assert plan.cost == pytest.approx(sum(p.cost for p in plan.primitives))


def test_planner_is_deterministic_for_a_seed(point_mass_library, bugtrap):
    library, _ = point_mass_library
    scene, world = bugtrap
    runs = []
    for _ in range(2):
        planner = _bugtrap_planner(library, world, scene, seed=4)
        planner.run(max_iterations=150)
        runs.append(([n.edge for n in planner.nodes], None if planner.best is None else planner.best.cost))
    assert runs[0] == runs[1]
    other = _bugtrap_planner(library, world, scene, seed=5)
    other.run(max_iterations=150)
    assert [n.edge for n in other.nodes] != runs[0][0]


def test_remembered_collision_answers_change_nothing(point_mass_library, bugtrap):
    """The planner remembers whether a primitive placed at a pose collides; a planner that asks
    SceneGraph every time builds the same roadmap (hybrid mode, on past its first path)."""
    library, _ = point_mass_library
    scene, world = bugtrap

    class Forgetful(Planner):
        def _collides_primitive(self, pose, index):
            return self._collides(pose, self.library.primitives[index].states)

    runs = []
    for kind in (Planner, Forgetful):
        model = library.model
        goal = GoalRegion(scene.goal.configuration[:2, 2], 0.6, ("rest",))
        planner = kind(library, world, model.element(scene.start.configuration[:2, 2]), goal, seed=3, margin=0.05)
        planner.run(max_iterations=300)
        runs.append(
            (
                [(n.edge, n.cost, n.alive, n.pose.tobytes()) for n in planner.nodes],
                planner.history and [c for _, c, _ in planner.history],
                planner.collision_checks,
                planner.collision_cache_hits,
            )
        )
    assert runs[0][:2] == runs[1][:2] and runs[0][1]
    assert runs[0][3] > 0 and runs[1][3] == 0
    assert runs[0][2] < runs[1][2]  # fewer SceneGraph checks


def test_planner_refuses_bad_input(point_mass_library, bugtrap):
    library, _ = point_mass_library
    scene, world = bugtrap
    model = library.model
    goal = GoalRegion(scene.goal.configuration[:2, 2], 0.6, ("rest",))
    start = model.element(scene.start.configuration[:2, 2])
    with pytest.raises(ValueError, match="mode"):
        Planner(library, world, start, goal, mode="astar")
    with pytest.raises(ValueError, match="goal trim"):
        Planner(library, world, start, GoalRegion(goal.position, 0.6, ("hover",)))
    with pytest.raises(ValueError, match="start state collides"):
        Planner(library, world, model.element((8.25, 12.0)), goal)
    with pytest.raises(ValueError, match="radius"):
        GoalRegion((1, 1), 0.0, ("rest",))
    with pytest.raises(ValueError, match="stop"):
        Planner(library, world, start, goal).run()


# ---------------------------------------------------------------------------------------------- pieces
def test_arc_to_point_matches_a_brute_force_search():
    from dgmc_drake.planning.roadmap import _arc_to_point

    rng = np.random.default_rng(3)
    angles = np.linspace(0, 2 * np.pi, 100001)
    for _ in range(60):
        x, y = rng.uniform(-6, 6, 2)
        r = rng.uniform(0.3, 3.0)
        P = np.stack([r * np.sin(angles), r - r * np.cos(angles)], 1)  # on the left circle, heading = angle
        d = np.array([x, y]) - P
        length = np.linalg.norm(d, axis=1)
        ahead = d[:, 0] * np.cos(angles) + d[:, 1] * np.sin(angles) >= length * (1 - 1e-7)
        brute = np.where(ahead, r * angles + length, np.inf).min()
        got = float(_arc_to_point(x, y, r))
        if np.isfinite(brute):
            assert got == pytest.approx(brute, rel=1e-4, abs=1e-4)
        else:
            assert not np.isfinite(got)
    # straight ahead: the distance; at (0, 2r): half a circle
    assert float(_arc_to_point(5.0, 0.0, 1.0)) == pytest.approx(5.0)
    assert float(_arc_to_point(0.0, 2.0, 1.0)) == pytest.approx(np.pi)


@pytest.mark.parametrize("name", ["urban", "bugtrap", "parking", "canyon"])
def test_first_collision_agrees_with_the_clearance(name):
    """The broadphase (boxes round obstacles, a ball round the vehicle) never hides a knot closer than
    the margin: first_collision is None exactly when every knot's SceneGraph clearance keeps it."""
    scene = load_scene(name)
    world = SceneWorld(scene)
    rng = np.random.default_rng(11)
    lower, upper = (scene.lower, scene.upper) if scene.lower is not None else (np.zeros(3), np.ones(3))
    margin = 0.3
    for _ in range(150):
        p = rng.uniform(lower, upper)
        if scene.planar:
            c, s = np.cos(p[0]), np.sin(p[0])
            g = np.array([[c, -s, p[0]], [s, c, p[1]], [0, 0, 1.0]])
        else:
            from scipy.spatial.transform import Rotation

            g = np.eye(4)
            g[:3, :3] = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
            g[:3, 3] = p
        hit = world.first_collision([g], margin)
        assert (hit is None) == (world.clearance(g) >= margin), (p, world.clearance(g))


@pytest.mark.parametrize("name", ["urban", "bugtrap", "parking"])
def test_first_collision_agrees_with_the_clearance_next_to_every_obstacle(name):
    """The broadphase's boxes are tight round box obstacles (1 mm): knots sampled right next to each
    obstacle, where the ball round the vehicle just touches or just misses its box, still get the
    answer of SceneGraph's clearance."""
    from scipy.spatial.transform import Rotation

    from dgmc_drake.geometry.meshes import shape_mesh

    scene = load_scene(name)
    world = SceneWorld(scene)
    assert world._broadphase is not None
    rng = np.random.default_rng(5)
    margin = 0.3
    reach = world._vehicle_radius + margin + 0.2
    near = far = 0
    for obstacle in world.obstacles:
        V = np.asarray(shape_mesh(obstacle.shape).vertices, float)
        lower, upper = V.min(0) - reach, V.max(0) + reach
        for _ in range(150):
            p = rng.uniform(lower, upper)
            if scene.planar:
                c, s = np.cos(p[0] * 7), np.sin(p[0] * 7)
                g = np.array([[c, -s, p[0]], [s, c, p[1]], [0, 0, 1.0]])
            else:
                g = np.eye(4)
                g[:3, :3] = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
                g[:3, 3] = p
            clearance = world.clearance(g)
            hit = world.first_collision([g], margin)
            assert (hit is None) == (clearance >= margin), (obstacle.name, p, clearance)
            near += clearance < margin
            far += clearance >= margin
    assert near > 20 and far > 20


def _random_segment(rng, scene, lower, upper, step):
    """(g_k, ζ, g_{k+1} by an independent τ): a random pose and a random step ζ of size ~``step``."""
    from scipy.linalg import expm
    from scipy.spatial.transform import Rotation

    p = rng.uniform(lower, upper)
    if scene.planar:
        g = np.array(
            [[np.cos(7 * p[0]), -np.sin(7 * p[0]), p[0]], [np.sin(7 * p[0]), np.cos(7 * p[0]), p[1]], [0, 0, 1.0]]
        )
        zeta = rng.normal(size=3) * [0.5, step, step]
        A = np.array([[0, -zeta[0], zeta[1]], [zeta[0], 0, zeta[2]], [0, 0, 0]])
    else:
        g = np.eye(4)
        g[:3, :3] = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        g[:3, 3] = p
        zeta = np.concatenate([rng.normal(size=3) * 0.5, rng.normal(size=3) * step])
        A = np.zeros((4, 4))
        A[:3, :3] = [[0, -zeta[2], zeta[1]], [zeta[2], 0, -zeta[0]], [-zeta[1], zeta[0], 0]]
        A[:3, 3] = zeta[3:]
    return g, A, expm


HILLS = """name: hills
obstacles:
  - {name: hill, type: heightmap, heights: [[0, 0.5, 0, 1], [0.5, 1.5, 0.5, 0], [0, 0.5, 0, 2], \
[1, 0, 1, 0]], resolution: 2,
     origin: [0, 0], base: -1}
  - {name: post, type: box, size: [0.5, 0.5, 3.0], position: [3.0, 3.0, 1.5]}
vehicle:
  geometry: [{type: box, size: [1.0, 0.4, 0.3]}]
bounds: {lower: [-1, -1, 0], upper: [7, 7, 3]}
"""


@pytest.mark.parametrize(
    "name, tau", [("bugtrap", "exp"), ("parking", "exp"), ("parking", "cay"), ("urban", "cay"), ("hills", "exp")]
)
def test_first_collision_along_the_path_never_passes_a_segment_that_dips(name, tau, tmp_path):
    """With ``path``, first_collision certifies the whole segment g_k τ(s ζ): never None where 100 samples of the
    segment (scipy's expm, or the Cayley matrix (I − A/2)⁻¹(I + A/2), built here) come below the margin, and
    (not overly cautious) None for most segments that keep 5 cm more than it."""
    from scipy.linalg import expm

    if name == "hills":  # a small terrain: the heightmap's own query (the deepest-vertex rule) is used
        (tmp_path / "hills.yaml").write_text(HILLS)
        name = tmp_path / "hills.yaml"
    scene = load_scene(name)
    world = SceneWorld(scene)
    rng = np.random.default_rng(17)
    lower, upper = (scene.lower, scene.upper)
    margin = 0.2
    missed = passes = clear = certified = 0
    n = 3 if scene.planar else 4
    for _ in range(100):
        g, A, _ = _random_segment(rng, scene, lower, upper, 3.0)
        curve = (
            (lambda s: expm(s * A))
            if tau == "exp"
            else (lambda s: np.linalg.solve(np.eye(n) - s * A / 2, np.eye(n) + s * A / 2))
        )
        path = np.array([g @ curve(s) for s in np.linspace(0, 1, 101)])
        if world.first_collision(path[[0]], 0.0) is not None or world.first_collision(path[[-1]], margin) is not None:
            continue  # ends below the margin: the knot check answers alone
        lowest = min(world.clearance(c) for c in path)
        hit = world.first_collision(path[[0, -1]], margin, path=tau)
        if lowest < margin - 1e-9:
            assert hit is not None, (g, A, lowest)
        else:
            passes += 1
            if lowest > margin + 0.05:
                clear += 1
                certified += hit is None
        missed += lowest < margin - 1e-9 and world.first_collision(path[[0, -1]], margin) is None
    assert missed >= 1 and passes >= 10  # dips the knots alone let through
    assert certified >= 0.9 * clear


@pytest.mark.parametrize("name", ["beacons", "traffic", "urban", "parking"])
def test_min_clearance_that_looks_only_as_far_as_it_must_is_the_plain_minimum(name):
    """`min_clearance` bounds each query by the smallest clearance so far; it equals the minimum of the full
    `clearance` over the knots, clear ones and penetrating ones alike (moving obstacles at their times)."""
    scene = load_scene(name)
    world = SceneWorld(scene)
    rng = np.random.default_rng(23)
    n = 3 if scene.planar else 4
    for trial in range(6):
        G = []
        for _ in range(25):
            p = rng.uniform(scene.lower, scene.upper)
            g = np.eye(n)
            g[:2, :2] = [[np.cos(3 * p[0]), -np.sin(3 * p[0])], [np.sin(3 * p[0]), np.cos(3 * p[0])]]
            g[: n - 1, -1] = p[: n - 1] if scene.planar else p + [0, 0, 4.0 * trial]
            G.append(g)
        times = rng.uniform(0, 10, len(G))
        assert world.min_clearance(G, times) == min(world.clearance(g, t) for g, t in zip(G, times))


def test_first_collision_along_the_path_catches_a_corner_the_knots_miss():
    """Two poses either side of the bug trap's wall, each clear of it: the knots alone pass, the path does not."""
    scene = load_scene("bugtrap")
    world = SceneWorld(scene)
    wall = next(o for o in world.obstacles if o.shape.type == "box")
    centre, size = wall.shape.position, np.asarray(wall.shape.params["size"])
    thin = int(np.argmin(size[:2]))
    offset = np.zeros(3)
    offset[thin] = size[thin] / 2 + world.vehicle_radius + 0.5
    a, b = np.eye(3), np.eye(3)
    a[:2, 2], b[:2, 2] = (centre - offset)[:2], (centre + offset)[:2]
    assert world.first_collision([a, b], 0.1) is None
    assert world.first_collision([a, b], 0.1, path="exp") == 0
    with pytest.raises(ValueError, match="path"):
        world.first_collision([a, b], 0.1, path="geodesic")


def test_refining_a_plan_with_dmoc_lowers_its_cost_and_keeps_clearance(point_mass_library, bugtrap):
    from dgmc_drake.planning.path_optimization import refine_plan

    library, _ = point_mass_library
    scene, world = bugtrap
    planner = _bugtrap_planner(library, world, scene, seed=1)
    plan = planner.run(max_iterations=200)
    assert plan is not None
    refined = refine_plan(plan, world, N=40, margin=0.05)
    assert refined.success, refined.solution.status
    assert refined.cost < plan.cost and refined.plan_cost == plan.cost
    assert refined.min_clearance >= 0.05 - 1e-6
    trajectory = refined.solution.trajectory
    # and between the knots (between_knots=4 by default): the point mass flies straight from knot to knot
    p = trajectory.g[:, :2, 2]
    s = np.linspace(0, 1, 21)[:, None, None]
    between = (p[:-1][None] * (1 - s) + p[1:][None] * s).reshape(-1, 2)
    assert min(world.clearance(np.array([[1, 0, x], [0, 1, y], [0, 0, 1.0]])) for x, y in between) >= 0.05 - 1e-6
    # the ends are the plan's: at rest at the start and in the goal
    assert np.allclose(trajectory.g[0], plan.configurations[0]) and np.allclose(
        trajectory.g[-1], plan.configurations[-1], atol=1e-6
    )
    # re-simulated by the vehicle's integrator, the controls land on the plan's end at rest
    vehicle = library.model.vehicle
    from dgmc_drake.vehicles import PointMass

    twin = PointMass(dimension=2, h=trajectory.h)
    states = twin.simulate(plan.states[0], trajectory.controls)
    assert np.abs(states[-1] - plan.states[-1]).max() < 1e-6 and vehicle.h != trajectory.h


@pytest.mark.parametrize("model_class", [PointMassModel, CarModel, HelicopterModel])
def test_shipped_libraries_re_simulate_and_respect_the_bounds(model_class):
    from dgmc_drake.planning.libraries import standard_library

    model = model_class()
    library = standard_library(model, progress=False)
    assert library.settings["seeds"] == 3 and not library.failed
    mask = np.ones(len(next(iter(library.trims.values())).state), bool)
    mask[list(model.cyclic_indices)] = False
    _, control_bounds = model.bounds()
    for p in library.primitives:
        again = model.simulate(library.trims[p.start].state, p.controls)
        assert np.abs(again - p.states)[:, mask].max() < 1e-9, p.name
        assert np.abs(model.place(p.displacement, library.trims[p.end].state) - p.states[-1])[mask].max() < 1e-5, p.name
        if control_bounds is not None:
            lower, upper = (np.broadcast_to(b, p.controls.shape[1:]) for b in control_bounds)
            assert np.all(p.controls >= lower - 1e-6) and np.all(p.controls <= upper + 1e-6), p.name
        if model_class is HelicopterModel:
            # DMOC bounds the segment velocities ξ_k; the node velocities (momentum/𝕀, the states') stay
            # within the body-rate limit too (measured ≤ 0.64 rad/s against max_rate = 1).
            assert np.abs(p.states[:, 16:19]).max() <= model.max_rate, p.name


def test_intercept_planner_refuses_a_horizon_shorter_than_a_primitive(point_mass_library, bugtrap):
    from dgmc_drake.planning.tasks import InterceptPlanner, MovingGoal

    library, _ = point_mass_library
    scene, world = bugtrap
    goal = MovingGoal([0.0, 10.0], [[5.0, 5.0], [6.0, 5.0]], 0.5)
    with pytest.raises(ValueError, match="horizon"):
        InterceptPlanner(library, world, library.model.element((1.5, 1.5)), goal, horizon=0.01)
    with pytest.raises(ValueError, match="times"):
        MovingGoal([1.0, 0.0], [[0, 0], [1, 1]], 0.5)
    with pytest.raises(ValueError, match="radius"):
        MovingGoal([0.0], [[0, 0]], -1)


def test_visible_region_is_a_disk_in_the_open_and_shadowed_behind_a_box():
    from shapely.geometry import Point, box

    from dgmc_drake.planning.coverage import visible_region

    open_field = visible_region((0, 0), 2.0, [], arc_steps=256)
    assert open_field.area == pytest.approx(np.pi * 4, rel=1e-3)
    wall = box(1.0, -0.5, 1.2, 0.5)
    seen = visible_region((0, 0), 3.0, [wall], arc_steps=256)
    # a point behind the wall is hidden, one beside it is seen, the wall itself is not part of it
    assert not seen.contains(Point(2.0, 0.0)) and seen.contains(Point(2.0, 1.5)) and seen.intersection(wall).area < 1e-9
    # the shadow: the wedge from the origin through the wall's near corners, beyond it, within the radius
    t = np.linspace(np.arctan2(-0.5, 1.0), np.arctan2(0.5, 1.0), 2001)
    far = np.stack([3 * np.cos(t), 3 * np.sin(t)], 1)
    from shapely.geometry import Polygon

    shadow = Polygon([(1.0, 0.5), *far[::-1].tolist(), (1.0, -0.5)]).difference(wall)
    disk = Point(0, 0).buffer(3.0, 256)
    assert seen.area == pytest.approx(disk.area - shadow.area - wall.area, rel=2e-3)
    with pytest.raises(ValueError, match="sensor radius"):
        visible_region((0, 0), 0.0, [])


def test_search_filters_match_a_textbook_kalman_filter():
    """The planner's vectorised covariance recursion against a plain loop for one particle: predict with
    the constant-velocity model, update with the relative-position measurement when it is in view."""
    from dgmc_drake.planning.search import _cv_matrices

    dt, q, sigma = 0.5, 0.05, 0.3
    F, Q = _cv_matrices(dt, q)
    # an independent derivation of Q for white-noise acceleration (per axis [[dt⁴/4, dt³/2], [dt³/2, dt²]] q)
    axis = q * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
    assert np.allclose(Q[np.ix_([0, 2], [0, 2])], axis) and np.allclose(Q[np.ix_([1, 3], [1, 3])], axis)
    H, R = np.eye(2, 4), sigma**2 * np.eye(2)
    P = np.diag([9.0, 9.0, 0.25, 0.25])
    schedule = [False] * 5 + [True] * 4 + [False] * 6
    reference = P.copy()
    for seen in schedule:
        reference = F @ reference @ F.T + Q
        if seen:
            K = reference @ H.T @ np.linalg.inv(H @ reference @ H.T + R)
            reference = (np.eye(4) - K @ H) @ reference @ (np.eye(4) - K @ H).T + K @ R @ K.T  # Joseph form
    # the planner's recursion, as in TargetSearchPlanner._advance/_measure
    ours = P[None].copy()
    for seen in schedule:
        ours = F @ ours @ F.T + Q
        if seen:
            S = ours[:, :2, :2] + R
            K = ours[:, :, :2] @ np.linalg.inv(S)
            ours = ours - K @ ours[:, :2, :]
    assert np.allclose(ours[0], reference, rtol=1e-9, atol=1e-12)


def test_a_parallel_library_build_equals_the_serial_one():
    """The maneuver solves spread over two worker processes (the model pickled to them) give the very
    same library as one after another in this process."""
    model = PointMassModel()
    serial = build_library(model, seeds=2, coasting_levels=1, progress=False)
    parallel = build_library(model, seeds=2, coasting_levels=1, progress=False, workers=2)
    assert serial.key == parallel.key and serial.failed == parallel.failed == []
    assert [p.name for p in serial.primitives] == [p.name for p in parallel.primitives]
    for a, b in zip(serial.primitives, parallel.primitives):
        np.testing.assert_array_equal(a.controls, b.controls)
        np.testing.assert_array_equal(a.states, b.states)
        assert a.info == b.info
    with pytest.raises(ValueError, match="workers"):
        build_library(model, seeds=1, coasting_levels=1, progress=False, workers=0)


def test_the_planners_share_one_interface_with_a_typed_history(point_mass_library):
    """`Planner`, `CoveragePlanner` and `TargetSearchPlanner` are `AnytimePlanner`s: one `run` signature,
    keyword-only stops, typed improvements whose times and sizes never decrease."""
    import inspect

    from dgmc_drake.planning import AnytimePlanner, CoverageImprovement, Improvement, SearchImprovement
    from dgmc_drake.planning.coverage import CoveragePlanner, footprints
    from dgmc_drake.planning.search import TargetSearchPlanner, northward_particles

    library, _ = point_mass_library
    model = library.model
    scene = load_scene("coverage")
    world = SceneWorld(scene)
    start = model.element(scene.start.configuration[:2, 2])
    particles = northward_particles(
        footprints(scene), (17.0, 1.0), count=20, duration=40.0, bounds=(scene.lower, scene.upper), seed=0
    )
    bug = load_scene("bugtrap")
    planners = {
        Improvement: _bugtrap_planner(library, SceneWorld(bug), bug, seed=1),
        CoverageImprovement: CoveragePlanner(library, world, start, sensor_radius=3.0, horizon=20.0, margin=0.05),
        SearchImprovement: TargetSearchPlanner(
            library, world, [start], particles, sensor_radius=4.0, horizon=40.0, margin=0.05
        ),
    }
    signature = inspect.signature(AnytimePlanner.run)
    for kind, planner in planners.items():
        assert isinstance(planner, AnytimePlanner) and inspect.signature(type(planner).run) == signature
        with pytest.raises(TypeError):
            planner.run(1.0, 10)  # the stops other than the time budget are keyword-only
        seen = []
        iterations = 400 if kind is Improvement else 60  # the bug trap's first path takes a few hundred
        result = planner.run(max_iterations=iterations, callback=lambda p: seen.append(len(p.history)))
        assert type(result) is type(planner.result()) and planner.elapsed_s > 0
        assert planner.history and all(type(entry) is kind for entry in planner.history), kind.__name__
        times, sizes = [e.time_s for e in planner.history], [e.nodes for e in planner.history]
        assert times == sorted(times) and sizes == sorted(sizes) and times[-1] <= planner.elapsed_s
        assert seen == sorted(seen) and (not seen or seen[-1] == len(planner.history))
    for kind in (CoverageImprovement, SearchImprovement):  # their best_cost is minus an area or a probability
        with pytest.raises(ValueError, match="takes no cost_target"):
            planners[kind].run(max_iterations=1, cost_target=50.0)
    roadmap = planners[Improvement]
    assert roadmap.best_cost() == roadmap.history[-1].cost == roadmap.best.cost
    cover = planners[CoverageImprovement]
    assert cover.best_cost() == -cover.history[-1].area == -cover.best_area


def test_the_former_module_of_refine_plan_still_imports_and_warns():
    import importlib
    import sys

    sys.modules.pop("dgmc_drake.planning.refine", None)
    with pytest.warns(DeprecationWarning, match="path_optimization"):
        former = importlib.import_module("dgmc_drake.planning.refine")
    from dgmc_drake.planning import path_optimization

    assert former.refine_plan is path_optimization.refine_plan and former.plan_guess is path_optimization.plan_guess
