"""The scene programs end to end through the `dgmc` command; each result file re-checked here:
controls re-simulated by the vehicle's integrator, clearance recomputed by trimesh (not SceneGraph)."""

import numpy as np
import pytest

from dgmc_drake.cli import main
from dgmc_drake.geometry import load_scene
from dgmc_drake.mechanics import LieGroupIntegrator
from dgmc_drake.lie import SE3
from dgmc_drake.results import read_result
from dgmc_drake.vehicles import Helicopter

from clearance_check import clearance as trimesh_clearance


def run(tmp_path, *arguments):
    out = tmp_path / "result.json"
    code = main(["run", *arguments, "--out", str(out)])
    return code, read_result(out)


def test_helicopter_canyon(tmp_path, capsys):
    code, record = run(tmp_path, "helicopter-canyon", "--html", str(tmp_path / "canyon.html"))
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
