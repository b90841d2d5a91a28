"""The DMOC programs end to end through the `dgmc` command: both solvers from the default guess, the
result file re-checked here by re-simulating its controls with the vehicle's integrator."""

import numpy as np
import pytest

from dgmc_drake.cli import main
from dgmc_drake.lie import SO3
from dgmc_drake.mechanics import LieGroupIntegrator
from dgmc_drake.programs import boat_wind, so3_reorientation
from dgmc_drake.results import read_result
from dgmc_drake.vehicles import Boat


def run(tmp_path, *arguments):
    out = tmp_path / "result.json"
    code = main(["run", *arguments, "--out", str(out)])
    return code, read_result(out)


def replay(record, integrator, force):
    """Endpoint of the file's controls held per segment, from the file's first configuration at rest."""
    n = int(np.sqrt(len(record["configurations"][0])))
    g, nu = np.array(record["configurations"][0]).reshape(n, n), np.zeros(integrator.group.dim)
    for control in np.array(record["controls"]):
        g, nu, _ = integrator.step(g, nu, lambda g_, xi_, c=control: force(g_, xi_, c))
    return g, nu


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_so3_reorientation(tmp_path, solver):
    code, record = run(tmp_path, "so3-reorientation", "--solver", solver, "--N", "24", "--seed", "5")
    assert code == 0 and record["success"], record["status"]
    assert record["program"] == "so3-reorientation" and record["force_rule"] == "midpoint"
    h = record["time"][1]
    integrator = LieGroupIntegrator(SO3, np.diag([1.0, 2.0, 3.0]), h, "cay")
    g, nu = replay(record, integrator, lambda g, xi, c: (c, np.zeros((3, 3)), np.zeros((3, 3))))
    goal = so3_reorientation.goal_rotation(5)
    assert np.abs(g - goal).max() < 1e-6 and np.abs(nu).max() < 1e-6
    u = np.array(record["controls"])
    assert record["cost"] == pytest.approx(h / 2 * np.sum(u**2), rel=1e-9)


def test_so3_refinement_and_exp(tmp_path):
    code, record = run(tmp_path, "so3-reorientation", "--N", "40", "--refine", "--map", "exp")
    assert code == 0, record["status"]
    assert [stage["N"] for stage in record["refinement"]] == [10, 20, 40]
    assert record["map"] == "exp" and record["resimulation_error"] < 1e-6


def test_infeasible_request_exits_non_zero_with_a_result(tmp_path, capsys):
    code, record = run(tmp_path, "so3-reorientation", "--N", "12", "--max-torque", "0")
    assert code == 1 and record["success"] is False
    assert "SNOPT" in record["status"]
    assert "success=False" in capsys.readouterr().out


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
@pytest.mark.parametrize("scenario", ["1", "2"])
def test_boat_wind_scenarios(tmp_path, solver, scenario):
    code, record = run(tmp_path, "boat-wind", "--scenario", scenario, "--solver", solver)
    assert code == 0 and record["success"], record["status"]
    settings = boat_wind.SCENARIOS[scenario]
    boat = Boat(wind=settings["wind"], h=record["time"][1])
    g, nu = replay(record, boat.integrator, boat.body_force)
    assert np.abs(g - boat_wind.pose(*settings["goal"])).max() < 1e-6 and np.abs(nu).max() < 1e-6
    assert record["N"] == 32 and record["realtime_factor"] > 1.0
    assert np.abs(record["controls"]).max() <= boat_wind.THRUST_LIMIT + 1e-6


def test_boat_station_keeping_replans(tmp_path):
    code, record = run(tmp_path, "boat-wind", "--scenario", "station")
    assert code == 0, record["status"]
    assert record["station_error_with_replan"] < 1e-6 < 0.1 < record["station_error_without_replan"]


def test_so3_reorientation_galerkin_rule_from_the_file(tmp_path):
    from dgmc_drake.mechanics.galerkin import GalerkinIntegrator, hold_force

    code, record = run(tmp_path, "so3-reorientation", "--force-rule", "galerkin", "--N", "8", "--seed", "5")
    assert code == 0 and record["success"], record["status"]
    assert record["force_rule"] == "galerkin" and record["galerkin_stages"] == 3
    controls = np.array(record["controls"])
    assert controls.shape == (9, 3)  # node torques
    integrator = GalerkinIntegrator(SO3, np.diag([1.0, 2.0, 3.0]), record["time"][1], stages=3)
    g, nu = np.eye(3), np.zeros(3)
    for k in range(8):
        g, nu, _, _ = integrator.step(
            g, nu, hold_force(lambda g_, x_, c: (c,), integrator.scheme, controls[k], controls[k + 1])
        )
    assert np.abs(g - so3_reorientation.goal_rotation(5)).max() < 1e-6 and np.abs(nu).max() < 1e-6
    assert main(["run", "so3-reorientation", "--stages", "2"]) == 2  # --stages without the Galerkin rule


def test_so3_monte_carlo_quick_benchmark(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "so3-monte-carlo", "--quick", "--plots", str(tmp_path), "--out", str(out)]) == 0
    import json

    record = json.loads(out.read_text())
    for method in ("direct", "indirect", "hybrid", "casadi"):
        assert record["monte_carlo"][method]["success_rate"] == 1.0, record["monte_carlo"][method]["failures"]
    assert {"refined", "dircol"} <= set(record["sweep"][0])
    sweep = record["sweep"]
    assert [row["N"] for row in sweep] == [8, 16, 32]
    errors = [row["direct"]["median_terminal_error_rad"] for row in sweep]
    assert errors[0] / errors[1] > 3 and errors[1] / errors[2] > 3  # DMOC's controls: second order
    galerkin, dircol = ([row[m]["median_terminal_error_rad"] for row in sweep] for m in ("galerkin", "dircol"))
    assert (
        galerkin[0] / galerkin[1] > 30
    )  # the Galerkin rule's: sixth order (8 → 16; 32 sits near the solver's tolerance)
    assert all(a < 0.1 * b for a, b in zip(galerkin, dircol))  # more accurate per knot than DirectCollocation
    from png_check import assert_plot_png

    assert_plot_png(tmp_path / "so3_monte_carlo.png")
    assert record["plots"] == [str(tmp_path / "so3_monte_carlo.png")]


def test_dmoc_speed_quick_benchmark_runs_every_section_against_the_reference(tmp_path):
    """The benchmark's quick run: ours, the reference revision in its own process (whose package is that
    tree's), CasADi and, when it imports, Crocoddyl, on the same goals; the same optima as the reference
    and CasADi (to SNOPT's optimality tolerance); the sweep, its work-precision table and the figure."""
    import json

    from dgmc_drake.programs import dmoc_speed

    out = tmp_path / "bench.json"
    assert main(["bench", "dmoc-speed", "--quick", "--plots", str(tmp_path), "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    methods = record["so3"]["methods"]
    for method in ("ours", "casadi") + (("crocoddyl",) if record["crocoddyl"] else ()):
        assert methods[method]["successes"] == methods[method]["runs"] == 2, method
    import subprocess
    from pathlib import Path

    root = Path(dmoc_speed.__file__).resolve().parent.parent
    available = (
        subprocess.run(
            ["git", "-C", str(root), "cat-file", "-e", f"{dmoc_speed.REFERENCE}^{{commit}}"], capture_output=True
        ).returncode
        == 0
    )
    if available:  # a checkout with the history: the reference ran, in its own process
        assert record["reference"] == dmoc_speed.REFERENCE and methods["reference"]["successes"] == 2
        assert methods["ours"]["max_relative_cost_difference_vs_reference"] < 1e-6
    else:  # a shallow clone or an install: the benchmark says so and runs the rest
        assert record["reference"] is None and "reference" not in methods
    assert methods["ours"]["max_relative_cost_difference_vs_casadi"] < 1e-6
    assert [row["N"] for row in record["sweep"]["rows"]] == [8, 16]
    assert len(record["sweep"]["work_precision"]) == len(dmoc_speed.ACCURACY_LEVELS)
    assert {"so3 build / solve", "monte carlo hybrid success"} <= set(record["targets"])
    from png_check import assert_plot_png

    assert_plot_png(tmp_path / "dmoc_speed.png")


def test_so3_monte_carlo_on_dask_streams_and_resumes(tmp_path, capsys):
    import json

    stream, first, second, third = (tmp_path / name for name in ("runs.jsonl", "1.json", "2.json", "3.json"))
    common = ["bench", "so3-monte-carlo", "--quick", "--stream", str(stream)]
    assert main([*common, "--scheduler", "local", "--workers", "2", "--out", str(first)]) == 0
    lines = stream.read_text().splitlines()
    assert len(lines) == 1 + 4 * 4 + 3 * 2 * 7  # the header, then one record per (goal, method) pair
    assert json.loads(lines[0])["name"] == "so3-monte-carlo"
    # Resuming a finished stream runs nothing and reports the same tables, to the last digit.
    assert main([*common, "--resume", "--out", str(second)]) == 0
    assert json.loads(second.read_text()) == json.loads(first.read_text())
    assert stream.read_text().splitlines() == lines
    # Cut to half its records and a record cut short, it resumes the rest on the local pool.
    stream.write_text("\n".join(lines[:27]) + "\n" + lines[27][:40])
    assert main([*common, "--resume", "--out", str(third)]) == 0
    resumed = stream.read_text().splitlines()
    assert resumed[:27] == lines[:27] and len(resumed) == len(lines)
    assert {json.loads(line)["key"] for line in resumed[1:]} == {json.loads(line)["key"] for line in lines[1:]}
    a, b = json.loads(first.read_text()), json.loads(third.read_text())
    for method in ("direct", "indirect", "hybrid", "casadi"):
        assert b["monte_carlo"][method]["success_rate"] == a["monte_carlo"][method]["success_rate"] == 1.0
    for row_a, row_b in zip(a["sweep"], b["sweep"]):  # the solves are deterministic; only the times differ
        for method in ("direct", "dircol"):
            assert row_b[method]["median_terminal_error_rad"] == row_a[method]["median_terminal_error_rad"]
        assert row_b["direct"]["objective_convergence_ratio"] == row_a["direct"]["objective_convergence_ratio"]
    capsys.readouterr()
    assert main([*common, "--out", str(third)]) == 2  # the stream exists: --resume or a new file
    assert "the file exists; pass resume=True (--resume)" in capsys.readouterr().err
    assert main(["bench", "so3-monte-carlo", "--quick", "--scheduler", "nowhere"]) == 2
    assert "argument --scheduler: expected 'local'" in capsys.readouterr().err


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_snakeboard_gait(tmp_path, solver):
    from scipy.integrate import solve_ivp

    from dgmc_drake.vehicles import Snakeboard

    code, record = run(tmp_path, "snakeboard-gait", "--solver", solver)
    assert code == 0 and record["success"], record["status"]
    board = Snakeboard(h=record["time"][1])
    controls = np.array(record["controls"])
    # The board's own update, stepped from rest with the file's torques, ends on the goal at rest.
    end = board.simulate(board.initial_state(), controls)[-1]
    assert np.abs(board.configuration(end)[:2, 2] - [0.5, 0.0]).max() < 1e-6
    assert abs(end[10]) < 1e-6 and np.abs(end[14:16]).max() < 1e-6
    # The continuous reduced equations (3.43)-(3.46) under the same held torques land close by: the
    # discrete optimum is a real maneuver, not an artefact of the discretisation (h = 0.2 s).
    y = np.zeros(8)
    for u in controls:
        y = solve_ivp(lambda t, s: board.reduced_dynamics(s, u), (0, board.h), y, rtol=1e-10, atol=1e-12).y[:, -1]
    assert np.hypot(y[0] - 0.5, y[1]) < 0.01 and abs(y[2]) < 0.01  # measured 2.2 mm and 1.2 mrad
    assert np.abs(np.array(record["shape"])[:, 1]).max() <= 1.2 + 1e-6  # the steering bound holds


def test_bad_values_exit_2_with_the_library_message(capsys):
    assert main(["run", "so3-reorientation", "--N", "1"]) == 2
    assert "run so3-reorientation: N must be at least 2, got 1" in capsys.readouterr().err
