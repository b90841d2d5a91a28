"""The cases of `dgmc bench dmoc-speed`, written against the interfaces every version of the toolkit has
(`_so3_peers.dmoc_problem`, `helicopter_canyon.make_problem`, `add_clearance_constraints`,
`through_points`, `DmocProblem.solve`), so that one file times this tree and a reference tree of an
earlier revision alike.

Run as a script (``python _dmoc_cases.py`` with the reference tree first on ``PYTHONPATH``) it serves
the cases over its standard streams: one JSON request per line in, one JSON result per line out
(everything the toolkit prints goes to standard error).
"""

import json
import sys
import time

import numpy as np

INERTIA = np.diag([1.0, 2.0, 3.0])
DURATION = 1.0
CANYON = {"duration_bounds": (4.0, 20.0), "max_rate": 1.0, "safety_distance": 0.5}


def _resimulation_error(problem, solution):
    """The goal the solution's controls miss when re-simulated: `DmocProblem.resimulation_error`, or in a
    tree older than it, `programs._dmoc.resimulation_error`."""
    if hasattr(problem, "resimulation_error"):
        return problem.resimulation_error(solution)
    from dgmc_drake.programs import _dmoc

    return _dmoc.resimulation_error(problem, solution)


def snopt_split(prog, options):
    """Where SNOPT's time goes: the program solved once more from its initial guess with SNOPT's timers
    on (``Timing level 3``): its own time against that of the function evaluations (Drake's evaluation of
    every cost and constraint, with gradients), the evaluation count and the minor iterations."""
    import os
    import re
    import tempfile

    from pydrake.solvers import CommonSolverOption, SnoptSolver, SolverOptions

    solver = SnoptSolver()
    settings = SolverOptions()
    handle, log = tempfile.mkstemp(suffix=".log")
    os.close(handle)
    settings.SetOption(CommonSolverOption.kPrintFileName, log)
    for key, value in {"Major feasibility tolerance": 1e-9, **options, "Timing level": 3}.items():
        settings.SetOption(solver.solver_id(), key, value)
    try:
        solver.Solve(prog, None, settings)
        with open(log, errors="replace") as stream:
            text = stream.read()
    finally:
        os.unlink(log)

    def number(pattern):
        found = re.findall(pattern, text)
        return float(found[-1]) if found else None

    total, functions = (
        number(r"Time for solving problem\s+([\d.]+)"),
        number(r"Time for constraint functions\s+([\d.]+)"),
    )
    return {
        "solving_s": total,
        "functions_s": functions,
        "snopt_own_s": None if total is None else total - functions,
        "function_calls": number(r"User function calls \(total\)\s+(\d+)"),
        "minor_iterations": number(r"No\. of iterations\s+(\d+)"),
        "major_iterations": number(r"No\. of major iterations\s+(\d+)"),
    }


def so3(goal, N, split=False):
    """Our DMOC of the SO(3) reorientation to ``goal`` at N, built and solved with its default settings
    (SNOPT): build (the constructor), solve (`solve`: the guess and the solver call) and solver times in
    ms, its result, and the endpoint error of its controls re-simulated by the vehicle's integrator."""
    from dgmc_drake.programs import _so3_peers

    goal = np.asarray(goal, dtype=float).reshape(3, 3)
    began = time.perf_counter()
    problem = _so3_peers.dmoc_problem(INERTIA, goal, N, DURATION)
    built = time.perf_counter()
    solution = problem.solve("snopt")
    solved = time.perf_counter()
    error = _resimulation_error(problem, solution)
    result = {
        "build_ms": 1e3 * (built - began),
        "solve_ms": 1e3 * (solved - built),
        "solver_ms": 1e3 * solution.solve_time_s,
        "iterations": solution.iterations,
        "cost": solution.cost,
        "success": bool(solution.success and error <= 1e-6),
        "status": solution.status,
        "goal_error": error,
    }
    if split:
        result["snopt"] = snopt_split(problem.prog, {})
    return result


def evaluation_split(prog, x, repeats=7):
    """Milliseconds per evaluation with gradients (as the solvers ask for them), at x, of the clearance
    constraints, of the other nonlinear constraints (the dynamics) and of everything else (bounds,
    linear constraints, costs): the best of ``repeats`` passes."""
    from pydrake.autodiffutils import InitializeAutoDiff
    from pydrake.solvers import BoundingBoxConstraint, LinearConstraint, LinearEqualityConstraint

    linear = (BoundingBoxConstraint, LinearConstraint, LinearEqualityConstraint)
    groups = {"clearance_ms": [], "dynamics_ms": [], "rest_ms": []}
    for constraint, bindings in ((True, prog.GetAllConstraints()), (False, prog.GetAllCosts())):
        for binding in bindings:
            evaluator = binding.evaluator()
            z = InitializeAutoDiff(np.asarray(x)[prog.FindDecisionVariableIndices(binding.variables())])
            if evaluator.get_description().startswith("clearance"):
                groups["clearance_ms"].append((evaluator, z))
            elif constraint and not isinstance(evaluator, linear):
                groups["dynamics_ms"].append((evaluator, z))
            else:
                groups["rest_ms"].append((evaluator, z))
    split = {}
    for name, items in groups.items():
        best = np.inf
        for _ in range(repeats):
            began = time.perf_counter()
            for evaluator, z in items:
                evaluator.Eval(z)
            best = min(best, time.perf_counter() - began)
        split[name] = 1e3 * best
    return split


_WORLDS = {}


def canyon(N=30, split=False):
    """The main job (`helicopter-canyon` at its defaults, SNOPT): build (problem and clearance constraints)
    and solve times in ms, the result, the knots' SceneGraph clearance, the re-simulated goal error, and
    the per-evaluation cost of the dynamics against the clearance constraints at the solution."""
    from dgmc_drake.geometry import add_clearance_constraints
    from dgmc_drake.optimization.initialization import through_points
    from dgmc_drake.programs import _scenes, helicopter_canyon

    if "canyon" not in _WORLDS:
        _WORLDS["canyon"] = _scenes.load_world("dmoc-speed", "canyon")
    scene, world = _WORLDS["canyon"]
    began = time.perf_counter()
    problem = helicopter_canyon.make_problem(scene, N, CANYON["duration_bounds"], CANYON["max_rate"])
    add_clearance_constraints(problem, world, CANYON["safety_distance"])
    built = time.perf_counter()
    guess = through_points(problem, scene.guide)
    solution = problem.solve("snopt", initial_guess=guess, solver_options=helicopter_canyon.SNOPT_OPTIONS)
    solved = time.perf_counter()
    error = _resimulation_error(problem, solution)
    clearance = world.min_clearance(solution.trajectory.g, solution.trajectory.time)
    return {
        "build_ms": 1e3 * (built - began),
        "solve_ms": 1e3 * (solved - built),
        "solver_ms": 1e3 * solution.solve_time_s,
        "iterations": solution.iterations,
        "cost": solution.cost,
        "status": solution.status,
        "goal_error": error,
        "min_clearance": clearance,
        "duration_s": solution.trajectory.duration,
        "success": bool(
            solution.success
            and error <= helicopter_canyon.GOAL_TOLERANCE
            and clearance >= CANYON["safety_distance"] - 1e-6
        ),
        "evaluation": evaluation_split(problem.prog, solution.result.get_x_val()),
        **(
            {"snopt": snopt_split(problem.prog, {"Hessian updates": 100, **helicopter_canyon.SNOPT_OPTIONS})}
            if split
            else {}
        ),
    }


CASES = {"so3": so3, "canyon": canyon}


def serve():
    """Answers JSON requests {"case": name, ...arguments} line by line until standard input closes."""
    out = sys.stdout
    sys.stdout = sys.stderr
    import dgmc_drake

    out.write(json.dumps({"ready": True, "package": dgmc_drake.__file__}) + "\n")
    out.flush()
    for line in sys.stdin:
        request = json.loads(line)
        case = CASES[request.pop("case")]
        try:
            result = case(**request)
        except Exception as error:  # reported to the benchmark, which records the failure
            result = {"success": False, "status": f"{type(error).__name__}: {error}"}
        out.write(json.dumps(result, default=float) + "\n")
        out.flush()


if __name__ == "__main__":
    serve()
