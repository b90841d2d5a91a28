"""The helicopter through a forest loaded from an SDFormat file (thesis Sec. 2.10.2, obstacles from Drake).

    dgmc run helicopter-forest [--N 30] [--solver snopt|ipopt] [--model forest.sdf]
                               [--start 3 0 3] [--goal 47 0 3] [--straight-guess]
                               [--duration-bounds 4 20] [--safety-distance 0.5] [--between-knots 4] [--max-rate 1]
                               [--out forest.json] [--html forest.html] [--meshcat]

The world is the built-in ``scenes/forest.sdf`` (21 trees, trunks cylinders and capsules, crowns ellipsoids and
spheres, on a ground box: 43 collision geometries) read through Drake's `Parser` by `scene_from_model_file`, or any
SDFormat/URDF/MJCF file given with ``--model``. The helicopter of Sec. 2.10.2 flies between two hover states with
minimum control effort, a free final time within the bounds, and stays at least d_s from every collision geometry
along its whole path (`add_clearance_constraints` with ``between_knots``, on SceneGraph signed distances between
its fuselage box and 16-gon rotor disk and the trees; ``--between-knots 0``: at the knots only). The straight line
from the default start to the default goal runs through three trunks; the initial guess weaves through
`FOREST_GUIDE` between them (with ``--model`` or a moved start or goal, or with ``--straight-guess``, the guess is
straight).

Bounds, re-simulation check and result fields as `helicopter-canyon`; the result adds the model file's
name and its collision geometry count.
"""

import time

import numpy as np

from dgmc_drake.geometry import SceneWorld, Shape, add_clearance_constraints, scene_from_model_file
from dgmc_drake.geometry.constraints import BETWEEN_KNOTS
from dgmc_drake.geometry.scene import scenes_folder
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.optimization.solvers import print_progress
from dgmc_drake.programs import _dmoc, _scenes
from dgmc_drake.programs._options import finite_float, nonnegative_float, positive_float
from dgmc_drake.programs.helicopter_canyon import GOAL_TOLERANCE, add_flight_arguments, make_problem

SUMMARY = "the helicopter through a forest loaded from an SDFormat file, minimum effort and clearance (Sec. 2.10.2)"
COMMON_OPTIONS = ("solver", "N", "out", "html", "meshcat")
START = (3.0, 0.0, 3.0)
GOAL = (47.0, 0.0, 3.0)
FOREST_GUIDE = ((15.0, -1.8, 3.5), (27.0, 1.8, 3.5), (39.0, -1.5, 3.5))
"""Via points between the trunks that block the straight line (at x = 15, 27 and 39 m)."""
BOUNDS = ((-3.0, -13.0, -1.0), (53.0, 13.0, 14.0))
SNOPT_OPTIONS = {"Major feasibility tolerance": 1e-9}
"""Our default SNOPT tolerance, not the canyon's 1e-12: the trunks are curved and their GJK distances wobble
from pose to pose, below which SNOPT cannot make progress (docs/geometry.md has the measurement)."""


def forest_file():
    """The built-in forest (installed with the package's scenes)."""
    return scenes_folder() / "forest.sdf"


def helicopter_geometry():
    """The helicopter's collision geometry in its body frame: the fuselage box and the main rotor disk
    as a 16-gon prism (rotor hub 0.2 m above the centre of mass), as in the canyon scene."""
    angles = 2 * np.pi * np.arange(16) / 16
    disk = np.column_stack([0.6 * np.cos(angles), 0.6 * np.sin(angles)])
    return (
        Shape("box", {"size": np.array([0.8, 0.25, 0.3])}),
        Shape("polygon", {"vertices": disk, "z": np.array([0.18, 0.22])}),
    )


def add_arguments(parser):
    parser.add_argument(
        "--model", default=None, help="an SDFormat, URDF or MJCF file of the world (default: the built-in forest.sdf)"
    )
    parser.add_argument(
        "--start",
        type=finite_float,
        nargs=3,
        default=START,
        metavar=("X", "Y", "Z"),
        help="the start hover position, m (default 3 0 3)",
    )
    parser.add_argument(
        "--goal",
        type=finite_float,
        nargs=3,
        default=GOAL,
        metavar=("X", "Y", "Z"),
        help="the goal hover position, m (default 47 0 3)",
    )
    parser.add_argument(
        "--straight-guess", action="store_true", help="the straight initial guess instead of the guide points"
    )
    parser.add_argument(
        "--safety-distance",
        type=nonnegative_float,
        default=0.5,
        help="d_s: smallest allowed distance to any obstacle, m (default 0.5)",
    )
    parser.add_argument(
        "--influence-distance",
        type=positive_float,
        default=None,
        help="obstacles farther than this are ignored by the constraint, m (default d_s + max(d_s, 1))",
    )
    _scenes.add_between_knots_argument(parser, BETWEEN_KNOTS)
    add_flight_arguments(parser)


def load_forest(program, model=None, start=START, goal=GOAL, straight=False):
    """(scene, world) of a model file read by Drake's Parser, with the hover states and, for the built-in
    forest between the default ends, its guide; logs what SceneGraph holds."""
    began = time.perf_counter()
    path = forest_file() if model is None else model
    hover = []
    for p in (start, goal):
        g = np.eye(4)
        g[:3, 3] = p
        hover.append(g)
    builtin = model is None and tuple(start) == START and tuple(goal) == GOAL
    guide = FOREST_GUIDE if builtin and not straight else None
    scene = scene_from_model_file(
        path,
        vehicle_geometry=helicopter_geometry(),
        vehicle_color=(0.85, 0.2, 0.1, 1.0),
        bounds=BOUNDS if model is None else None,
        start=hover[0],
        goal=hover[1],
        guide=guide,
        description="a helicopter flies through a forest (an SDFormat world)",
    )
    world = SceneWorld(scene)
    kinds = {}
    for o in world.obstacles:
        kinds[o.shape.type] = kinds.get(o.shape.type, 0) + 1
    parts = ", ".join(f"{n} {kind}{'s' if n > 1 else ''}" for kind, n in sorted(kinds.items()))
    print(
        f"{program}: {scene.path.name} through Drake's Parser: {len(world.obstacles)} collision geometries ({parts}), "
        f"in SceneGraph in {time.perf_counter() - began:.1f} s"
    )
    return scene, world


def run(options):
    program = "helicopter-forest"
    if options.duration_bounds[0] > options.duration_bounds[1]:
        raise ValueError(
            "--duration-bounds: T_MIN must be at most T_MAX, "
            f"got {options.duration_bounds[0]:g} {options.duration_bounds[1]:g}"
        )
    N = options.N or 30
    scene, world = load_forest(
        program, options.model, tuple(options.start), tuple(options.goal), options.straight_guess
    )
    problem = make_problem(scene, N, options.duration_bounds, options.max_rate, options.map)
    constraints = add_clearance_constraints(
        problem, world, options.safety_distance, options.influence_distance, between_knots=options.between_knots or None
    )
    guess = through_points(problem, scene.guide) if scene.guide is not None else problem.initial_guess()
    print(
        f"{program}: N={N}, T in [{options.duration_bounds[0]:g}, {options.duration_bounds[1]:g}] s, "
        f"d_s = {constraints.safety_distance:g} m (influence {constraints.influence_distance:g} m), "
        f"|ω| ≤ {options.max_rate:g} rad/s; "
        + ("the straight guess, " if scene.guide is None else f"guess through {len(scene.guide)} guide point(s), ")
        + f"its knots' clearance {world.min_clearance(guess.g, guess.time):.2f} m"
    )
    print(f"{program}: solving with {options.solver} ...", flush=True)
    print_progress(problem.prog)
    solver_options = SNOPT_OPTIONS if options.solver == "snopt" else None
    solution = problem.solve(options.solver, initial_guess=guess, solver_options=solver_options)
    result = _dmoc.record(program, problem, solution, goal_tolerance=GOAL_TOLERANCE)
    result = _scenes.clearance_check(result, world, solution.trajectory, constraints, maps=problem.maps)
    result["evaluation_ms"] = _scenes.evaluation_costs(problem.prog, solution.result.get_x_val())
    result["duration_bounds"] = list(options.duration_bounds)
    result["max_rate"] = options.max_rate
    result["model_file"] = scene.path.name
    result["collision_geometries"] = len(world.obstacles)
    _scenes.show(options, scene, world, solution.trajectory, "/helicopter", problem.vehicle)
    return result
