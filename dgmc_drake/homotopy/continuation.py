"""Continuation of a DMOC program: the embedding method (5.1) over a deformation of its constraints.

    chain = solve_by_continuation(problem, deform, solver="snopt", initial_guess=guess)

``deform(λ)`` changes the program in place for the stage at λ — e.g. points its clearance constraints at
a shrunk scene (`ClearanceConstraints.set_world(SceneWorld(shrunk(scene, λ)))`) or blends them with the
distance to a centre (`ClearanceConstraints.set_blend(λ, centres)`). The first stage (λ = 1) starts from
``initial_guess``; every later one from the decision variables of the last accepted stage. Each stage's
`Stage.solution` is its `DmocSolution`; the chain's last stage is the undeformed problem (λ = 0).
"""

import warnings

from dgmc_drake.homotopy.embedding import StageOutcome, embed
from dgmc_drake.optimization import GuessPenetrationWarning


def solve_by_continuation(
    problem,
    deform,
    solver="snopt",
    initial_guess=None,
    solver_options=None,
    tolerance=1e-6,
    progress=None,
    polish_options=None,
    **embed_options,
):
    """Runs `embed` over the program's deformation (module docstring) and returns the `Chain`.

    ``embed_options`` go to `embed` (start, end, step, min_step, grow, quick_iterations, max_stages);
    ``progress(stage)`` is called after every attempt.

    ``polish_options``: a stage that SNOPT ends with info 3 ("requested accuracy could not be achieved":
    a feasible point whose optimality measure stays above its tolerance) at a point that passes the
    feasibility re-check is solved once more from that point with ``solver_options`` updated by these
    (e.g. ``{"Major optimality tolerance": 1e-5}``); the stage is then what that solve says, its
    iterations and time the sum of both, its status naming both. None: such a stage fails."""

    def solve(lam, warm):
        deform(lam)
        if warm is None:
            solution = problem.solve(
                solver, initial_guess=initial_guess, solver_options=solver_options, tolerance=tolerance
            )
        else:  # the last stage's optimum meets the grown obstacles by design: no GuessPenetrationWarning for it
            problem.prog.SetInitialGuessForAllVariables(warm.result.get_x_val())
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", GuessPenetrationWarning)
                solution = problem.solve(solver, initial_guess=None, solver_options=solver_options, tolerance=tolerance)
        if (
            polish_options
            and not solution.success
            and solution.status.startswith("SNOPT info 3:")
            and solution.max_constraint_violation <= tolerance
        ):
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
        return StageOutcome(solution.success, solution, solution.iterations, solution.status)

    return embed(solve, progress=progress, **embed_options)
