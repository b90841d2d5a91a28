"""DMOC on a vehicle's own discrete update: x_{k+1} = vehicle.step(x_k, u_k) as the constraints.

For the nonholonomic vehicles (`Car`, `Snakeboard`), whose discrete update is their reduced LDAP
integrator of Sec. 3.4 ((3.39) with τ = exp), this is the optimal control problem of Sec. 3.5: the discrete
equations of motion enforced as equality constraints between consecutive states (multiple shooting
on the integrator), with the same one definition of the vehicle the LeafSystem steps. Any vehicle
whose `step` runs on AutoDiffXd (all of ours: they are TemplateSystems) can be posed this way.

    problem = DiscreteUpdateProblem(Car(h=0.1), N=60, start=car.initial_state(), goal_configuration=pose,
                                    goal_entries={"steering": 0.0, "wheel_rate": 0.0, "steering_rate": 0.0})
    solution = problem.solve("snopt", initial_guess=controls)

Variables: the states x_1..x_N (x_0 is the start) and the controls u_0..u_{N−1} (held over each step,
as the LeafSystem holds them). Constraints: one Python constraint per step on AutoDiffXd (the step's
Jacobian comes from the vehicle's AutoDiffXd scalar type), the goal configuration as
vee((E − E⁻¹)/2) = 0, E = g_goal⁻¹ g_N (n equations), and chosen final state entries (``goal_entries``,
{index: value}; pick independent ones — e.g. for the snakeboard the speed and the shape velocities,
since ξ = c (tan φ/l, −1, 0) has one free entry). Cost: Σ (h/2) u_kᵀWu_k.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.solvers import MathematicalProgram

from dgmc_drake import checks
from dgmc_drake.optimization.direct import DmocSolution, goal_error, run_solver
from dgmc_drake.optimization.trajectory import DiscreteTrajectory
from dgmc_drake.optimization.transcription import GuessPenetrationWarning, guess_penetration

if TYPE_CHECKING:
    from collections.abc import Mapping

    from numpy.typing import ArrayLike
    from pydrake.solvers import SolverOptions

    from dgmc_drake.vehicles import VehicleSystem


RECORD_PARTS = {
    "configuration": "configurations",
    "velocity": "velocities",
    "shape": "shape",
    "shape_velocity": "shape_velocities",
}
"""The named state parts (`VehicleSystem.state_slices`) a record holds, and their result-file keys."""


class DiscreteUpdateProblem:
    """Minimum-effort control of ``vehicle`` over N steps of its own discrete update (module docstring).

    Args:
        vehicle: a vehicle (float) whose `ToAutoDiffXd()` steps on AutoDiffXd.
        N: number of steps (≥ 2).
        start: the start state vector.
        goal_configuration: g(T) (a group element), or None.
        goal_entries: {state index or name: value} fixed at the last node; a name is a scalar entry of
            `vehicle.state_slices()`, e.g. the car's ``{"steering": 0.0, "wheel_rate": 0.0}``.
        effort_weight: W (scalar or per control), control_bounds: (lower, upper).
        state_bounds: {state index or name: (lower, upper)} on x_1..x_N, e.g. keeping the snakeboard's steering
            away from ±π/2, where its constraints degenerate (interior-point solvers need such bounds).
    """

    def __init__(
        self,
        vehicle: VehicleSystem,
        N: int,
        start: ArrayLike,
        goal_configuration: ArrayLike | None = None,
        goal_entries: Mapping[str | int, float] | None = None,
        *,
        effort_weight: ArrayLike = 1.0,
        control_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        state_bounds: Mapping[str | int, tuple[float, float]] | None = None,
    ) -> None:
        self.N = N = checks.segments(N, "N")
        self.vehicle = vehicle
        self.autodiff = vehicle.ToAutoDiffXd()
        self.start = checks.moderate(checks.vector(start, "start", vehicle.state_size).astype(float), "start")
        self.group = vehicle.group
        n = self.group.n
        self.goal_configuration = None
        if goal_configuration is not None:
            self.goal_configuration = self.group.checked_element(
                checks.moderate(goal_configuration, "goal_configuration"), "goal_configuration"
            )
        self.goal_entries = {}
        for index, value in (goal_entries or {}).items():
            if isinstance(index, str):  # a named scalar entry (`vehicle.state_index`)
                index = vehicle.state_index(index)
            if not (isinstance(index, (int, np.integer)) and 0 <= index < vehicle.state_size):
                raise ValueError(
                    f"goal_entries: index must be an integer in [0, {vehicle.state_size}) or a state name, "
                    f"got {index!r}"
                )
            if index < n * n:
                raise ValueError(f"goal_entries: index {index} is a configuration entry; use goal_configuration")
            value = float(value)
            checks.moderate(value, f"goal_entries[{index}]")
            self.goal_entries[int(index)] = value
        self.h = vehicle.h
        m = len(vehicle.control_names)
        weight = checks.nonnegative(effort_weight, "effort_weight", (m,))
        self.prog = prog = MathematicalProgram()
        self.states = prog.NewContinuousVariables(N, vehicle.state_size, "x")
        self.controls = prog.NewContinuousVariables(N, m, "u")
        if control_bounds is not None:
            lower, upper = (np.broadcast_to(np.asarray(v, dtype=float), (m,)) for v in control_bounds)
            if np.any(lower > upper):
                raise ValueError(
                    f"control_bounds: lower bound exceeds upper bound: {lower.tolist()} > {upper.tolist()}"
                )
            for row in self.controls:
                prog.AddBoundingBoxConstraint(lower, upper, row)
        for index, (lower, upper) in (state_bounds or {}).items():
            if isinstance(index, str):
                index = vehicle.state_index(index)
            if not (isinstance(index, (int, np.integer)) and 0 <= index < vehicle.state_size) or not lower <= upper:
                raise ValueError(
                    f"state_bounds: {index!r}: ({lower!r}, {upper!r}) is not an index (or name) with lower <= upper"
                )
            prog.AddBoundingBoxConstraint(float(lower), float(upper), self.states[:, index])
        size = vehicle.state_size
        for k in range(N):
            variables = np.concatenate(([self.states[k - 1]] if k else []) + [self.controls[k], self.states[k]])
            prog.AddConstraint(
                self._step_constraint(k == 0), np.zeros(size), np.zeros(size), variables
            ).evaluator().set_description(f"step {k}")
        if self.goal_configuration is not None:
            prog.AddConstraint(
                self._goal_constraint, np.zeros(self.group.dim), np.zeros(self.group.dim), self.states[-1, : n * n]
            ).evaluator().set_description("goal configuration")
        for index, value in self.goal_entries.items():
            prog.AddBoundingBoxConstraint(value, value, self.states[-1, index])
        for row in self.controls:
            prog.AddQuadraticCost(self.h * np.diag(weight), np.zeros(m), row, is_convex=True)
        self.effort_weight = weight

    def _step_constraint(self, first):
        size, m = self.vehicle.state_size, len(self.vehicle.control_names)

        def residual(z):
            u, following = z[-size - m : -size], z[-size:]
            if z.dtype != object:
                return following - self.vehicle.step(self.start if first else self._on_group(z[:size]), u)
            if first:  # the start is a constant: zero derivatives of the right length
                width = len(z[0].derivatives())
                x = np.array([AutoDiffXd(v, np.zeros(width)) for v in self.start])
            else:
                x = self._on_group(z[:size])
            return following - self.autodiff.step(x, u)

        def guarded(z):
            try:
                with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                    return residual(z)
            except (ValueError, ZeroDivisionError, FloatingPointError):
                # An iterate the step cannot take (e.g. a degenerate configuration): NaN tells the solver to
                # shorten its step, where an exception would abort the solve.
                if z.dtype == object:
                    width = len(z[0].derivatives())
                    return np.array([AutoDiffXd(np.nan, np.zeros(width)) for _ in range(size)])
                return np.full(size, np.nan)

        return guarded

    def _on_group(self, state):
        """The state with its configuration replaced by the nearest group element by Gram–Schmidt on the
        rotation block (an SE(2)/SE(3)/SO(3) configuration): the solver's iterates leave the group
        between iterations, the vehicle's step accepts only group elements. At a feasible point every
        state is the output of a step, so this changes nothing there."""
        n = self.group.n
        g = np.array(state[: n * n]).reshape(n, n)
        size = 3 if self.group.name == "SO3" else n - 1
        R = g[:size, :size]
        columns = []
        for j in range(size):
            v = R[:, j]
            for q in columns:
                v = v - (q @ v) * q
            columns.append(v / np.sqrt(v @ v))
        g[:size, :size] = np.stack(columns, -1)
        if self.group.name != "SO3":
            g[-1] = self.group.identity()[-1]
        return np.concatenate([g.ravel(), state[n * n :]])

    def _goal_constraint(self, entries):
        n = self.group.n
        return goal_error(self.group, self.goal_configuration, entries.reshape(n, n))

    def rollout(self, controls: ArrayLike) -> np.ndarray:
        """The states x_0..x_N from the start under ``controls`` (N, m): the vehicle's `simulate`."""
        return self.vehicle.simulate(self.start, controls)

    def set_initial_guess(self, controls: ArrayLike, states: ArrayLike | None = None) -> None:
        """Controls (N, m) and, by default, their rollout as the states."""
        controls = np.asarray(controls, dtype=float)
        states = self.rollout(controls) if states is None else np.asarray(states, dtype=float)
        self.prog.SetInitialGuess(self.controls, controls)
        self.prog.SetInitialGuess(self.states, states[1:])

    def solve(
        self,
        solver: str = "snopt",
        initial_guess: ArrayLike | None = None,
        solver_options: Mapping[str, Any] | SolverOptions | None = None,
        tolerance: float = 1e-6,
    ) -> DmocSolution:
        """Solves from ``initial_guess`` (controls (N, m), rolled out for the states; default zero).
        Returns a `DmocSolution` whose trajectory's g are the node configurations, xi the node body
        velocities, controls the per-step controls; ``states`` (N+1, size) is set on it too. A guess
        through obstacles of clearance constraints is reported as by `DmocProblem.solve`."""
        if initial_guess is not None or np.all(np.isnan(self.prog.initial_guess())):
            self.set_initial_guess(np.zeros(self.controls.shape) if initial_guess is None else initial_guess)
        penetration = guess_penetration(self.prog, self.prog.initial_guess())
        if penetration is not None:
            warnings.warn(penetration.message, GuessPenetrationWarning, stacklevel=2)
        result, elapsed, iterations, violation, success, status = run_solver(
            self.prog, solver, solver_options, tolerance
        )
        if penetration is not None and not success and violation > tolerance:  # an infeasible end, not a stall
            status += f"; {penetration.failure_note}"
        states = np.vstack([self.start, result.GetSolution(self.states)])
        n = self.group.n
        g = states[:, : n * n].reshape(-1, n, n)
        xi = states[:-1, n * n : n * n + self.group.dim]
        trajectory = DiscreteTrajectory(g, xi, result.GetSolution(self.controls), self.h, "held")
        return DmocSolution(
            success,
            status,
            solver,
            iterations,
            elapsed,
            float(result.get_optimal_cost()),
            violation,
            trajectory,
            result,
            guess_penetration=penetration,
            source_vehicle=self.vehicle,
            problem=self,
            states=states,
        )

    def record(self, solution: DmocSolution, program: str, states: ArrayLike | None = None) -> dict[str, Any]:
        """A solution of this problem as its result-file record (docs/results.md): ``states`` (default the
        solution's; programs pass the controls re-simulated by the vehicle, the independent re-check) split
        into the vehicle's named parts, the controls per step, the solver's figures."""
        vehicle = self.vehicle
        states = solution.states if states is None else checks.as_array(states, "states")
        if states.shape != (self.N + 1, vehicle.state_size):
            raise ValueError(f"states must have shape ({self.N + 1}, {vehicle.state_size}), got shape {states.shape}")
        record = {
            "program": program,
            "vehicle": vehicle.get_name(),
            "group": self.group.name,
            "map": vehicle.map,
            "force_rule": vehicle.force_rule,
            **solution.solver_fields(),
            "N": self.N,
            "time": self.h * np.arange(self.N + 1),
            "controls": solution.trajectory.controls,
            "min_clearance": None,
            "parameters": vehicle.parameters(),
            "scene": None,
            "control_names": list(vehicle.control_names),
        }
        slices = vehicle.state_slices()
        for part, key in RECORD_PARTS.items():
            if part in slices:
                record[key] = states[:, slices[part]]
        return record
