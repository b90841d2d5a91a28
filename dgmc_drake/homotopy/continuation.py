"""Continuation of a DMOC program: the embedding method (5.1) over a deformation of its constraints.

    chain = solve_by_continuation(problem, deform, solver="snopt", initial_guess=guess, direct_first=True)

``deform(λ)`` changes the program in place for the stage at λ — e.g. points its clearance constraints at
a shrunk scene (`ClearanceConstraints.set_world(SceneWorld(shrunk(scene, λ)))`) or blends them with the
distance to a centre (`ClearanceConstraints.set_blend(λ, centres)`). The one program is re-solved at
every stage, never rebuilt. The first stage (λ = 1) starts from ``initial_guess``; every later one from
a prediction of the solution at its λ (the tangent predictor of (5.2), approximated by the secant
through the last two accepted solutions; the last solution itself after the first stage, and for a
step more than `SECANT_REACH` times the one the secant was measured over, as the jump to the end
after a collapsed step). Each stage's
`Stage.solution` is its `DmocSolution`; the chain's last stage is the undeformed problem (λ = 0).

``direct_first`` solves the undeformed problem from ``initial_guess`` first and embeds only when that
fails, so the chain never loses to the direct solve. ``nested`` declares that the deformation's feasible
sets are nested (each λ's inside the one before: obstacles grown about an interior point, `shrunk`) and
that it leaves the cost alone; a stage whose predecessor's solution is feasible is then kept without a
solve (`embed`). A deformation that changes the cost (the no-slip relaxation's penalty) is not nested.
"""

import warnings

import numpy as np

from dgmc_drake.homotopy.embedding import StageOutcome, embed
from dgmc_drake.optimization import GuessPenetrationWarning

PREDICTORS = ("secant", None)
SECANT_REACH = 2.0
"""The farthest the secant predictor extrapolates, in units of the step it was measured over (`embed`'s
steps grow by at most its ``grow``, 1.5 by default, between accepted stages)."""


def solve_by_continuation(
    problem,
    deform,
    solver="snopt",
    initial_guess=None,
    solver_options=None,
    tolerance=1e-6,
    progress=None,
    polish_options=None,
    predictor="secant",
    nested=False,
    feasible_stages=False,
    accept=None,
    **embed_options,
):
    """Runs `embed` over the program's deformation (module docstring) and returns the `Chain`.

    ``embed_options`` go to `embed` (start, end, step, min_step, grow, quick_iterations, max_stages,
    direct_first, jump); ``progress(stage)`` is called after every attempt. ``predictor``: "secant" (the
    default) or None (every stage starts from the last accepted solution).

    ``polish_options``: a stage that SNOPT ends with info 3 ("requested accuracy could not be achieved":
    a feasible point whose optimality measure stays above its tolerance) at a point that passes the
    feasibility re-check is solved once more from that point with ``solver_options`` updated by these
    (e.g. ``{"Major optimality tolerance": 1e-5}``); the stage is then what that solve says, its
    iterations and time the sum of both, its status naming both. None: such a stage fails.

    ``feasible_stages``: a stage before the last that SNOPT ends with info 3 at a feasible point is
    accepted as it is: it only has to start the next stage, not be certified optimal. The last stage
    (λ = end) must still be an optimum.

    ``accept(solution)``: the task's own test of a solution of the undeformed problem, beyond the
    solver's verdict (e.g. an independent re-check that a goal held only by the cost is reached). A stage
    at λ = end (the direct solve of ``direct_first``, a jump, the last stage) whose optimum it refuses
    fails, so ``direct_first`` embeds after a direct optimum the task cannot use."""
    end = embed_options.get("end", 0.0)
    if predictor not in PREDICTORS:
        raise ValueError(f"predictor must be one of {PREDICTORS}, got {predictor!r}")
    accepted = []  # (λ, decision variables) of the accepted stages, for the predictor

    def start_point(lam, warm):
        x = warm.result.get_x_val()
        if predictor == "secant" and len(accepted) >= 2:
            (lam0, x0), (lam1, x1) = accepted[-2:]
            reach = (lam - lam1) / (lam1 - lam0)
            if abs(reach) <= SECANT_REACH:
                return x + reach * (x1 - x0)
        return x

    deformed = []  # the λ the program is deformed to: a keep check that failed has deformed it already

    def feasible_but_uncertified(solution):
        """SNOPT info 3 ("requested accuracy could not be achieved") at a point within the tolerance."""
        return solution.status.startswith("SNOPT info 3:") and solution.max_constraint_violation <= tolerance

    def apply(lam):
        if deformed != [lam]:
            deform(lam)
            deformed[:] = [lam]

    def solve(lam, warm):
        apply(lam)
        if warm is None:
            solution = problem.solve(
                solver, initial_guess=initial_guess, solver_options=solver_options, tolerance=tolerance
            )
        else:  # the last stage's optimum meets the grown obstacles by design: no GuessPenetrationWarning for it
            problem.prog.SetInitialGuessForAllVariables(start_point(lam, warm))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", GuessPenetrationWarning)
                solution = problem.solve(solver, initial_guess=None, solver_options=solver_options, tolerance=tolerance)
        if polish_options and not solution.success and feasible_but_uncertified(solution):
            problem.prog.SetInitialGuessForAllVariables(solution.result.get_x_val())
            polished = problem.solve(
                solver,
                initial_guess=None,
                solver_options={**(solver_options or {}), **polish_options},
                tolerance=tolerance,
            )
            polished.status = f"{polished.status}, polished with {polish_options} after {solution.status}"
            polished.iterations = max(solution.iterations, 0) + max(polished.iterations, 0)
            polished.solve_time_s += solution.solve_time_s
            solution = polished
        success = solution.success or (feasible_stages and lam != end and feasible_but_uncertified(solution))
        status = solution.status if success == solution.success else f"{solution.status}; feasible: accepted as a stage"
        if success and lam == end and accept is not None and not accept(solution):
            success, status = False, f"{solution.status}; refused by the task's check"
        if success:
            _accept(lam, solution)
        return StageOutcome(success, solution, solution.iterations, status)

    def _accept(lam, solution):
        accepted.append((lam, np.asarray(solution.result.get_x_val(), float).copy()))

    def feasible(lam, warm):
        if lam == end and not warm.success:  # an uncertified stage (feasible_stages) is no optimum to keep
            return False
        if lam == end and accept is not None and not accept(warm):
            return False
        apply(lam)
        prog = problem.prog
        if not prog.CheckSatisfied(prog.GetAllConstraints(), warm.result.get_x_val(), tolerance):
            return False
        _accept(lam, warm)
        return True

    return embed(solve, progress=progress, feasible=feasible if nested else None, **embed_options)
