"""The scene programs end to end through the `dgmc` command; each result file re-checked here:
controls re-simulated by the vehicle's integrator, clearance recomputed by trimesh (not SceneGraph)."""

import numpy as np
import pytest
from clearance_check import clearance as trimesh_clearance
from scipy.linalg import expm

from dgmc_drake.cli import main
from dgmc_drake.geometry import load_scene
from dgmc_drake.lie import SE3
from dgmc_drake.mechanics import LieGroupIntegrator
from dgmc_drake.results import read_result
from dgmc_drake.vehicles import Helicopter


def run(tmp_path, *arguments):
    out = tmp_path / "result.json"
    code = main(["run", *arguments, "--out", str(out)])
    return code, read_result(out)


def test_helicopter_canyon(tmp_path, capsys):
    # at the knots only (the default's path guarantee is checked in tests/test_clearance_between_knots.py and
    # by tutorial 4's stored solve): its exact figures below
    code, record = run(tmp_path, "helicopter-canyon", "--between-knots", "0", "--html", str(tmp_path / "canyon.html"))
    assert code == 0 and record["success"], record["status"]
    log = capsys.readouterr().out
    assert "1440 pieces" in log and "min clearance" in log and "Meshcat: http" in log
    scene = load_scene("canyon")
    g = np.array(record["configurations"]).reshape(-1, 4, 4)
    assert np.allclose(g[0], scene.start.configuration) and np.abs(g[-1] - scene.goal.configuration).max() < 1e-6
    # free final time, inside its bounds, and not at them (an interior optimum)
    assert 4.0 < record["duration_s"] < 20.0
    # the controls, held per segment, fly the helicopter's own integrator to the goal hover
    h = record["time"][1]
    helicopter = Helicopter()
    integrator = LieGroupIntegrator(SE3, helicopter.integrator.inertia, h, "cay")
    controls = np.column_stack([record["controls"], record["control_parameters"]])
    state, nu = g[0], np.zeros(6)
    for c in controls:
        state, nu, _ = integrator.step(state, nu, lambda g_, xi_, c=c: helicopter.body_force(g_, xi_, c))
    assert np.abs(state - scene.goal.configuration).max() < 1e-5 and np.abs(nu).max() < 1e-5
    assert record["cost"] == pytest.approx(h / 2 * np.sum(np.array(record["controls"]) ** 2), rel=1e-9)
    # clearance: SceneGraph's figure at the knots is d_s (active), and trimesh agrees independently
    assert record["min_clearance"] == pytest.approx(0.5, abs=1e-6)
    independent = trimesh_clearance(scene, scene.vehicle_geometry, g, spacing=0.04)
    assert record["min_clearance"] - 1e-6 <= independent < record["min_clearance"] + 0.02
    # between the knots the knot-only path comes closer than d_s: what --between-knots (the default) prevents
    assert record["between_knots"] == 0 and record["min_clearance_path"] < 0.5 - 0.1
    assert record["scene"] == "canyon" and record["scene_pieces"] == {"terrain": 1440}
    assert record["evaluation_ms"]["clearance_ms"] > 0 and record["evaluation_ms"]["rest_ms"] > 0
    html = (tmp_path / "canyon.html").read_text()
    assert "<html" in html.lower() and len(html) > 100_000


def test_helicopter_canyon_rejects_bad_options(tmp_path, capsys):
    assert main(["run", "helicopter-canyon", "--max-rate", "0"]) == 2
    assert "--max-rate" in capsys.readouterr().err
    assert main(["run", "helicopter-canyon", "--scene", "tunnel"]) == 2
    assert "planar" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("obstacles: [{type: box}]\n")
    assert main(["run", "helicopter-canyon", "--scene", str(bad)]) == 2
    assert "bad.yaml: obstacles[0]" in capsys.readouterr().err


def _car_replay(record):
    """The car's states from stepping its own update with the file's controls from the file's start."""
    from dgmc_drake.vehicles import Car

    car = Car(h=record["time"][1], **{k: v for k, v in record["parameters"].items() if k not in ("h",)})
    start = car.initial_state(np.array(record["configurations"][0]).reshape(3, 3))
    return car.simulate(start, np.array(record["controls"]))


@pytest.mark.parametrize("program, scene_name, N", [("car-tunnel", "tunnel", 40), ("car-traffic", "traffic", 48)])
def test_car_programs(tmp_path, program, scene_name, N):
    code, record = run(tmp_path, program)
    assert code == 0 and record["success"], record["status"]
    scene = load_scene(scene_name)
    states = _car_replay(record)
    assert np.abs(states[:, :9] - np.array(record["configurations"])).max() < 1e-9
    assert np.abs(states[-1, :9].reshape(3, 3) - scene.goal.configuration).max() < 1e-6 and abs(states[-1, 14]) < 1e-6
    # the straight line is blocked; the path bends round the obstacles and keeps d_s = 0.1 m from all of them
    # (the moving cars where they are at each time) along its whole path, by trimesh: the car's exponential arcs
    # g_k exp(s hξ_k), hξ_k = ((ρ/l)σ_{k+½}Δψ_k, ρΔψ_k, 0) from its rolling and steering (3.39), by scipy's expm
    g = states[:, :9].reshape(-1, 3, 3)
    assert np.abs(g[:, 1, 2] - scene.start.configuration[1, 2]).max() > 0.2
    assert record["between_knots"] == 4 and record["min_clearance"] >= 0.1 - 1e-6
    independent = trimesh_clearance(scene, scene.vehicle_geometry, g, spacing=0.05, times=record["time"])
    assert record["min_clearance"] - 1e-6 <= independent < record["min_clearance"] + 5e-3
    rho, l = record["parameters"]["wheel_radius"], record["parameters"]["axle_distance"]
    turn = np.diff(states[:, 12]) * rho / l * (states[:-1, 13] + states[1:, 13]) / 2
    arcs = np.zeros((len(turn), 3, 3))
    arcs[:, 1, 0], arcs[:, 0, 1], arcs[:, 0, 2] = turn, -turn, rho * np.diff(states[:, 12])
    assert np.abs(np.array([g[k] @ expm(arcs[k]) for k in range(len(arcs))]) - g[1:]).max() < 1e-9  # arcs end at knots
    s = (2 * np.arange(4) + 1) / 8  # half-way between the constraint's samples s = j/4, where a path dips most
    path = np.array([g[k] @ expm(f * arcs[k]) for k in range(len(arcs)) for f in s])
    times = np.array([(k + f) * record["time"][1] for k in range(len(arcs)) for f in s])
    along = trimesh_clearance(scene, scene.vehicle_geometry, path, spacing=0.05, times=times)
    assert along >= 0.1 - 1e-3 and record["min_clearance_path"] >= 0.1 - 1e-6
    assert len(record["time"]) == N + 1


def test_boat_wind_through_buoys(tmp_path):
    code, record = run(tmp_path, "boat-wind", "--scene", "buoys", "--solver", "ipopt")
    assert code == 0 and record["success"], record["status"]
    scene = load_scene("buoys")
    g = np.array(record["configurations"]).reshape(-1, 3, 3)
    assert record["resimulation_error"] < 1e-6 and record["scene"] == "buoys"
    # the buoys are spheres centred on the water line: the hull's clearance is the exact distance from its
    # rectangle to each buoy's disk in the plane, at the knots and along the whole path (--between-knots 4, the
    # default): the boat's Cayley segments g_k cay(s A_k), A_k = 2(Δ − I)(Δ + I)⁻¹ from Δ = g_k⁻¹ g_{k+1}, 16 points
    # each
    half = np.asarray(scene.vehicle_geometry[0].params["size"][:2]) / 2

    def exact(poses):
        return min(
            np.linalg.norm(np.maximum(np.abs(c[:2, :2].T @ (np.asarray(b.shape.position[:2]) - c[:2, 2])) - half, 0))
            - b.shape.params["radius"]
            for c in poses
            for b in scene.colliding
        )

    assert record["min_clearance"] >= 0.3 - 1e-6 and abs(exact(g) - record["min_clearance"]) < 1e-9
    assert record["between_knots"] == 4
    eye = np.eye(3)
    path = []
    for a, b in zip(g[:-1], g[1:]):
        relative = np.linalg.solve(a, b)
        A = 2 * (relative - eye) @ np.linalg.inv(relative + eye)
        path += [a @ np.linalg.solve(eye - s * A / 2, eye + s * A / 2) for s in np.linspace(0, 1, 17)]
    assert exact(path) >= 0.3 - 1e-6 and record["min_clearance_path"] >= 0.3 - 1e-6
    assert main(["run", "boat-wind", "--scene", "buoys", "--scenario", "station"]) == 2
