"""A boat with two thrusters under wind and current, by DMOC (thesis Sec. 2.10.3, Fig. 2.11; Sec. 1.2).

    dgmc run boat-wind [--scenario 1|2|station] [--N 32] [--solver snopt|ipopt] [--map cay|exp]
                       [--scene buoys|PATH] [--safety-distance 0.3] [--between-knots 4]

The boat (M = diag(3, 1, 5), R = diag(1, 0.5, 10), thrusters ±0.5 m off the long axis, |u| ≤ 10 N)
starts at the origin at rest and arrives at rest. The thesis draws its two scenarios without numbers;
ours are:

- scenario 1: to (θ, x, y) = (0, 12, 6) in 20 s against a crosswind of (0, −1) N;
- scenario 2: to (π/2, 4, 10) in 20 s with a tailwind of (0.8, 0.6) N;
- station: station keeping. The boat is knocked off its station (θ, x, y) = (0, 0, 0) to
  (0.3, −1.5, 1) with velocity (0.1, 0.2, −0.1) and plans its way back to rest at the station in 10 s
  against a current of (−0.4, 0.2) N. Halfway, the current turns out 30 % stronger than planned for:
  the boat re-plans from the state it actually reached (with the measured current) for the remaining
  5 s. The record compares the station error of the first plan executed to the end in the stronger
  current with that of the re-planned one.

Obstacle field (scenarios 1 and 2): ``--scene`` adds a planar scene's obstacles (the built-in ``buoys`` lies across
scenario 1's way), kept at least ``--safety-distance`` from the hull along its whole path through SceneGraph
clearance constraints (`dgmc_drake.geometry`; ``--between-knots M`` samples per segment, 0: at the knots only). The
buoys are spheres, whose distance to the hull's box SceneGraph computes exactly; against polygon prisms FCL's GJK
misjudges near-parallel faces, which the sampled rest-like poses meet often enough to stall SNOPT
(docs/geometry.md, "Shapes"). The guess goes through the scene's guide points when it has them, and the result adds
min_clearance (knots) and min_clearance_path. The start, goal, wind and duration stay the scenario's: a scene's own
start and goal states are not used here.

The thesis calls N = 32 "real-time": the status line reports solve time against the trajectory's
duration (``realtime_factor`` = duration / solve time).
"""

import numpy as np

from dgmc_drake.geometry import add_clearance_constraints
from dgmc_drake.geometry.constraints import BETWEEN_KNOTS
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.programs import _dmoc, _scenes
from dgmc_drake.vehicles import Boat

SUMMARY = "boat with thrusters under wind: Fig. 2.11's two scenarios and station keeping (Sec. 2.10.3)"
COMMON_OPTIONS = ("solver", "N", "seed", "out", "html", "meshcat")
THRUST_LIMIT = 10.0
SCENARIOS = {
    "1": {"goal": (0.0, 12.0, 6.0), "wind": (0.0, -1.0), "duration": 20.0},
    "2": {"goal": (np.pi / 2, 4.0, 10.0), "wind": (0.8, 0.6), "duration": 20.0},
}
STATION = {
    "start": (0.3, -1.5, 1.0),
    "velocity": (0.1, 0.2, -0.1),
    "current": (-0.4, 0.2),
    "duration": 10.0,
    "surprise": 1.3,
}


def add_arguments(parser):
    _dmoc.add_dmoc_arguments(parser, N=32)
    parser.add_argument("--scenario", choices=("1", "2", "station"), default="1", help="which problem (default 1)")
    _scenes.add_scene_arguments(parser, None, safety_distance=0.3, between_knots=BETWEEN_KNOTS)


def pose(theta, x, y):
    """The SE(2) element of heading θ at (x, y)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def make_problem(start, goal, wind, duration, map="cay"):
    def problem(N):
        boat = Boat(wind=wind, h=duration / N, map=map)
        return DmocProblem(
            boat, N, start=start, goal=goal, duration=duration, control_bounds=(-THRUST_LIMIT, THRUST_LIMIT)
        )

    return problem


def _station_error(vehicle, trajectory, start_velocity, goal):
    g, nu = trajectory.resimulate(vehicle, start_velocity)
    return max(float(np.abs(g[-1] - goal).max()), float(np.abs(nu[-1]).max()))


def run(options):
    rest = np.zeros(3)
    if options.scene is not None:
        return _with_obstacles(options)
    if options.scenario != "station":
        scenario = SCENARIOS[options.scenario]
        make = make_problem(
            (np.eye(3), rest), (pose(*scenario["goal"]), rest), scenario["wind"], scenario["duration"], options.map
        )
        problem, solution, stages = _dmoc.solve(make, options)
        result = _dmoc.record("boat-wind", problem, solution, stages)
        result.update(scenario=options.scenario, wind=scenario["wind"], goal=scenario["goal"])
    else:
        result, solution, problem = _station(options)
    result["realtime_factor"] = solution.trajectory.duration / max(result["solve_time_s"], 1e-12)
    print(
        f"boat-wind: solved a {solution.trajectory.duration:.3g} s plan in {result['solve_time_s']:.3f} s "
        f"({result['realtime_factor']:.1f}x real time)"
    )
    _dmoc.show(options, solution.trajectory, problem.vehicle, "/boat_wind")
    return result


def _station(options):
    station, rest = np.eye(3), np.zeros(3)
    start = (pose(*STATION["start"]), np.array(STATION["velocity"]))
    current = np.array(STATION["current"])
    T = STATION["duration"]
    problem, solution, stages = _dmoc.solve(make_problem(start, (station, rest), current, T, options.map), options)
    result = _dmoc.record("boat-wind", problem, solution, stages)
    result.update(scenario="station", current=current)
    if not solution.success:
        return result, solution, problem
    # Execute the plan in the stronger current: without re-planning, and re-planned at half time.
    N = problem.N
    actual = Boat(wind=STATION["surprise"] * current, h=problem.h, map=options.map)
    unplanned = _station_error(actual, solution.trajectory, start[1], station)
    g, nu = solution.trajectory.resimulate(actual, start[1])
    half = N // 2
    options_half = type(options)(**{**vars(options), "N": N - half, "refine": False})
    replan_problem, replan, _ = _dmoc.solve(
        make_problem((g[half], nu[half]), (station, rest), actual.wind, T - half * problem.h, options.map), options_half
    )
    replanned = _station_error(
        Boat(wind=actual.wind, h=replan_problem.h, map=options.map), replan.trajectory, nu[half], station
    )
    result.update(
        station_error_without_replan=unplanned,
        station_error_with_replan=replanned,
        replan_success=replan.success,
        replan_solve_time_s=replan.solve_time_s,
        replan_status=replan.status,
    )
    if not (replan.success and replanned <= _dmoc.GOAL_TOLERANCE):
        result["success"] = False
        result["status"] += f"; re-plan failed ({replan.status}, station error {replanned:.3g})"
    print(
        f"boat-wind station keeping: in a {STATION['surprise']:.1f}x stronger current the first plan ends "
        f"{unplanned:.3g} off the station; re-planned at t = {half * problem.h:.3g} s ({replan.solve_time_s:.3f} s) "
        f"it ends {replanned:.2e} off"
    )
    return result, solution, problem


def _with_obstacles(options):
    """Scenario 1 or 2 through a planar scene's obstacles."""
    if options.scenario == "station":
        raise ValueError("--scene applies to --scenario 1 or 2, not station")
    if getattr(options, "refine", False):
        raise ValueError(
            "--scene and --refine together are not supported: the clearance constraints are posed at one N"
        )
    scenario = SCENARIOS[options.scenario]
    scene, world = _scenes.load_world("boat-wind", options.scene)
    if not scene.planar:
        raise ValueError(f"scene {scene.name!r} is not planar; the boat needs a planar scene")
    rest = np.zeros(3)
    problem = make_problem(
        (np.eye(3), rest), (pose(*scenario["goal"]), rest), scenario["wind"], scenario["duration"], options.map
    )(options.N or options.default_N)
    constraints = add_clearance_constraints(
        problem, world, options.safety_distance, options.influence_distance, between_knots=options.between_knots or None
    )
    guess = through_points(problem, scene.guide) if scene.guide is not None else problem.initial_guess(options.guess)
    print(
        f"boat-wind: scenario {options.scenario} through {len(scene.colliding)} obstacles of {scene.name!r}, "
        f"d_s = {constraints.safety_distance:g} m; the guess's knots' clearance "
        f"{world.min_clearance(guess.g, guess.time):.2f} m"
    )
    solution = problem.solve(options.solver, initial_guess=guess)
    result = _dmoc.record("boat-wind", problem, solution)
    result = _scenes.clearance_check(result, world, solution.trajectory, constraints, maps=problem.maps)
    result["evaluation_ms"] = _scenes.evaluation_costs(problem.prog, solution.result.get_x_val())
    result.update(scenario=options.scenario, wind=scenario["wind"], goal=scenario["goal"])
    result["realtime_factor"] = solution.trajectory.duration / max(result["solve_time_s"], 1e-12)
    _scenes.show(options, scene, world, solution.trajectory, "/boat_wind", problem.vehicle)
    return result
