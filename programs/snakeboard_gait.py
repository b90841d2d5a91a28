"""An optimal snakeboard maneuver (thesis Sec. 3.4.2 and 3.5): the nonholonomic integrator as the
constraint of a DMOC problem (`dgmc_drake.optimization.DiscreteUpdateProblem`).

    dgmc run snakeboard-gait [--N 30] [--duration 6] [--distance 0.5] [--lateral 0] [--heading 0]
                             [--solver snopt|ipopt]

The board starts at rest at the origin with its rotor and steering straight and must come to rest at
(x, y, θ) = (distance, lateral, heading): speed c = 0 and shape velocities (ψ̇, φ̇) = 0. Cost: the
control effort Σ (h/2)|u_k|² of the rotor and steering torques. The board has no propulsion along its
axis: it must find a gait — twisting the rotor while steering, so the nonholonomic constraints turn the
twist into forward motion (the thesis' "building up velocity without pushing off the ground"). The
initial guess is a sinusoidal rotor/steering gait that drifts a little; the solver shapes it into a
maneuver that ends on the goal at rest. The solution is re-checked by stepping the snakeboard's
LeafSystem update from the start with the returned torques (and, in the tests, by the continuous
reduced equations under the same held torques). The steering bound |φ| ≤ `STEERING_LIMIT` keeps the
solvers off a worse local optimum (measured: docs/cli.md, `snakeboard-gait`).
"""

import numpy as np

from dgmc_drake.optimization import DiscreteUpdateProblem
from dgmc_drake.programs import _dmoc
from dgmc_drake.programs._options import finite_float, positive_float
from dgmc_drake.vehicles import Snakeboard

SUMMARY = (
    "an optimal snakeboard gait to a goal at rest, with the nonholonomic integrator as the constraint (Sec. 3.4.2)"
)
COMMON_OPTIONS = ("solver", "N", "out", "html", "meshcat")
REST = {10: 0.0, 14: 0.0, 15: 0.0}  # state entries: forward speed −c (ξ's v_x), rotor and steering rates
STEERING_LIMIT = 1.2  # |φ| ≤ this (rad): the constraints degenerate at ±π/2


def add_arguments(parser):
    parser.add_argument("--duration", type=positive_float, default=6.0, help="final time T, s (default 6)")
    parser.add_argument("--distance", type=finite_float, default=0.5, help="goal x, m (default 0.5)")
    parser.add_argument("--lateral", type=finite_float, default=0.0, help="goal y, m (default 0)")
    parser.add_argument("--heading", type=finite_float, default=0.0, help="goal heading θ, rad (default 0)")
    parser.add_argument(
        "--max-torque", type=positive_float, default=None, help="bound on |f_ψ|, |f_φ|, N·m (default none)"
    )


def gait(N, h, period=2.0):
    """The sinusoidal rotor/steering torques of the initial guess."""
    t = h * np.arange(N)
    return np.stack([0.3 * np.sin(2 * np.pi * t / period), 0.2 * np.cos(2 * np.pi * t / period)], -1)


def goal_pose(x, y, theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def pose_problem(N, duration, goal, max_torque=None):
    """(board, problem, the sinusoidal-gait guess): from rest at the origin to rest at ``goal`` (an SE(2)
    element) in ``duration`` s over N steps, |φ| ≤ `STEERING_LIMIT`, torques bounded by ``max_torque``
    if given. This program and the nonholonomic tutorial pose it here."""
    board = Snakeboard(h=duration / N)
    bounds = None if max_torque is None else (-max_torque, max_torque)
    problem = DiscreteUpdateProblem(
        board,
        N,
        board.initial_state(),
        goal,
        REST,
        control_bounds=bounds,
        state_bounds={13: (-STEERING_LIMIT, STEERING_LIMIT)},
    )
    return board, problem, gait(N, board.h)


def run(options):
    N = options.N or 30
    goal = goal_pose(options.distance, options.lateral, options.heading)
    board, problem, guess = pose_problem(N, options.duration, goal, options.max_torque)
    solution = problem.solve(options.solver, initial_guess=guess)
    states = board.simulate(board.initial_state(), solution.trajectory.controls)  # the independent re-check
    end = states[-1]
    miss = max(float(np.abs(board.configuration(end) - goal).max()), *(abs(end[i] - v) for i, v in REST.items()))
    success = bool(solution.success and miss <= _dmoc.GOAL_TOLERANCE)
    status = solution.status + (
        "" if success or not solution.success else f"; re-simulation misses the goal by {miss:.3g}"
    )
    print(
        f"snakeboard-gait: N={N} {options.solver}: {status}; iterations {solution.iterations}, solve "
        f"{solution.solve_time_s:.2f} s, cost {solution.cost:.6g}, re-simulated goal error {miss:.2e}"
    )
    _dmoc.show(options, solution.trajectory, board, "/snakeboard_gait", states=states)
    result = problem.record(solution, "snakeboard-gait", states=states)
    result.update(
        success=success,
        status=status,
        resimulation_error=miss,
        goal=[options.distance, options.lateral, options.heading],
    )
    return result
