"""Park the car inside the Π-shaped structure (thesis Fig. 4.6) with the incremental roadmap.

    dgmc run car-parking [--time-budget 20] [--mode hybrid|rrt|prm] [--seed S] [--margin 0.05] [--knots-only]
                         [--out F.json] [--html F.html] [--meshcat]

The car (`CarModel`: rest; forward and reverse at 1 m/s, straight and turning with tan(steering) = ±1;
DMOC maneuvers that start, stop and steer in and out of the turns) starts at rest at the scene's start
and must come to rest in the bay: within 0.3 m of the goal point, heading within 0.3 rad of the goal
heading (north, into the structure). The greedy sequencing weighs heading error at 0.5 m/rad and accepts
reversing (the car drives backwards as readily). Cost: Σ h(|u|² + 1). The margin holds along the car's
whole path (``--knots-only``: at the primitives' states). Success needs the re-checks of `_planning.record`.
"""

import numpy as np

from dgmc_drake.planning import CarModel
from dgmc_drake.planning.roadmap import GoalRegion
from dgmc_drake.programs import _planning, _scenes

SUMMARY = "park a car inside the Π-shaped structure with primitives and the incremental roadmap (Fig. 4.6)"
COMMON_OPTIONS = ("seed", "out", "html", "meshcat")
GOAL_RADIUS = 0.3
HEADING_TOLERANCE = 0.3


def add_arguments(parser):
    parser.add_argument("--scene", default="parking", help="built-in scene name or a scene YAML path (default parking)")
    _planning.add_planning_arguments(parser, time_budget=20.0, margin=0.05)
    _planning.add_knots_only_argument(parser)


def run(options):
    _planning.check_options(options)
    scene, world = _scenes.load_world("car-parking", options.scene)
    if not scene.planar or scene.start is None or scene.goal is None:
        raise ValueError(f"scene {scene.name!r} must be planar with start and goal states")
    model = CarModel()
    library = _planning.library("car-parking", model, options)
    start, goal_g = scene.start.configuration, scene.goal.configuration
    start_pose = model.element(start[:2, 2], float(np.arctan2(start[1, 0], start[0, 0])))
    goal = GoalRegion(
        goal_g[:2, 2],
        GOAL_RADIUS,
        ("rest",),
        heading=float(np.arctan2(goal_g[1, 0], goal_g[0, 0])),
        heading_tolerance=HEADING_TOLERANCE,
    )
    planner, at = _planning.plan("car-parking", library, world, start_pose, goal, options)
    result = _planning.record(
        "car-parking",
        scene,
        world,
        planner,
        at,
        options.margin,
        {"goal_radius": GOAL_RADIUS, "heading_tolerance": HEADING_TOLERANCE},
    )
    _planning.summary("car-parking", result)
    _planning.show(options, scene, world, planner, "/car")
    return result
