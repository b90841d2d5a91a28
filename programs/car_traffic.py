"""The car among moving cars (thesis Sec. 1.2): time-indexed obstacle constraints.

    dgmc run car-traffic [--N 48] [--duration 12] [--safety-distance 0.1] [--solver snopt|ipopt]
                         [--scene traffic] [--out FILE] [--html FILE] [--meshcat]

The car of `car-tunnel` drives east through the `traffic` scene from rest to rest with minimum effort,
while other cars move on known trajectories (the scene's waypoints): one crosses the junction ahead,
one drives slowly ahead in our lane, one comes the other way in the far lane; two are parked. At knot
k the clearance constraint is posed against every obstacle where it is at t_k = k·h (SceneGraph
queries with the moving cars' frames set to their waypoint positions at t_k), so the car must time
its way: when to overtake, when to let the crossing car pass. The replay animates all the cars.
"""

from dgmc_drake.geometry.constraints import BETWEEN_KNOTS
from dgmc_drake.programs import _scenes, car_tunnel
from dgmc_drake.programs._options import positive_float

SUMMARY = "the car among cars on known trajectories: time-indexed clearance constraints (Sec. 1.2)"
COMMON_OPTIONS = ("solver", "N", "out", "html", "meshcat")


def add_arguments(parser):
    _scenes.add_scene_arguments(parser, "traffic", safety_distance=0.1, between_knots=BETWEEN_KNOTS)
    parser.add_argument("--duration", type=positive_float, default=12.0, help="final time T, s (default 12)")


def run(options):
    options.N = options.N or 48
    return car_tunnel.solve(options, "car-traffic", "/car")
