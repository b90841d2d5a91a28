"""The helicopter through the city into the goal cylinder with minimum fuel (thesis Fig. 4.5).

    dgmc run helicopter-urban [--time-budget 20] [--mode hybrid|rrt|prm] [--seed S] [--margin 0.3] [--knots-only]
                              [--refine N [--solver snopt|ipopt]] [--out F.json] [--html F.html] [--meshcat]

The helicopter (`HelicopterModel`: discrete-exact trims — hover, forward at 3 and 6 m/s, turns at ±0.5 rad/s, climb
and descent at ±1.5 m/s, turning on the spot, vertical ascent and descent — and DMOC maneuvers between them, each
the best of 3 seeds) starts hovering at the scene's start and must come to a hover inside the goal cylinder (radius
3 m, height 1–7 m above the ground), keeping ``--margin`` from the buildings and the ground along its whole path
(``--knots-only``: at the primitives' states). Cost: the fuel Σ h|u|² over collective and yaw inputs. The result
reports the best cost after 1, 5 and 20 s (the thesis shows its roadmap after 1 s); success needs the re-checks of
`_planning.record`. ``--refine N`` hands the best path to DMOC as its initial guess (Sec. 2.10.2) and records the
refined trajectory under "refined" (`_planning.refine`).
"""

import numpy as np

from dgmc_drake.planning import HelicopterModel
from dgmc_drake.planning.roadmap import GoalRegion
from dgmc_drake.programs import _planning, _scenes

SUMMARY = "the helicopter through the city into the goal cylinder with minimum fuel: primitives and roadmap (Fig. 4.5)"
COMMON_OPTIONS = ("seed", "out", "html", "meshcat")
GOAL_RADIUS = 3.0
GOAL_HEIGHT = (1.0, 7.0)
CONNECT_RADIUS = 25.0
"""Goal connections are tried from nodes within this distance (m) of the goal cylinder only: connections from
across the city, which the greedy sequencing cannot complete, cost time and find nothing (measured:
docs/planning.md, `helicopter-urban`)."""


def add_arguments(parser):
    parser.add_argument("--scene", default="urban", help="built-in scene name or a scene YAML path (default urban)")
    _planning.add_planning_arguments(parser, time_budget=20.0, margin=0.3)
    _planning.add_knots_only_argument(parser)
    _planning.add_refine_argument(parser)


def run(options):
    _planning.check_options(options)
    scene, world = _scenes.load_world("helicopter-urban", options.scene)
    if scene.planar or scene.start is None or scene.goal is None:
        raise ValueError(f"scene {scene.name!r} must be 3-D with start and goal states for the helicopter")
    model = HelicopterModel()
    library = _planning.library("helicopter-urban", model, options)
    start = scene.start.configuration
    start_pose = model.element(start[:3, 3], float(np.arctan2(start[1, 0], start[0, 0])))
    goal = GoalRegion(scene.goal.configuration[:3, 3], GOAL_RADIUS, ("hover",), height=GOAL_HEIGHT)
    planner, at = _planning.plan(
        "helicopter-urban", library, world, start_pose, goal, options, connect_radius=CONNECT_RADIUS
    )
    result = _planning.record(
        "helicopter-urban",
        scene,
        world,
        planner,
        at,
        options.margin,
        {"goal_radius": GOAL_RADIUS, "goal_height": list(GOAL_HEIGHT)},
    )
    _planning.summary("helicopter-urban", result)
    _planning.refine("helicopter-urban", options, planner, world, result)
    _planning.show(options, scene, world, planner, "/helicopter")
    return result
