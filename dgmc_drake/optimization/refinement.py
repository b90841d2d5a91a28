"""Coarse-to-fine refinement (Sec. 2.9.2): solve at a coarse N, resample on the group, re-solve at
twice the resolution, up to the requested N."""

from __future__ import annotations

from typing import TYPE_CHECKING

from dgmc_drake import checks
from dgmc_drake.optimization.initialization import resample, with_matching_controls

if TYPE_CHECKING:
    from collections.abc import Callable

    from dgmc_drake.optimization.trajectory import DiscreteTrajectory
    from dgmc_drake.optimization.transcription import DmocProblem, DmocSolution


def resolutions(N: int, coarsest: int = 8) -> list[int]:
    """The resolutions of a refinement to N: N, ⌈N/2⌉, ⌈N/4⌉, … down to the first one ≤ 2·coarsest,
    coarsest first (e.g. 100 → [13, 25, 50, 100] for coarsest 8)."""
    levels = [checks.segments(N, "N", minimum=1)]
    coarsest = checks.positive_integer(coarsest, "coarsest")
    while levels[-1] > 2 * coarsest:
        levels.append(-(-levels[-1] // 2))
    return levels[::-1]


def solve_with_refinement(
    make_problem: Callable[[int], DmocProblem],
    N: int,
    coarsest: int = 8,
    solver: str = "snopt",
    initial_guess: DiscreteTrajectory | str = "quadratic",
    **solve_options,
) -> tuple[DmocSolution, list[DmocSolution]]:
    """Solves ``make_problem(n)`` at each of `resolutions(N, coarsest)`, each from the previous solution
    resampled on the group (the first from ``initial_guess``). Returns (final solution, list of stage
    solutions). A failed stage stops the refinement and its solution is returned as final."""
    stages, guess = [], initial_guess
    levels = resolutions(N, coarsest)
    for index, n in enumerate(levels):
        problem = make_problem(n)
        if isinstance(guess, tuple):  # the resampled kinematics, with controls matched on the new grid
            coarse, _ = guess
            guess = with_matching_controls(problem, coarse.g, coarse.xi, coarse.h, coarse.controls)
        solution = problem.solve(solver, initial_guess=guess, **solve_options)
        stages.append(solution)
        if not solution.success or index + 1 == len(levels):
            break
        coarse = resample(solution.trajectory, problem.group, problem.map, levels[index + 1])
        guess = (coarse, problem)
    return stages[-1], stages
