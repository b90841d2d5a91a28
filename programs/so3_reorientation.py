"""Rest-to-rest reorientation of an asymmetric rigid body on SO(3) by DMOC (thesis Sec. 2.10.1).

    dgmc run so3-reorientation [--seed S] [--N N] [--solver snopt|ipopt] [--map cay|exp] [--refine]
                               [--force-rule midpoint|galerkin] [--stages S]

Seed 0 is a fixed 130° turn about a tilted axis; any other seed draws a uniformly random goal rotation.
The body has 𝕀 = diag(1, 2, 3), T = 1 s, minimum control effort Σ (h/2)|u_k|². ``--force-rule galerkin``
poses it with the Galerkin discretisation of order 2·``--stages`` (default 3): node torques under a
first-order hold, whose re-simulation on the continuous body is O(h⁶) accurate rather than O(h²)
(`DmocProblem`'s module docstring).
"""

import numpy as np
from scipy.spatial.transform import Rotation

from dgmc_drake.lie import SO3
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.programs import _dmoc
from dgmc_drake.programs._options import bounded_int, nonnegative_float, positive_float
from dgmc_drake.vehicles import RigidBody

SUMMARY = "rest-to-rest reorientation of an asymmetric rigid body on SO(3) (Sec. 2.10.1)"
COMMON_OPTIONS = ("solver", "N", "seed", "out", "html", "meshcat")
MAX_STAGES = 10
"""Most Galerkin stages of ``--stages`` (order 2s = 20; the Gauss rule and the Jacobian grow with s)."""
DEFAULT_GOAL = np.array([1.2, -0.8, 1.5])  # rotation vector: 2.06 rad about a tilted axis


def add_arguments(parser):
    _dmoc.add_dmoc_arguments(parser, N=64)
    parser.add_argument("--duration", type=positive_float, default=1.0, help="final time T, s (default 1)")
    parser.add_argument(
        "--max-torque", type=nonnegative_float, default=None, help="bound |u_i| ≤ this, N·m (default none)"
    )
    parser.add_argument(
        "--force-rule",
        choices=("midpoint", "galerkin"),
        default="midpoint",
        help="discretisation: the midpoint rule (order 2) or the Galerkin rule (order 2·stages)",
    )
    parser.add_argument(
        "--stages",
        type=bounded_int(1, MAX_STAGES),
        default=None,
        help=f"Galerkin stages s, at most {MAX_STAGES} (default 3; --force-rule galerkin)",
    )


def goal_rotation(seed):
    """The goal of a seed: the fixed default for 0, uniformly random otherwise."""
    if seed == 0:
        return SO3.exp(DEFAULT_GOAL)
    return Rotation.random(random_state=np.random.default_rng(seed)).as_matrix()


def make_problem(goal, duration, map="cay", max_torque=None, force_rule="midpoint", stages=None):
    """The problem at N segments, as a function of N (for refinement)."""
    bounds = None if max_torque is None else (-max_torque, max_torque)

    def problem(N):
        body = RigidBody(inertia=np.diag([1.0, 2.0, 3.0]), h=duration / N, map=map)
        return DmocProblem(
            body,
            N,
            start=(np.eye(3), np.zeros(3)),
            goal=(goal, np.zeros(3)),
            duration=duration,
            control_bounds=bounds,
            force_rule=force_rule,
            stages=stages,
        )

    return problem


def run(options):
    if options.stages is not None and options.force_rule != "galerkin":
        raise ValueError(
            f"--stages takes --force-rule galerkin, got --stages {options.stages} "
            f"with --force-rule {options.force_rule}"
        )
    goal = goal_rotation(options.seed)
    make = make_problem(goal, options.duration, options.map, options.max_torque, options.force_rule, options.stages)
    problem, solution, stages = _dmoc.solve(make, options)
    result = _dmoc.record("so3-reorientation", problem, solution, stages)
    result["goal"] = goal
    _dmoc.show(options, solution.trajectory, problem.vehicle, "/so3_reorientation")
    return result
