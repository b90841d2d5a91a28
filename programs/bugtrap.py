"""Into the bug trap (thesis Fig. 4.1): RRT finds a path, then the incremental roadmap improves it.

    dgmc run bugtrap [--vehicle point-mass|car] [--time-budget 10] [--mode hybrid|rrt|prm]
                     [--seed S] [--margin 0.05] [--knots-only] [--refine N] [--out F.json] [--html F.html] [--meshcat]

The vehicle (a planar point mass by default, or the car) starts at rest in the lower-left corner and must come to
rest inside the trap's goal disk (radius 0.6 m), whose only opening faces away. The planner
(`dgmc_drake.planning.Planner`, hybrid mode) sequences the library's primitives: constant-velocity trims with
coasting times τ_min·2^i and DMOC maneuvers between them (`PointMassModel`: rest and 8 headings at 1 m/s;
`CarModel`). Cost: control effort plus 1 per second (Σ h(|u|² + 1)). The result adds the cost history and the best
cost after 1, 5 and 20 s; success needs the path to pass the re-checks of `_planning.record` (segments
re-simulated, clearance re-queried at the knots and along the path between them, the end at rest in the goal). The
margin holds along the whole path: the planner certifies the vehicle's segments between the primitives' states
(`SceneWorld.first_collision` with ``path``); ``--knots-only`` checks the states alone. ``--refine N`` (point mass)
refines the path with DMOC (`_planning.refine`).
"""

import numpy as np

from dgmc_drake.planning import CarModel, PointMassModel
from dgmc_drake.planning.roadmap import GoalRegion
from dgmc_drake.programs import _planning, _scenes

SUMMARY = "a point mass or car into the bug trap: RRT first, then the roadmap improving it (Fig. 4.1)"
COMMON_OPTIONS = ("seed", "out", "html", "meshcat")
GOAL_RADIUS = 0.6


def add_arguments(parser):
    parser.add_argument("--scene", default="bugtrap", help="built-in scene name or a scene YAML path (default bugtrap)")
    parser.add_argument(
        "--vehicle", choices=("point-mass", "car"), default="point-mass", help="the vehicle (default point-mass)"
    )
    _planning.add_planning_arguments(parser, time_budget=10.0, margin=0.05)
    _planning.add_knots_only_argument(parser)
    _planning.add_refine_argument(parser)


def record(scene, world, planner, cost_at, margin):
    """The program's result record of the planner's best path, re-checked (segments re-simulated, clearance
    re-queried against ``margin``, the end at rest in the goal disk); ``cost_at``: the best cost at the
    checkpoint budgets."""
    return _planning.record("bugtrap", scene, world, planner, cost_at, margin, {"goal_radius": GOAL_RADIUS})


def run(options):
    _planning.check_options(options)
    if options.refine and options.vehicle != "point-mass":
        raise ValueError("--refine takes the point mass (DMOC on a Lie group); the car's path stands as planned")
    scene, world = _scenes.load_world("bugtrap", options.scene)
    if not scene.planar or scene.start is None or scene.goal is None:
        raise ValueError(f"scene {scene.name!r} must be planar with start and goal states")
    model = PointMassModel() if options.vehicle == "point-mass" else CarModel()
    library = _planning.library("bugtrap", model, options)
    start = scene.start.configuration
    start_pose = model.element(start[:2, 2], float(np.arctan2(start[1, 0], start[0, 0])))
    goal = GoalRegion(scene.goal.configuration[:2, 2], GOAL_RADIUS, ("rest",))
    planner, at = _planning.plan("bugtrap", library, world, start_pose, goal, options)
    result = record(scene, world, planner, at, options.margin)
    _planning.summary("bugtrap", result)
    _planning.refine("bugtrap", options, planner, world, result)
    _planning.show(options, scene, world, planner, "/bugtrap")
    return result
