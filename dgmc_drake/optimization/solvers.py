"""The solver harness of every program in the toolkit: SNOPT or IPOPT with our defaults, the iteration
count read from the solver's log, and an independent re-check of every constraint at the returned point."""

from __future__ import annotations

import copy
import os
import re
import tempfile
import time as _time
from typing import TYPE_CHECKING

import numpy as np
from pydrake.solvers import CommonSolverOption, IpoptSolver, SnoptSolver, SolverOptions

from dgmc_drake import checks

if TYPE_CHECKING:
    from collections.abc import Mapping
    from typing import Any

    from numpy.typing import ArrayLike
    from pydrake.solvers import MathematicalProgram, MathematicalProgramResult

SOLVERS = ("snopt", "ipopt")

SNOPT_DEFAULTS = {"Major feasibility tolerance": 1e-9}
"""Drake's default (1e-6) leaves re-simulated endpoints ~1e-6 off; the solutions are cheap to tighten."""

IPOPT_DEFAULTS = {"spral_scaling": "none"}
"""Drake's IPOPT factorises with SPRAL, whose default matching-based scaling dominated every solve we measured;
without it the iterates are the same (measured: docs/optimization.md, "Solver defaults")."""


def options_for(solver: str, options: Mapping[str, Any] | None = None) -> SolverOptions:
    """A pydrake `SolverOptions` for "snopt" or "ipopt": our defaults (`SNOPT_DEFAULTS`,
    `IPOPT_DEFAULTS`), then ``options`` ({name: value}, overriding them)."""
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    engine = SnoptSolver if solver == "snopt" else IpoptSolver
    defaults = SNOPT_DEFAULTS if solver == "snopt" else IPOPT_DEFAULTS
    result = SolverOptions()
    for key, value in {**defaults, **(options or {})}.items():
        result.SetOption(engine.id(), key, value)
    return result


def print_progress(prog: MathematicalProgram, every_s: float = 2.0) -> None:
    """Adds a visualization callback to ``prog`` that prints, at most every ``every_s`` seconds of a solve,
    the elapsed time and the total cost at the current iterate."""
    every_s = checks.nonnegative(every_s, "every_s")
    began = [_time.perf_counter(), _time.perf_counter()]

    def callback(x):
        now = _time.perf_counter()
        if now - began[1] < every_s:
            return
        began[1] = now
        cost = float(np.sum(prog.EvalBindings(prog.GetAllCosts(), x)))
        print(f"  {now - began[0]:5.1f} s: cost {cost:.5g}", flush=True)

    prog.AddVisualizationCallback(callback, prog.decision_variables())


def run_solver(
    prog: MathematicalProgram,
    solver: str,
    solver_options: Mapping[str, Any] | SolverOptions | None = None,
    tolerance: float = 1e-6,
) -> tuple[MathematicalProgramResult, float, int, float, bool, str]:
    """Solves ``prog`` with "snopt" or "ipopt", reading the iteration count from the solver's log and
    re-checking every constraint ourselves. ``solver_options`` is a {name: value} dict (our defaults,
    then it: `options_for`) or a pydrake `SolverOptions`, used as given. Either way only output options
    are added, where absent: the log file (and IPOPT's print levels), which do not change the iterates.
    Returns (result, solve time, iterations, max violation, success, status), success meaning the
    solver's optimum *and* a violation within ``tolerance``. A solver that aborts on an exception from a
    cost or constraint raises `SolverAborted` with that message; Ctrl-C during a solve raises `KeyboardInterrupt`."""
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    engine = SnoptSolver() if solver == "snopt" else IpoptSolver()
    if not engine.available() or not engine.enabled():
        raise RuntimeError(f"{solver} is not available in this Drake build")
    if isinstance(solver_options, SolverOptions):
        options = copy.deepcopy(solver_options)
    else:
        options = options_for(solver, solver_options)
    handle, log = tempfile.mkstemp(prefix=f"dgmc-{solver}-", suffix=".log")
    os.close(handle)
    given = options.options
    if solver == "snopt":
        if "kPrintFileName" not in given.get("Drake", {}):
            options.SetOption(CommonSolverOption.kPrintFileName, log)
    else:
        own = given.get(engine.solver_id().name(), {})
        for key, value in {"output_file": log, "file_print_level": 4, "print_level": 0}.items():
            if key not in own:
                options.SetOption(engine.solver_id(), key, value)
    began = _time.perf_counter()
    try:
        try:
            result = engine.Solve(prog, None, options)
        except RuntimeError as error:
            if "KeyboardInterrupt" in str(error):  # Ctrl-C inside a cost or constraint: the user's, not the solver's
                raise KeyboardInterrupt from None
            raise SolverAborted(f"{solver} aborted: {error}") from error
        elapsed = _time.perf_counter() - began
        with open(log, errors="replace") as stream:
            iterations = _iterations(solver, stream.read())
    finally:
        os.unlink(log)
    violation = max_violation(prog, result.get_x_val())
    solver_ok, status = _status(solver, result)
    success = bool(solver_ok and violation <= tolerance)
    if solver_ok and not success:
        status += f"; rejected: constraint violation {violation:.3g} > {tolerance:g}"
    return result, elapsed, iterations, violation, success, status


class SolverAborted(RuntimeError):
    """The solver stopped with an exception from a cost or constraint (its message says which)."""


def max_violation(prog: MathematicalProgram, x: ArrayLike) -> float:
    """The largest bound violation of any constraint of ``prog`` at the decision-variable values x."""
    worst = 0.0
    for binding in prog.GetAllConstraints():
        value = np.atleast_1d(prog.EvalBinding(binding, x))
        lower, upper = binding.evaluator().lower_bound(), binding.evaluator().upper_bound()
        worst = max(worst, float(np.max(np.maximum(lower - value, value - upper), initial=0.0)))
    return worst


def snopt_status(result: MathematicalProgramResult) -> tuple[bool, str]:
    """(SNOPT reported an optimum, "SNOPT info N: meaning") for a `MathematicalProgramResult`."""
    return _status("snopt", result)


def snopt_iterations(log: str) -> int:
    """Major iterations from a SNOPT print file's text (-1 when absent)."""
    return _iterations("snopt", log)


_SNOPT_INFO = {
    1: "optimality conditions satisfied",
    2: "feasible point found",
    3: "requested accuracy could not be achieved",
    11: "infeasible linear constraints",
    12: "infeasible linear equalities",
    13: "nonlinear infeasibilities minimized",
    14: "infeasibilities minimized",
    21: "unbounded objective",
    31: "iteration limit reached",
    32: "major iteration limit reached",
    33: "the superbasics limit is too small",
    41: "current point cannot be improved",
    42: "singular basis",
    43: "cannot satisfy the general constraints",
    44: "ill-conditioned null-space basis",
}


def _status(solver, result):
    """(the solver itself reports an optimum, a status string)."""
    details = result.get_solver_details()
    if solver == "snopt":
        info = int(details.info)
        return info == 1, f"SNOPT info {info}: {_SNOPT_INFO.get(info, 'see the SNOPT manual')}"
    status = int(details.status)
    text = details.ConvertStatusToString()
    # IPOPT's "acceptable point" meets its looser acceptable tolerances (optimality 1e-6); feasibility is
    # re-checked by `solve` at our own tolerance either way.
    return text in ("Success", "Stop at acceptable point"), f"IPOPT status {status}: {text}"


def _iterations(solver, log):
    """Iterations from a solver log (SNOPT major iterations; IPOPT iterations), -1 when absent."""
    if solver == "snopt":
        found = re.findall(r"No\. of major iterations\s+(\d+)", log)
    else:
        found = re.findall(r"Number of Iterations\.*:\s*(\d+)", log)
    return int(found[-1]) if found else -1
