"""The planning programs end to end through the `dgmc` command; each result file re-checked here:
the stored states re-simulated segment by segment with the vehicle's integrator (controls per step),
clearance recomputed by trimesh (not SceneGraph), the end at rest in the goal region."""

import numpy as np
import pytest
import trimesh
from clearance_check import clearance as trimesh_clearance
from clearance_check import obstacle_mesh
from scipy.linalg import expm, logm

from dgmc_drake.cli import main
from dgmc_drake.geometry import load_scene
from dgmc_drake.planning import CarModel, HelicopterModel, PointMassModel
from dgmc_drake.results import read_result


def run(tmp_path, *arguments):
    out = tmp_path / "result.json"
    code = main(["run", *arguments, "--out", str(out)])
    return code, read_result(out)


def _states(record, model):
    n = model.vehicle.group.n
    g = np.array(record["configurations"]).reshape(len(record["configurations"]), -1)
    parts = [g, np.array(record["velocities"])]
    if "shape" in record:
        parts.append(np.array(record["shape"]))
    return np.hstack(parts), n


def _recheck(record, model, scene, margin, spacing=0.05, objective="library"):
    states, n = _states(record, model)
    controls = np.array(record["controls"])
    assert len(controls) == len(states) - 1 == record["N"]
    # step by step with the vehicle's own integrator from each stored state (the junctions between
    # primitives match to the library's compatibility tolerance)
    mask = np.ones(states.shape[1], bool)
    mask[list(model.cyclic_indices)] = False
    worst = max(
        float(np.abs(model.vehicle.step(x, u) - y)[mask].max()) for x, u, y in zip(states[:-1], controls, states[1:])
    )
    assert worst < 1e-5
    g = states[:, : n * n].reshape(-1, n, n)
    shapes = scene.vehicle_geometry
    if len(shapes) == 1 and shapes[0].type == "sphere" and not np.any(shapes[0].position):
        # a ball: its clearance is the centre's distance to each obstacle (trimesh) less the radius, at every knot
        centres = (
            np.column_stack([g[:, 0, -1], g[:, 1, -1], np.full(len(g), scene.plane_height)])
            if scene.planar
            else g[:, :3, 3]
        )
        for obstacle in scene.colliding:
            mesh = obstacle_mesh(obstacle)
            _, distance, _ = trimesh.proximity.closest_point(mesh, centres)
            assert not mesh.contains(centres).any(), obstacle.name
            assert distance.min() - shapes[0].params["radius"] >= margin - 1e-6, obstacle.name
        # between the knots the point mass flies straight: 10 points per step
        s = np.linspace(0, 1, 11)[:, None, None]
        along = (centres[:-1][None] * (1 - s) + centres[1:][None] * s).reshape(-1, 3)
        for obstacle in scene.colliding:
            _, distance, _ = trimesh.proximity.closest_point(obstacle_mesh(obstacle), along)
            assert distance.min() - shapes[0].params["radius"] >= margin - 1e-6, obstacle.name
    else:
        # every knot by SceneGraph in the program; here ~60 of them (and the last) by trimesh, and half-way along
        # the 30 steps nearest the obstacles: g_k τ(ζ_k/2) with ζ_k = τ⁻¹(g_k⁻¹ g_{k+1}) by scipy's logm (exp) or
        # the Cayley inverse 2(Δ − I)(Δ + I)⁻¹ (cay)
        sample = np.concatenate([g[:: max(1, len(g) // 60)], g[-1:]])
        assert trimesh_clearance(scene, shapes, sample, spacing=spacing) >= margin - 2e-3
        from dgmc_drake.geometry import SceneWorld

        world = SceneWorld(scene)
        nearest = np.argsort([world.clearance(c) for c in g[:-1]])[:30]
        eye = np.eye(n)
        halfway = []
        for k in nearest:
            relative = np.linalg.solve(g[k], g[k + 1])
            if model.vehicle.map == "exp":
                halfway.append(g[k] @ expm(logm(relative).real / 2))
            else:
                A = 2 * (relative - eye) @ np.linalg.inv(relative + eye)
                halfway.append(g[k] @ np.linalg.solve(eye - A / 4, eye + A / 4))
        assert trimesh_clearance(scene, shapes, np.array(halfway), spacing=spacing) >= margin - 2e-3
    assert record.get("path_certified", True) and record["min_clearance_path"] >= margin - 1e-9
    # the cost is the effort of the controls (plus the time weight), or the duration
    u = controls[:, model.input_indices]
    if objective != "skip":
        expected = model.h * len(u) if objective == "time" else model.h * (np.sum(u**2) + model.time_weight * len(u))
        assert record["cost"] == pytest.approx(expected, rel=1e-9)
    return g, states


def test_bugtrap_point_mass(tmp_path, capsys):
    code, record = run(
        tmp_path, "bugtrap", "--max-iterations", "300", "--seed", "1", "--html", str(tmp_path / "bug.html")
    )
    assert code == 0 and record["success"], record["status"]
    scene = load_scene("bugtrap")
    g, states = _recheck(record, PointMassModel(), scene, 0.05)
    assert (
        np.linalg.norm(g[-1][:2, 2] - scene.goal.configuration[:2, 2]) <= 0.6 + 1e-9
        and np.abs(states[-1, 9:]).max() < 1e-9
    )
    assert np.allclose(g[0][:2, 2], scene.start.configuration[:2, 2])
    costs = [h["cost"] for h in record["history"]]
    assert costs == sorted(costs, reverse=True) and record["cost"] == pytest.approx(costs[-1])
    assert record["solver"] == "roadmap-hybrid" and record["nodes"] > 10
    log = capsys.readouterr().out
    assert "first path after" in log
    assert len((tmp_path / "bug.html").read_text()) > 50_000


def test_bugtrap_car(tmp_path):
    code, record = run(
        tmp_path, "bugtrap", "--vehicle", "car", "--max-iterations", "20000", "--cost-target", "1e9", "--seed", "0"
    )
    assert code == 0 and record["success"], record["status"]
    scene = load_scene("bugtrap")
    g, states = _recheck(record, CarModel(), scene, 0.05)
    assert np.linalg.norm(g[-1][:2, 2] - scene.goal.configuration[:2, 2]) <= 0.6 + 1e-9 and abs(states[-1, 14]) < 1e-9


def test_car_parking(tmp_path):
    code, record = run(tmp_path, "car-parking", "--max-iterations", "20000", "--cost-target", "1e9", "--seed", "0")
    assert code == 0 and record["success"], record["status"]
    scene = load_scene("parking")
    g, states = _recheck(record, CarModel(), scene, 0.05, spacing=0.05)
    goal = scene.goal.configuration
    assert np.linalg.norm(g[-1][:2, 2] - goal[:2, 2]) <= 0.3 + 1e-9
    heading_error = np.angle(np.exp(1j * (np.arctan2(g[-1][1, 0], g[-1][0, 0]) - np.pi / 2)))
    assert abs(heading_error) <= 0.3 + 1e-9
    assert abs(states[-1, 14]) < 1e-9  # the wheels at rest


def test_helicopter_urban(tmp_path):
    code, record = run(tmp_path, "helicopter-urban", "--max-iterations", "20000", "--cost-target", "1e9", "--seed", "0")
    assert code == 0 and record["success"], record["status"]
    scene = load_scene("urban")
    g, states = _recheck(record, HelicopterModel(), scene, 0.3, spacing=0.1)
    end = g[-1][:3, 3]
    assert np.hypot(*(end[:2] - [49, 49])) <= 3.0 + 1e-9 and 1.0 <= end[2] <= 7.0
    assert np.abs(states[-1, 16:]).max() < 1e-6  # hovering


def test_planning_program_without_a_path_writes_a_failed_result(tmp_path):
    code, record = run(tmp_path, "bugtrap", "--max-iterations", "1")
    assert code == 1 and record["success"] is False and record["cost"] is None
    assert "no path" in record["status"]


def test_moving_goal_is_intercepted(tmp_path):
    code, record = run(tmp_path, "moving-goal", "--max-iterations", "300", "--seed", "0")
    assert code == 0 and record["success"], record["status"]
    scene = load_scene("moving-goal")
    g, states = _recheck(record, PointMassModel(), scene, 0.05, objective="time")
    # the goal's position at t_f straight from the scene's waypoints
    target = scene.obstacle("target")
    t_f = record["time"][-1]
    y = [np.interp(t_f, target.times, target.positions[:, i]) for i in range(2)]
    assert np.linalg.norm(g[-1][:2, 2] - y) <= 0.5 + 1e-9
    assert record["cost"] == pytest.approx(t_f) and t_f <= target.times[-1]
    costs = [h["cost"] for h in record["history"]]
    assert costs == sorted(costs, reverse=True)


def _raster_coverage(scene, sensors, radius, spacing=0.2):
    """The area of grid cells whose centre some sensor sees: within the radius, and the segment from
    the sensor not crossing an obstacle's interior (shapely predicates, not the planner's rays)."""
    from shapely.geometry import LineString, Point
    from shapely.prepared import prep

    from dgmc_drake.planning.coverage import footprints

    obstacles = [prep(p) for p in footprints(scene)]
    interiors = [p.buffer(-1e-6) for p in footprints(scene)]
    xs = np.arange(scene.lower[0] + spacing / 2, scene.upper[0], spacing)
    ys = np.arange(scene.lower[1] + spacing / 2, scene.upper[1], spacing)
    X, Y = np.meshgrid(xs, ys)
    cells = np.column_stack([X.ravel(), Y.ravel()])
    seen = np.zeros(len(cells), bool)
    for s in sensors:
        near = np.nonzero(~seen & (np.linalg.norm(cells - s, axis=1) <= radius))[0]
        for k in near:
            q = cells[k]
            if any(o.contains(Point(*q)) for o in obstacles):
                continue
            line = LineString([tuple(s), tuple(q)])
            if not any(line.intersects(i) for i in interiors):
                seen[k] = True
    return float(seen.sum() * spacing**2)


def test_coverage_area_is_rechecked_on_a_raster(tmp_path):
    code, record = run(tmp_path, "coverage", "--max-iterations", "60", "--seed", "0", "--horizon", "40")
    assert code == 0 and record["success"], record["status"]
    scene = load_scene("coverage")
    _recheck(record, PointMassModel(), scene, 0.05, objective="skip")
    sensors = np.array(record["sensor_positions"])
    raster = _raster_coverage(scene, sensors, 3.0)
    # the planner's polygons replace the sensor circle's arcs by chords (48 sides: ≤ 0.3 % of a disk) and
    # the raster has its own cell error
    assert abs(raster - record["covered_area"]) <= 0.03 * raster, (raster, record["covered_area"])
    assert record["duration_s"] <= 40 + 1e-9 and record["cost"] == pytest.approx(-record["covered_area"])
    areas = [h["area"] for h in record["history"]]
    assert areas == sorted(areas)
    # along the path: from the start's view alone (on the raster: the first sensor position) up to the
    # covered area, never shrinking
    along = record["area_along_path"]
    assert along["time_s"][0] == 0.0 and along["time_s"][-1] == pytest.approx(record["duration_s"])
    assert np.all(np.diff(along["area"]) >= -1e-9) and along["area"][-1] == pytest.approx(
        record["covered_area"], rel=1e-9
    )
    assert along["area"][0] == pytest.approx(_raster_coverage(scene, sensors[:1], 3.0), rel=0.03)


def test_target_search_detection_is_rechecked_from_the_file(tmp_path):
    code, record = run(tmp_path, "target-search", "--max-iterations", "150", "--seed", "0")
    assert code == 0 and record["success"], record["status"]
    scene = load_scene("coverage")
    model = PointMassModel()
    times, particles = np.array(record["particles"]["times"]), np.array(record["particles"]["positions"])
    t_end = record["detection_time_s"]
    # positions of every vehicle at the measurement times 0, 0.5, ... ≤ t_end, from its own knots
    grid = np.arange(0.0, t_end + 1e-9, 0.5)
    seen = np.zeros(len(particles), bool)
    for v in record["vehicles"]:
        g = np.array(v["configurations"])
        t = np.array(v["time"])
        assert t[-1] >= t_end - 1e-9
        xy = np.column_stack([np.interp(grid, t, g[:, 0, 2]), np.interp(grid, t, g[:, 1, 2])])
        for j, p in enumerate(particles):
            target = np.column_stack([np.interp(grid, times, p[:, 0]), np.interp(grid, times, p[:, 1])])
            seen[j] |= np.any(np.linalg.norm(target - xy, axis=1) <= 4.0)
        # each vehicle's path: the integrator, and clear of the obstacles
        states = np.hstack([g.reshape(len(g), -1), np.array(v["velocities"])])
        for x, u, y in zip(states[:-1], np.array(v["controls"]), states[1:]):
            assert np.abs(model.vehicle.step(x, u) - y).max() < 1e-6
        for obstacle in scene.colliding:
            mesh = obstacle_mesh(obstacle)
            centres = np.column_stack([g[:, 0, 2], g[:, 1, 2], np.full(len(g), scene.plane_height)])
            assert trimesh.proximity.closest_point(mesh, centres)[1].min() - 0.3 >= 0.05 - 1e-6
    assert np.array_equal(seen, np.array(record["detected"]))
    assert record["detection_probability"] == pytest.approx(seen.mean())


@pytest.mark.parametrize(
    "name, key", [("moving-goal", "median_t_f"), ("coverage", "median_area"), ("target-search", "median_probability")]
)
def test_task_benches_run_quickly(tmp_path, name, key):
    import json

    from png_check import assert_plot_png

    out = tmp_path / "bench.json"
    assert main(["bench", name, "--quick", "--out", str(out), "--plots", str(tmp_path / "plots")]) == 0
    data = json.loads(out.read_text())
    assert [row["budget_s"] for row in data["table"]] == [0.5, 1.0] and len(data["runs"]) == 3
    assert all(key in row for row in data["table"])
    png = tmp_path / "plots" / f"{name.replace('-', '_')}_bench.png"
    assert data["plots"] == [str(png)]
    assert_plot_png(png)


@pytest.mark.parametrize(
    "command, program, arguments, message",
    [
        ("run", "bugtrap", ["--time-budget", "0"], "--time-budget"),
        ("run", "bugtrap", ["--margin", "-1"], "--margin"),
        ("run", "bugtrap", ["--max-nodes", "0"], "--max-nodes"),
        ("run", "bugtrap", ["--scene", "canyon"], "planar"),
        ("run", "moving-goal", ["--radius", "0"], "--radius"),
        ("run", "moving-goal", ["--target", "nothing"], "nothing"),
        ("run", "moving-goal", ["--target", "block_s"], "waypoints"),
        ("run", "coverage", ["--sensor-radius", "0"], "--sensor-radius"),
        ("run", "coverage", ["--horizon", "-5"], "--horizon"),
        ("run", "coverage", ["--horizon", "0.05"], "shorter than the shortest primitive"),
        ("run", "target-search", ["--particles", "0"], "empty particle set"),
        ("run", "target-search", ["--sensor-radius", "0"], "--sensor-radius"),
        ("run", "target-search", ["--horizon", "0.05"], "shorter than the shortest primitive"),
        ("run", "target-search", ["--vehicles", "0"], "--vehicles"),
        ("bench", "coverage", ["--budgets", "1,x"], "--budgets"),
        ("bench", "moving-goal", ["--seeds", "0"], "--seeds"),
    ],
)
def test_planning_programs_reject_bad_input(command, program, arguments, message, capsys):
    assert main([command, program, *arguments]) == 2
    assert message in capsys.readouterr().err
