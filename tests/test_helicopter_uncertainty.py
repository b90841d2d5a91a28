"""The helicopter with uncertain dynamics (thesis Sec. 4.6, Fig. 4.11–4.12): the covariance propagation
against sampled disturbance trajectories, the filter against hand computations, the risk map against a
flat terrain, the beacons in the scene format, and the program end to end with its re-checks."""

from pathlib import Path

import numpy as np
import pytest
from clearance_check import clearance as trimesh_clearance
from scipy.stats import norm

from dgmc_drake.cli import main
from dgmc_drake.geometry import Beacon, SceneError, load_scene
from dgmc_drake.planning import uncertainty as U
from dgmc_drake.results import read_result


def _line(K=150, length=45.0, height=4.0):
    positions = np.column_stack([np.linspace(0.0, length, K), np.zeros(K), np.full(K, height)])
    g = np.tile(np.eye(4), (K, 1, 1))
    g[:, :3, 3] = positions
    return positions, g


DEEP = {"heights": np.full((2, 2), -100.0), "resolution": 200.0, "origin": np.array([-50.0, -100.0]), "base": -200.0}
"""A terrain far below everything: the Monte Carlo only samples, nothing collides."""


@pytest.mark.parametrize(
    "beacons",
    [
        [],  # no measurement after the start: the errors grow like an integrated random walk
        [Beacon(np.array([0.0, 3.0, 1.0]), 12.0, 0.05, 0.02)],  # heard near the start, left behind with a small spread
        [Beacon(np.array([20.0, 5.0, 1.0]), 1e6, 0.1, 0.02)],  # heard everywhere, noise growing with distance
    ],
)
def test_covariance_matches_sampled_disturbance_trajectories(beacons):
    model = U.UncertaintyModel(h=0.1, force_sigma=(0.7, 0.5, 0.3))
    positions, g = _line()
    predicted = U.position_covariance(U.propagate(model, beacons, positions))
    runs = 4000
    mc = U.monte_carlo(model, beacons, g, DEEP, np.zeros((1, 3)), runs, seed=3, keep_errors=True)
    assert mc.collisions == 0
    sampled = np.einsum("mki,mkj->kij", mc.errors, mc.errors) / runs
    tolerance = 4 * np.sqrt(2 / runs)  # the relative standard error of a sample variance is √(2/n)
    for k in (0, 40, 80, 149):
        ratio = np.diag(sampled[k]) / np.diag(predicted[k])
        assert np.all(np.abs(ratio - 1) < tolerance), (k, ratio)
        scale = np.sqrt(np.outer(np.diag(predicted[k]), np.diag(predicted[k])))
        assert np.all(np.abs(sampled[k] - predicted[k]) / scale < tolerance + 4 / np.sqrt(runs))


def test_one_step_without_beacons_by_hand():
    """e⁺ = A e + B w from e = ε (the estimate starts on the nominal): var p⁺ = σ_p² + h²σ_v² + (h²/2)²σ_w²."""
    h, sw, sp, sv = 0.1, 0.8, 0.2, 0.1
    model = U.UncertaintyModel(h=h, force_sigma=sw, initial_sigma=(sp, sv))
    sigma = U.propagate(model, [], np.zeros((2, 3)))
    assert sigma[0][0, 0] == pytest.approx(sp**2)
    assert sigma[1][0, 0] == pytest.approx(sp**2 + h**2 * sv**2 + (h**2 / 2) ** 2 * sw**2, rel=1e-12)
    assert sigma[1][3, 3] == pytest.approx(sv**2 + h**2 * sw**2, rel=1e-12)
    # the estimation error has the same variance (the filter only predicts) and is fully correlated
    assert sigma[1][6, 6] == pytest.approx(sigma[1][0, 0], rel=1e-12) and sigma[1][0, 6] == pytest.approx(
        sigma[1][0, 0], rel=1e-12
    )


def test_kalman_update_by_hand():
    """Per axis with H = [1 0]: K = (P_pp, P_pv)/(P_pp + r); P_pp⁺ = P_pp r/(P_pp + r), P_pv⁺ = P_pv r/(P_pp + r),
    P_vv⁺ = P_vv − P_pv²/(P_pp + r)."""
    pp, pv, vv, r = 4.0, 0.6, 1.0, 0.25
    P = np.kron(np.array([[pp, pv], [pv, vv]]), np.eye(3))
    updated, K = U.kalman_update(P, r)
    s = pp + r
    assert K[0, 0] == pytest.approx(pp / s) and K[3, 0] == pytest.approx(pv / s) and K[1, 0] == 0.0
    assert updated[0, 0] == pytest.approx(pp * r / s)
    assert updated[0, 3] == pytest.approx(pv * r / s)
    assert updated[3, 3] == pytest.approx(vv - pv**2 / s)
    same, K0 = U.kalman_update(P, np.inf)
    assert np.array_equal(same, P) and not K0.any()


def test_beacons_combine_by_information_and_range():
    near = Beacon(np.array([0.0, 0.0, 0.0]), 10.0, 0.1, 0.05)
    far = Beacon(np.array([6.0, 0.0, 0.0]), 5.0, 0.2, 0.0)
    points = np.array([[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0], [30.0, 0.0, 0.0]])
    variance = U.measurement_variance([near, far], points)
    s_near = 0.1 + 0.05 * 3.0
    assert variance[0] == pytest.approx(1 / (1 / s_near**2 + 1 / 0.2**2))  # both heard
    assert variance[1] == pytest.approx(s_near**2)  # the far one is out of range
    assert variance[2] == np.inf


def test_risk_on_flat_ground_by_hand(tmp_path):
    scene_file = tmp_path / "flat.yaml"
    scene_file.write_text("""
bounds: {lower: [0, 0, 0], upper: [20, 20, 10]}
obstacles:
  - {name: ground, type: heightmap, heights: [[1, 1, 1], [1, 1, 1], [1, 1, 1]], resolution: 10.0}
vehicle: {geometry: [{type: sphere, radius: 0.5}]}
""")
    scene = load_scene(scene_file)
    risk = U.RiskMap(scene, vehicle_radius=0.5)
    d, n = risk.query(np.array([[10.0, 10.0, 3.0], [5.0, 12.0, 6.0]]))
    assert d == pytest.approx([3.0 - 1.0 - 0.5, 6.0 - 1.0 - 0.5], abs=0.15)  # within the grid's quarter metre
    assert n == pytest.approx(np.array([[0, 0, 1.0], [0, 0, 1.0]]), abs=1e-6)
    covariance = np.array([np.diag([4.0, 4.0, 0.36]), np.diag([1.0, 1.0, 1.0])])
    assert risk.knot_risk(np.array([[10.0, 10.0, 3.0], [5.0, 12.0, 6.0]]), covariance) == pytest.approx(
        [norm.sf(d[0] / 0.6), norm.sf(d[1] / 1.0)], rel=1e-6
    )


def test_monte_carlo_counts_terrain_contacts():
    """A path 0.3 m (vehicle point) above a flat floor, a vertical force of 2 m/s² standard deviation, no
    beacons and a start measured perfectly: the spread grows to metres over the 60 steps, and between
    three and nine in ten runs touch the floor at some knot; 20 m up none do."""
    model = U.UncertaintyModel(h=0.1, force_sigma=(0.0, 0.0, 2.0), initial_sigma=(0.0, 0.0))
    positions, g = _line(K=60, length=10.0, height=0.3)
    flat = {"heights": np.zeros((2, 2)), "resolution": 100.0, "origin": np.array([-50.0, -50.0]), "base": -1.0}
    low = U.monte_carlo(model, [], g, flat, np.zeros((1, 3)), 400, seed=1)
    assert 0.3 < low.probability < 0.9 and low.interval[0] <= low.probability <= low.interval[1]
    g[:, 2, 3] = 20.0
    assert U.monte_carlo(model, [], g, flat, np.zeros((1, 3)), 400, seed=1).collisions == 0


def test_wilson_interval_by_hand():
    low, high = U.wilson_interval(10, 100)
    assert (low, high) == pytest.approx((0.0552, 0.1744), abs=5e-4)
    assert U.wilson_interval(0, 50)[0] == 0.0


def test_scene_beacons_are_validated(tmp_path):
    from dgmc_drake.geometry.terrain import beacon_heights

    scene = load_scene("beacons")
    assert len(scene.beacons) == 5 and all(b.range > 0 for b in scene.beacons)
    assert np.array_equal(scene.obstacle("terrain").shape.params["heights"], beacon_heights())
    base = "obstacles: []\nbeacons:\n"
    for entry, message in [
        ("  - {position: [0, 0, 0], range: 5, noise: -0.1}", "beacons[0].noise"),
        ("  - {position: [0, 0], range: 5, noise: 0.1}", "beacons[0].position"),
        ("  - {position: [0, 0, 0], range: 0, noise: 0.1}", "beacons[0].range"),
        ("  - {position: [0, 0, 0], range: 5, noise: 0, noise_slope: 0}", "both be 0"),
        ("  - {position: [0, 0, 0], range: 5, noise: 0.1, colour: 1}", "unknown key"),
    ]:
        path = tmp_path / "bad.yaml"
        path.write_text(base + entry + "\n")
        with pytest.raises(SceneError, match=message.replace("[", r"\[").replace("]", r"\]")):
            load_scene(path)


def test_program_finds_both_paths_and_rechecks_them(tmp_path):
    """A short run (100 iterations per planner): both paths re-checked from the file; the view holds the
    beacons, both paths and their covariance tubes."""
    import base64
    import re

    out, html = tmp_path / "uncertainty.json", tmp_path / "uncertainty.html"
    code = main(
        [
            "run",
            "helicopter-uncertainty",
            "--max-iterations",
            "100",
            "--mc-runs",
            "200",
            "--seed",
            "0",
            "--out",
            str(out),
            "--html",
            str(html),
        ]
    )
    record = read_result(out)
    assert code == 0 and record["success"], record["status"]
    page = html.read_text()
    commands = b"".join(base64.b64decode(chunk) for chunk in re.findall(r"octet-binary;base64,([A-Za-z0-9+/=]+)", page))
    for name in (
        b"/beacons/4/beacon",
        b"/paths/shortest/covariance",
        b"/paths/risk_aware/covariance",
        b"/paths/risk_aware/path",
    ):
        assert name in commands
    scene = load_scene("beacons")
    goal = scene.goal.configuration[:3, 3]
    for label in ("shortest", "risk_aware"):
        path = record["paths"][label]
        g = np.array(path["configurations"])
        positions = g[:, :3, 3]
        # the end hovers in the goal cylinder (radius 3 m, 1–7 m up), from the file's numbers
        assert np.linalg.norm(positions[-1, :2] - goal[:2]) <= 3.0 + 1e-9 and 1.0 <= positions[-1, 2] <= 7.0
        assert np.abs(np.array(path["velocities"])[-1]).max() < 1e-6
        # the length from the positions, and clearance by trimesh (not SceneGraph) at every eighth knot
        assert path["length_m"] == pytest.approx(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())
        assert trimesh_clearance(scene, scene.vehicle_geometry, g[::8], spacing=0.1) >= 0.3 - 0.02
        assert path["resimulation_error"] < 1e-6 and path["mc_runs"] == 200
        assert path["mc_interval"][0] <= path["mc_probability"] <= path["mc_interval"][1]
        # both Monte Carlos: the helicopter's and the translational model's beside it, same runs
        low, high = path["mc_interval_translational"]
        assert low <= path["mc_probability_translational"] <= high
        assert path["mc_probability_translational"] == path["mc_collisions_translational"] / 200
        assert path["predicted_max_knot"] <= path["predicted_union_bound"]
    short, safe = record["paths"]["shortest"], record["paths"]["risk_aware"]
    assert safe["predicted_union_bound"] <= short["predicted_union_bound"]
    assert record["length_ratio"] == pytest.approx(safe["length_m"] / short["length_m"])


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--mc-runs", "0"], "--mc-runs"),
        (["--force-sigma", "0.5", "-0.1", "0.2"], "--force-sigma"),
        (["--risk-weight", "-1"], "--risk-weight"),
        (["--kp", "0"], "--kp"),
        (["--scene", "canyon"], "no beacons"),
    ],
)
def test_bad_input_gets_a_clear_error(arguments, message, capsys):
    assert main(["run", "helicopter-uncertainty", *arguments]) == 2
    assert message in capsys.readouterr().err


def test_a_scene_with_obstacles_the_risk_leaves_out_is_refused(tmp_path, capsys):
    import shutil

    from dgmc_drake.scenes import __file__ as scenes_init

    folder = Path(scenes_init).parent
    shutil.copy(folder / "beacon_heights.csv", tmp_path)
    text = (
        (folder / "beacons.yaml")
        .read_text()
        .replace(
            "obstacles:\n", "obstacles:\n  - {name: mast, type: box, size: [1, 1, 8], position: [20, -10, 4]}\n", 1
        )
    )
    (tmp_path / "mast.yaml").write_text(text)
    assert main(["run", "helicopter-uncertainty", "--scene", str(tmp_path / "mast.yaml")]) == 2
    assert "obstacles ['mast'] would be left out" in capsys.readouterr().err


def test_risk_planner_costs_equal_the_whole_path_propagation():
    """The covariance carried node to node along the tree gives the same cost as propagating it along
    the finished path in one go: length + w × the union bound."""
    from dgmc_drake.geometry import SceneWorld
    from dgmc_drake.planning import HelicopterModel
    from dgmc_drake.planning.libraries import standard_library
    from dgmc_drake.planning.roadmap import GoalRegion

    scene = load_scene("beacons")
    world = SceneWorld(scene)
    model = HelicopterModel()
    library = standard_library(model)
    um = U.UncertaintyModel(h=model.h)
    risk_map = U.RiskMap(scene, U.vehicle_radius(scene.vehicle_geometry))
    goal = GoalRegion(scene.goal.configuration[:3, 3], 3.0, ("hover",), height=(1.0, 7.0))
    planner = U.RiskPlanner(
        library,
        world,
        model.element(scene.start.configuration[:3, 3]),
        goal,
        uncertainty=um,
        beacons=scene.beacons,
        risk_map=risk_map,
        risk_weight=50.0,
        seed=1,
        margin=0.3,
        connect_radius=25.0,
    )
    planner.run(max_iterations=60)
    assert planner.best is not None
    g = planner.best.configurations
    length = np.linalg.norm(np.diff(g[:, :3, 3], axis=0), axis=1).sum()
    whole = U.path_uncertainty(um, scene.beacons, risk_map, g)
    assert planner.best.cost == pytest.approx(length + 50.0 * whole["risk_sum"], rel=1e-9)
    assert planner.nodes[planner.best_node].belief.risk == pytest.approx(whole["risk_sum"], rel=1e-9)
    with pytest.raises(ValueError, match="risk_weight"):
        U.RiskPlanner(
            library,
            world,
            model.element(scene.start.configuration[:3, 3]),
            goal,
            uncertainty=um,
            beacons=scene.beacons,
            risk_map=risk_map,
            risk_weight=-1.0,
        )


def test_bench_quick_reports_both_paths_over_seeds(tmp_path):
    import json

    out = tmp_path / "bench.json"
    assert main(["bench", "helicopter-uncertainty", "--quick", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["quick"] and len(data["runs"]) == 2 and data["found"] == 2
    for label in ("shortest", "risk_aware"):
        assert {
            "median_length_m",
            "median_mc_probability",
            "median_mc_probability_translational",
            "median_predicted_union_bound",
        } <= set(data["table"][label])
    ratios = [r["risk_aware"]["length_m"] / r["shortest"]["length_m"] for r in data["runs"]]
    assert data["table"]["median_length_ratio"] == pytest.approx(float(np.median(ratios)))
    assert main(["bench", "helicopter-uncertainty", "--seeds", "0"]) == 2
