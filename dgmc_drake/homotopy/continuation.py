"""Continuation of a DMOC program: the embedding method (5.1) over a deformation of its constraints.

    chain = solve_by_continuation(problem, deform, solver="snopt", initial_guess=guess)

``deform(λ)`` changes the program in place for the stage at λ — e.g. points its clearance constraints at
a shrunk scene (`ClearanceConstraints.set_world(SceneWorld(shrunk(scene, λ)))`) or blends them with the
distance to a centre (`ClearanceConstraints.set_blend(λ, centres)`). The first stage (λ = 1) starts from
``initial_guess``; every later one from the decision variables of the last accepted stage. Each stage's
`Stage.solution` is its `DmocSolution`; the chain's last stage is the undeformed problem (λ = 0).
"""

from dgmc_drake.homotopy.embedding import StageOutcome, embed


def solve_by_continuation(problem, deform, solver="snopt", initial_guess=None, solver_options=None, tolerance=1e-6,
                          progress=None, **embed_options):
    """Runs `embed` over the program's deformation (module docstring) and returns the `Chain`.

    ``embed_options`` go to `embed` (start, end, step, min_step, grow, quick_iterations, max_stages);
    ``progress(stage)`` is called after every attempt."""
    def solve(lam, warm):
        deform(lam)
        if warm is None:
            solution = problem.solve(solver, initial_guess=initial_guess, solver_options=solver_options, tolerance=tolerance)
        else:
            problem.prog.SetInitialGuessForAllVariables(warm.result.get_x_val())
            solution = problem.solve(solver, initial_guess=None, solver_options=solver_options, tolerance=tolerance)
        return StageOutcome(solution.success, solution, solution.iterations, solution.status)

    return embed(solve, progress=progress, **embed_options)
