"""`plot_trajectory`: the same panels from a DiscreteTrajectory and from its result record, PNG written,
bad input refused by name."""

import numpy as np
import pytest

from dgmc_drake.optimization import DmocProblem
from dgmc_drake.programs import boat_wind
from dgmc_drake.vehicles import Boat, Helicopter
from dgmc_drake.viz.plots import plot_trajectory

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def boat_solution():
    boat = Boat(h=1.0)
    problem = DmocProblem(boat, 8, start=(np.eye(3), np.zeros(3)), goal=(boat_wind.pose(0.3, 3.0, 1.0), np.zeros(3)),
                          duration=8.0, control_bounds=(-10.0, 10.0))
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
    record = {"group": "SE3", "time": np.linspace(0.0, 2.0, N + 1), "configurations": g.reshape(N + 1, -1),
              "velocities": np.zeros((N, 6)), "controls": np.ones((N, 2)), "control_parameters": np.full((N, 2), 0.1)}
    figure = plot_trajectory(record, vehicle=helicopter)
    assert [axis.get_ylabel() for axis in figure.axes] == ["configuration", "attitude", "body velocity ξ", "controls",
                                                          "control\nparameters [rad]"]
    assert labels(figure)[3] == ["collective", "yaw"] and labels(figure)[4] == ["blade_pitch", "blade_roll"]


def test_bad_input_is_refused_by_name(boat_solution):
    problem, solution = boat_solution
    with pytest.raises(ValueError, match="a DiscreteTrajectory needs its vehicle"):
        plot_trajectory(solution.trajectory)
    record = problem.record(solution, "test")
    with pytest.raises(ValueError, match=r"group must be one of \['SE2', 'SE3', 'SO3'\], got 'SE9'"):
        plot_trajectory({**record, "group": "SE9"})
    with pytest.raises(ValueError, match=r"controls must have one row per segment \(8\), got shape \(3, 2\)"):
        plot_trajectory({**record, "controls": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="time must be finite and increasing"):
        plot_trajectory({**record, "time": record["time"][::-1]})
