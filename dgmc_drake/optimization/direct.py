"""DMOC: the direct discrete optimal control problem (2.16) as a Drake `MathematicalProgram`.

    problem = DmocProblem(vehicle, N, start=(g0, xi0), goal=(gT, xiT))
    problem.prog                        # add your own costs and constraints here
    solution = problem.solve("snopt")   # or "ipopt"

Formulation (lifted: the configurations stay variables, as in (2.16)):

- Variables: segment velocities ξ_0..ξ_{N−1}; the vehicle's control vectors c = (u, φ) (inputs u and
  control parameters φ, Sec. 2.7), per segment or per node as the force rule says; the non-constant
  entries of g_1..g_N (g_0 is the start); and the time step h when the final time is free
  (``duration=(T_min, T_max)``).
- Reconstruction: g_{k+1} = g_k τ(h ξ_k), entrywise.
- Discrete Euler–Poincaré at every node k = 0..N (2.7, with the boundary momenta (2.11)–(2.12)),
  under the force rule: "midpoint" and "nodal" (`dgmc_drake.optimization.midpoint`), "galerkin"
  (`dgmc_drake.optimization.galerkin`). The node-N equation is dropped when the goal velocity is free.
- Goal configuration: the n equations vee((E − E⁻¹)/2) = 0 for E = g_goal⁻¹ g_N (zero exactly at
  E = I near the guess; (2.16)'s τ⁻¹(E) = 0 says the same to first order), dropped when free.
- Bounds on ξ, c and h; costs: control effort ½∫uᵀWu dt over the inputs (not the control parameters)
  in the rule's quadrature, time N h with a weight, and `add_running_cost` for your own.

Named access for your own costs and constraints: `problem.configuration(k)`, `position(k)`, `rotation(k)`,
`velocity(k)`, `control(k)`, `time_step()`; the variables' names say what they are ('g3_p(1)', 'xi2(0)',
'c5(thrust_left)', 'h'; `DmocProblem`'s docstring). The solution steps at its own h (T/N), which need not
be ``vehicle.h``: `DmocSolution.vehicle()` is the vehicle at that step.

`DmocProblem(..., force_rule=...)` returns the rule's class, all of them subclasses of the one
transcription core (`dgmc_drake.optimization.transcription`); the solver harness is
`dgmc_drake.optimization.solvers`. Both are re-exported here under their old names.
"""

from dgmc_drake.optimization.galerkin import GalerkinProblem  # importing a rule's module registers it
from dgmc_drake.optimization.midpoint import MidpointProblem, NodalProblem
from dgmc_drake.optimization.solvers import (
    IPOPT_DEFAULTS,
    SNOPT_DEFAULTS,
    SOLVERS,
    SolverAborted,
    max_violation,
    options_for,
    run_solver,
    snopt_iterations,
    snopt_status,
)
from dgmc_drake.optimization.trajectory import StepMismatchError
from dgmc_drake.optimization.transcription import (
    FORCE_RULES,
    DmocProblem,
    DmocSolution,
    GuessPenetration,
    GuessPenetrationWarning,
    checked_state,
    goal_error,
    velocity_subspace_basis,
)

__all__ = [
    "DmocProblem",
    "DmocSolution",
    "MidpointProblem",
    "NodalProblem",
    "GalerkinProblem",
    "FORCE_RULES",
    "SOLVERS",
    "SNOPT_DEFAULTS",
    "IPOPT_DEFAULTS",
    "SolverAborted",
    "checked_state",
    "goal_error",
    "max_violation",
    "run_solver",
    "snopt_iterations",
    "snopt_status",
    "velocity_subspace_basis",
    "GuessPenetration",
    "GuessPenetrationWarning",
    "StepMismatchError",
    "options_for",
]
