"""The embedding method (thesis (5.1)) with an adaptive step in λ.

    chain = embed(solve, start=1.0, end=0.0)

``solve(λ, warm)`` solves the deformed problem at λ from ``warm`` (the solution of the last accepted
stage, or None at the first) and returns a `StageOutcome`. λ runs from ``start`` to ``end``; after a
failed stage the step is halved and the stage retried from the last accepted solution; after a quick
success (no more than ``quick_iterations``) the step grows by ``grow``. When the step falls below
``min_step``, the end is tried once more, from the last accepted solution (``jump``: a stage of kind
"jump"); if that fails too, the chain ends with `HomotopyFailure`, which carries every stage so far.
A step that collapses marks a fold: the branch of stage optima the chain follows ends there, so no
nearer λ can be reached from it, but the end problem may still be solved from the closest point the
chain came to. Every attempt, failed or not, is
recorded as a `Stage` (λ, success, iterations, solve time, status, the solution) so a test can inspect
the chain and a tutorial can replay the deformation.

Two options make a chain that never loses to the direct solve and does no work the deformation does not
need:

- ``direct_first``: the undeformed problem (λ = end) is tried first, from the initial guess; the
  embedding runs only when it fails. The chain then holds that one stage.
- ``feasible(λ, warm)``: for deformations whose feasible sets are nested (each stage's inside the one
  before, as obstacles growing about an interior point) and whose cost does not change with λ: when the
  last accepted solution is feasible at the next λ it is that stage's optimum too (a local minimum over
  a set stays one over any subset that holds it), so the stage is accepted without a solve. A kept
  stage leaves the warm solution as it was, so a target that failed from it is not tried from it again
  (it would start from the same point, or from a secant through two copies of it): the step halves
  instead.
"""

import time
from dataclasses import dataclass, field

import numpy as np


@dataclass
class StageOutcome:
    """What a stage solve returns: success, the solution (anything), iterations and a status line."""

    success: bool
    solution: object
    iterations: int = -1
    status: str = ""


@dataclass
class Stage:
    """One attempted stage of a chain."""

    lam: float
    success: bool
    iterations: int
    solve_time_s: float
    status: str
    solution: object = field(repr=False, default=None)
    kind: str = "solve"
    """How the stage was decided: "direct" (the undeformed problem from the initial guess, before the
    embedding), "solve" (a stage of the embedding), "kept" (the last solution, feasible here) or "jump"
    (the undeformed problem from the last accepted solution, once the step collapsed)."""

    def record(self):
        """The stage in a result file: λ, verdict, iterations, solve time, status and kind."""
        return {
            "lambda": self.lam,
            "success": self.success,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
            "status": self.status,
            "kind": self.kind,
        }


@dataclass
class Chain:
    """A finished continuation: the stages in order (failed attempts included) and the final solution."""

    stages: list
    solution: object

    @property
    def accepted(self):
        """The successful stages, λ decreasing."""
        return [s for s in self.stages if s.success]

    @property
    def solve_time_s(self):
        return sum(s.solve_time_s for s in self.stages)

    @property
    def iterations(self):
        return sum(max(s.iterations, 0) for s in self.stages)


class HomotopyFailure(RuntimeError):
    """The step in λ fell below its floor; ``stages`` holds the chain so far."""

    def __init__(self, message, stages):
        super().__init__(message)
        self.stages = stages


def embed(
    solve,
    start=1.0,
    end=0.0,
    step=0.25,
    min_step=1e-3,
    grow=1.5,
    quick_iterations=None,
    max_stages=200,
    progress=None,
    direct_first=False,
    feasible=None,
    jump=True,
):
    """Runs the embedding from λ = start to λ = end (either direction) and returns a `Chain`.

    Args:
        solve: (λ, warm) ↦ `StageOutcome`; warm is the last accepted solution (None at the first stage).
        step: the first step |Δλ| (> 0). min_step: the floor below which the chain fails.
        grow: step factor after a quick success (≥ 1). quick_iterations: a success with no more
            iterations than this is quick (default: every success is).
        max_stages: a cap on attempted stages (the chain fails beyond it).
        progress: optional callable(stage) after every attempt (for logs).
        direct_first: solve λ = end from None first, and embed only if that fails (module docstring).
        feasible: optional (λ, warm) ↦ bool for nested deformations: a stage whose warm start it accepts is
            kept without a solve (module docstring).
        jump: when the step collapses, try the end from the last accepted solution before failing
            (unless it has failed from that solution already).
    """
    for name, value in (("step", step), ("min_step", min_step)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")
    for name, value in (("start", start), ("end", end)):
        if not np.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if not grow >= 1:
        raise ValueError(f"grow must be at least 1, got {grow!r}")
    direction = -1.0 if end < start else 1.0
    stages, warm, lam = [], None, float(start)
    if direct_first:
        outcome = _attempt(solve, float(end), None, stages, progress, kind="direct")
        if outcome.success:
            return Chain(stages, outcome.solution)
    outcome = _attempt(solve, lam, warm, stages, progress)
    if not outcome.success:
        raise HomotopyFailure(f"the first stage (λ = {lam:g}) failed: {outcome.status}", stages)
    warm = outcome.solution
    failed = set()  # the targets that failed from the present warm solution: not tried from it again
    while lam != end:
        if len(stages) >= max_stages:
            raise HomotopyFailure(f"gave up after {max_stages} stages at λ = {lam:g}", stages)
        step = min(step, abs(end - lam))  # the last step lands on the end; a failure halves from there
        target = float(end) if step == abs(end - lam) else lam + direction * step
        if target not in failed:
            checked = 0.0  # the time of a keep check that failed, charged to the solve that follows it
            if feasible is not None:
                kept, checked = _keep(feasible, target, warm, stages, progress)
                if kept:
                    lam, step = target, step * grow
                    continue
            outcome = _attempt(solve, target, warm, stages, progress, checked=checked)
            if outcome.success:
                lam, warm = target, outcome.solution
                failed.clear()
                if quick_iterations is None or 0 <= outcome.iterations <= quick_iterations:
                    step *= grow
                continue
            failed.add(target)
        step /= 2
        if step < min_step:
            if jump and float(end) not in failed:
                jumped = _attempt(solve, float(end), warm, stages, progress, kind="jump")
                if jumped.success:
                    return Chain(stages, jumped.solution)
            raise HomotopyFailure(
                f"step in λ fell below {min_step:g} at λ = {lam:g} (stage λ = {target:g}: {outcome.status})", stages
            )
    return Chain(stages, warm)


def _keep(feasible, lam, warm, stages, progress):
    """Accepts the last solution as the stage at λ when it is feasible there (a nested deformation):
    (kept, seconds the check took)."""
    began = time.perf_counter()
    if not feasible(lam, warm):
        return False, time.perf_counter() - began
    stage = Stage(
        lam, True, 0, time.perf_counter() - began, "the last solution is feasible here: kept", warm, kind="kept"
    )
    _record(stage, stages, progress)
    return True, stage.solve_time_s


def _attempt(solve, lam, warm, stages, progress, kind="solve", checked=0.0):
    began = time.perf_counter()
    outcome = solve(lam, warm)
    if not isinstance(outcome, StageOutcome):
        raise TypeError(f"solve must return a StageOutcome, got {type(outcome).__name__}")
    stage = Stage(
        lam,
        bool(outcome.success),
        int(outcome.iterations),
        checked + time.perf_counter() - began,
        outcome.status,
        outcome.solution,
        kind=kind,
    )
    _record(stage, stages, progress)
    return outcome


def _record(stage, stages, progress):
    """Appends an attempted stage to the chain and reports it."""
    stages.append(stage)
    if progress is not None:
        progress(stage)
