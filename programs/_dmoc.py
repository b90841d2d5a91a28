"""What the DMOC programs share: solving (directly or by refinement), the independent re-check of a
solution by the vehicle's integrator, the result record, and the Meshcat view."""

import numpy as np

from dgmc_drake.optimization import RESIMULATION_TOLERANCE, solve_with_refinement

GOAL_TOLERANCE = RESIMULATION_TOLERANCE
"""Largest re-simulated endpoint error (|g_N − g_goal|∞ and |ν_N − ξ(T)|∞) a successful run may have."""


def add_dmoc_arguments(parser, N, refine=True):
    parser.add_argument("--map", choices=("cay", "exp"), default="cay", help="τ (default cay)")
    parser.add_argument(
        "--guess",
        choices=("quadratic", "geodesic"),
        default="quadratic",
        help="initial guess (Sec. 2.9.1, default quadratic)",
    )
    if refine:
        parser.add_argument("--refine", action="store_true", help="coarse-to-fine refinement up to N (Sec. 2.9.2)")
    parser.set_defaults(default_N=N)


def solve(make_problem, options):
    """(problem, solution, stages) at N = options.N (or the program's default)."""
    N = options.N or options.default_N
    if getattr(options, "refine", False):
        solution, stages = solve_with_refinement(make_problem, N, solver=options.solver, initial_guess=options.guess)
        return solution.problem, solution, stages
    problem = make_problem(N)
    return problem, problem.solve(options.solver, initial_guess=options.guess), []


def record(program, problem, solution, stages=(), goal_tolerance=GOAL_TOLERANCE):
    """The result record, with the re-check folded into success and status: the re-simulated endpoint
    must lie within ``goal_tolerance`` of the goal (recorded as "goal_tolerance")."""
    result = problem.record(solution, program)
    from dgmc_drake.mechanics import ConvergenceError

    try:
        error = problem.resimulation_error(solution)
    except ConvergenceError as failure:  # the controls drive the integrator where Newton cannot follow
        error = float("inf")
        result["status"] += f"; re-simulation failed: {failure}"
    result["resimulation_error"] = error
    result["goal_tolerance"] = goal_tolerance
    result["duration_s"] = solution.trajectory.duration
    if stages:
        result["refinement"] = [
            {
                "N": s.problem.N,
                "iterations": s.iterations,
                "solve_time_s": s.solve_time_s,
                "cost": s.cost,
                "success": s.success,
            }
            for s in stages
        ]
        result["solve_time_s"] = float(sum(s.solve_time_s for s in stages))
    if not error <= goal_tolerance:
        result["success"] = False
        if np.isfinite(error):
            result["status"] += f"; re-simulation misses the goal by {error:.3g} (> {goal_tolerance:g})"
    print(
        f"{program}: N={problem.N} {solution.solver}: {result['status']}; iterations {solution.iterations}, "
        f"solve {result['solve_time_s']:.3f} s for a {solution.trajectory.duration:.3g} s trajectory, "
        f"cost {solution.cost:.6g}, "
        f"re-simulated goal error {error:.2e}"
    )
    return result


def show(options, trajectory, vehicle, path, states=None):
    """Draws the trajectory (path and body frames, `draw_trajectory`) and the vehicle's visual model
    animated along it when --meshcat or --html asks for it; the moving parts follow ``states`` (the
    snakeboard's trucks and rotor) or the controls (the helicopter's blade angles)."""
    if not (options.meshcat or options.html):
        return
    from pydrake.math import RigidTransform, RotationMatrix

    from dgmc_drake.viz.meshcat_draw import draw_trajectory, poses, publish, start_meshcat
    from dgmc_drake.viz.scene_draw import replay_vehicle

    meshcat = start_meshcat()
    draw_trajectory(meshcat, path, trajectory.g)
    positions, rotations = poses(trajectory.g)  # the frames' layout (an SO(3) path along x)
    frames = [RigidTransform(RotationMatrix(R), p) for R, p in zip(rotations, positions)]
    replay_vehicle(
        meshcat, f"{path}/vehicle", vehicle, frames, trajectory.time, states=states, controls=trajectory.controls
    )
    publish(meshcat, options.html, options.meshcat)
