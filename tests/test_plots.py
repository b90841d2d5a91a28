"""`plot_trajectory`: the same panels from a DiscreteTrajectory and from its result record, PNG written,
bad input refused by name; `--plots DIR` on the programs: PNGs that decode and are not blank, the task
figure's detection curve recomputed from the file, the detection curve against a hand-computed pass,
and a bad directory refused before anything runs."""

import json

import numpy as np
import pytest

from dgmc_drake.cli import main
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.programs import boat_wind
from dgmc_drake.vehicles import Boat, Helicopter
from dgmc_drake.viz.plots import plot_trajectory

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def boat_solution():
    boat = Boat(h=1.0)
    problem = DmocProblem(
        boat,
        8,
        start=(np.eye(3), np.zeros(3)),
        goal=(boat_wind.pose(0.3, 3.0, 1.0), np.zeros(3)),
        duration=8.0,
        control_bounds=(-10.0, 10.0),
    )
    solution = problem.solve("snopt")
    assert solution.success
    return problem, solution


def labels(figure):
    return [[text.get_text() for text in axis.get_legend().get_texts()] for axis in figure.axes]


def test_a_trajectory_and_its_record_give_the_same_panels(boat_solution, tmp_path):
    problem, solution = boat_solution
    figure = plot_trajectory(solution.trajectory, tmp_path / "boat.png", vehicle=problem.vehicle, title="boat")
    assert (tmp_path / "boat.png").read_bytes()[:8] == PNG
    assert labels(figure) == [["θ [rad]", "x [m]", "y [m]"], ["ω", "v_x", "v_y"], ["thrust_left", "thrust_right"]]
    record = problem.record(solution, "test")
    again = plot_trajectory(record, vehicle=problem.vehicle)
    assert labels(again) == labels(figure)
    # the record names its control columns itself, so the file alone gives the same legends
    assert labels(plot_trajectory(record)) == labels(figure)
    assert labels(plot_trajectory({**record, "control_names": None}))[2] == ["u_1", "u_2"]
    # the configuration panel's curves are the trajectory's own (θ, x, y) at the nodes
    theta = figure.axes[0].lines[0].get_ydata()
    assert np.allclose(theta, np.arctan2(solution.trajectory.g[:, 1, 0], solution.trajectory.g[:, 0, 0]))
    # controls are held over each segment: the step plot repeats the last value at t_N
    held = figure.axes[2].lines[0].get_ydata()
    assert np.allclose(held[:-1], solution.trajectory.controls[:, 0]) and held[-1] == held[-2]


def test_control_parameters_get_their_own_panel():
    helicopter = Helicopter()
    N = 4
    g = np.repeat(np.eye(4)[None], N + 1, axis=0)
    g[:, 0, 3] = np.linspace(0.0, 2.0, N + 1)
    record = {
        "group": "SE3",
        "time": np.linspace(0.0, 2.0, N + 1),
        "configurations": g.reshape(N + 1, -1),
        "velocities": np.zeros((N, 6)),
        "controls": np.ones((N, 2)),
        "control_parameters": np.full((N, 2), 0.1),
    }
    figure = plot_trajectory(record, vehicle=helicopter)
    assert [axis.get_ylabel() for axis in figure.axes] == [
        "configuration",
        "attitude",
        "body velocity ξ",
        "controls",
        "control\nparameters [rad]",
    ]
    assert labels(figure)[3] == ["collective", "yaw"] and labels(figure)[4] == ["blade_pitch", "blade_roll"]


def test_bad_input_is_refused_by_name(boat_solution):
    problem, solution = boat_solution
    with pytest.raises(ValueError, match="a DiscreteTrajectory needs its vehicle"):
        plot_trajectory(solution.trajectory)
    record = problem.record(solution, "test")
    with pytest.raises(ValueError, match=r"group must be one of \['R2', 'R3', 'SE2', 'SE3', 'SO3'\], got 'SE9'"):
        plot_trajectory({**record, "group": "SE9"})
    with pytest.raises(ValueError, match=r"controls must have one row per segment \(8\), got shape \(3, 2\)"):
        plot_trajectory({**record, "controls": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="time must be finite and increasing"):
        plot_trajectory({**record, "time": record["time"][::-1]})


# ------------------------------------------------------------------------ `--plots DIR` on the programs
CHEAP_RUNS = {
    "so3-reorientation": (["--N", "10"], ["trajectory"]),
    "boat-wind": (["--N", "16"], ["trajectory"]),
    "bugtrap": (["--max-iterations", "300", "--seed", "1"], ["trajectory", "task"]),
    "coverage": (["--max-iterations", "60", "--horizon", "40"], ["trajectory", "task"]),
    "target-search": (["--max-iterations", "150"], ["trajectory", "task"]),
}


@pytest.mark.parametrize("program", sorted(CHEAP_RUNS))
def test_run_plots_writes_decodable_non_blank_pngs(program, tmp_path):
    import json

    from png_check import assert_plot_png

    arguments, kinds = CHEAP_RUNS[program]
    directory = tmp_path / "new" / "plots"  # created, parents too
    out = tmp_path / "result.json"
    assert main(["run", program, *arguments, "--plots", str(directory), "--out", str(out)]) == 0
    stem = program.replace("-", "_")
    expected = [directory / f"{stem}_{kind}.png" for kind in kinds]
    for path in expected:
        assert_plot_png(path)
    assert sorted(directory.iterdir()) == sorted(expected)  # no temporary files left behind
    record = json.loads(out.read_text())
    assert record["plots"] == [str(path) for path in expected]


def test_the_task_figure_recomputes_the_detection_probability_from_the_file(tmp_path):
    from dgmc_drake.results import read_result
    from dgmc_drake.viz.plots import plot_task

    out = tmp_path / "result.json"
    assert main(["run", "target-search", "--max-iterations", "150", "--out", str(out)]) == 0
    record = read_result(out)
    figure = plot_task(record)
    mission, planning = figure.axes
    assert mission.get_xlabel() == "mission time [s]" and planning.get_xlabel() == "planning time [s]"
    # the mission curve ends at the planner's probability, the planning curve is the history
    assert mission.lines[0].get_ydata()[-1] == pytest.approx(record["detection_probability"])
    assert list(planning.lines[0].get_ydata()) == [h["probability"] for h in record["history"]]


def test_detection_over_time_against_a_hand_computed_pass():
    """A vehicle at rest at the origin, R = 1; particle 0 moves along y = 0.5 from x = −5 at 1 m/s, so it is
    within R for |x| ≤ √0.75, first at t = 5 − √0.75 ≈ 4.134 s: detected from the measurement at 4.5 s.
    Particle 1 stays at (10, 10), never seen."""
    from dgmc_drake.viz.plots import detection_over_time

    times = np.linspace(0.0, 10.0, 11)
    particles = np.stack([np.column_stack([times - 5.0, np.full(11, 0.5)]), np.full((11, 2), 10.0)])
    grid, probability, detected = detection_over_time([(np.array([0.0]), np.zeros((1, 2)))], times, particles, 1.0, 8.0)
    assert np.allclose(grid, np.arange(0.0, 8.01, 0.5))
    assert np.array_equal(probability, np.where(grid >= 4.5, 0.5, 0.0)) and detected.tolist() == [True, False]
    # a second vehicle that reaches particle 1's spot at t = 6 (path held at its end) sees it from then
    late = (np.array([0.0, 6.0]), np.array([[0.0, 10.0], [10.0, 10.0]]))
    _, probability, detected = detection_over_time(
        [(np.array([0.0]), np.zeros((1, 2))), late], times, particles, 1.0, 8.0
    )
    assert probability[grid == 5.0] == 0.5 and probability[grid == 5.5] == 1.0 and detected.all()


def test_plot_table_draws_the_median_and_its_band(tmp_path):
    from png_check import assert_plot_png

    from dgmc_drake.viz.plots import plot_table

    rows = [
        {"budget_s": 0.5, "m": 1.0, "lo": 0.5, "hi": 2.0},
        {"budget_s": 1.0, "m": None, "lo": None, "hi": None},
        {"budget_s": 2.0, "m": 3.0, "lo": 2.0, "hi": 4.0},
    ]
    figure = plot_table(
        rows, "budget_s", [("value", [("m", "lo", "hi", "median")])], tmp_path / "t.png", xlabel="budget"
    )
    assert_plot_png(tmp_path / "t.png")
    line = figure.axes[0].lines[0]
    assert (
        np.allclose(line.get_xdata(), [0.5, 1.0, 2.0]) and np.isnan(line.get_ydata()[1]) and line.get_ydata()[2] == 3.0
    )
    assert figure.axes[0].get_xlabel() == "budget" and len(figure.axes[0].collections) == 1  # the quartile band


def test_a_bad_plots_directory_is_refused_before_the_run(tmp_path, capsys):
    afile = tmp_path / "taken"
    afile.write_text("")
    assert main(["run", "so3-reorientation", "--N", "10", "--plots", str(afile)]) == 2
    assert f"--plots '{afile}': that path is a file, not a directory" in capsys.readouterr().err
    assert main(["run", "so3-reorientation", "--N", "10", "--plots", str(afile / "below")]) == 2
    assert f"--plots '{afile / 'below'}': cannot create that directory" in capsys.readouterr().err
    # a benchmark without figures does not take the option
    assert main(["bench", "lie-maps", "--quick", "--plots", str(tmp_path)]) == 2
    assert "unrecognized arguments: --plots" in capsys.readouterr().err


def test_a_figure_that_fails_keeps_the_result_file(tmp_path, capsys, monkeypatch):
    import dgmc_drake.viz.plots as plots

    def broken(record, directory, stem):
        raise ValueError("no axes today")

    monkeypatch.setattr(plots, "plot_result", broken)
    out = tmp_path / "r.json"
    assert main(["run", "so3-reorientation", "--N", "10", "--out", str(out), "--plots", str(tmp_path / "figs")]) == 2
    err = capsys.readouterr().err
    assert "could not draw the figures (ValueError: no axes today)" in err and f"the result is in {out}" in err
    record = json.loads(out.read_text())
    assert record["success"] and "plots" not in record


def test_a_static_pose_sequence_gets_no_trajectory_plot(tmp_path):
    from dgmc_drake.viz.plots import plot_result

    record = {
        "program": "quadruped-terrain",
        "group": "R3xSO2",
        "time": [0.0, 1.0, 2.0],
        "configurations": np.zeros((3, 4)),
    }
    assert plot_result(record, tmp_path, "quadruped_terrain") == [] and not list(tmp_path.iterdir())
