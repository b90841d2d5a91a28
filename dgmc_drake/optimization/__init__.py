"""DMOC trajectory optimisation (thesis Sec. 2.4–2.9): the direct problem (2.16) as a Drake
`MathematicalProgram` (`DmocProblem`), initial guesses (Sec. 2.9.1) and coarse-to-fine refinement
(Sec. 2.9.2). Solutions are `DiscreteTrajectory` objects with Drake conversions."""

from dgmc_drake.optimization.direct import FORCE_RULES, SOLVERS, DmocProblem, DmocSolution
from dgmc_drake.optimization.indirect import (
    FullyActuatedIndirect,
    IndirectSolution,
    UnderactuatedIndirect,
    solve_indirect_with_refinement,
)
from dgmc_drake.optimization.initialization import initial_guess, resample
from dgmc_drake.optimization.refinement import resolutions, solve_with_refinement
from dgmc_drake.optimization.shooting import DiscreteUpdateProblem
from dgmc_drake.optimization.trajectory import RESIMULATION_TOLERANCE, DiscreteTrajectory, StepMismatchError
from dgmc_drake.optimization.transcription import GuessPenetrationWarning

__all__ = [
    "DiscreteUpdateProblem",
    "DmocProblem",
    "DmocSolution",
    "FullyActuatedIndirect",
    "IndirectSolution",
    "UnderactuatedIndirect",
    "solve_indirect_with_refinement",
    "DiscreteTrajectory",
    "FORCE_RULES",
    "RESIMULATION_TOLERANCE",
    "GuessPenetrationWarning",
    "StepMismatchError",
    "SOLVERS",
    "initial_guess",
    "resample",
    "resolutions",
    "solve_with_refinement",
]
