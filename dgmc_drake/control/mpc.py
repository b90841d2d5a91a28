"""DMOC model-predictive control: a `LeafSystem` that re-solves a short-horizon DMOC (2.16) from the measured
state every period and applies its first controls.

    tracker = Tvlqr(vehicle, start, controls, Q, R, Qf)          # the global plan, and the first fallback
    problem = DmocProblem(vehicle, H, (g0, nu0), None, effort_weight=0, control_bounds=...)
    add_clearance_constraints(problem, world, d_s, between_knots=4)   # the scene, built once
    mpc = DmocMpc(problem, tracker, period=h)

The tracking cost is the tracker's LQR cost as a function of the program's variables,

    Σ_{j=1}^{H−1} δ_jᵀ Q_{k+j} δ_j + Σ_{j=0}^{H−1} (c_j − ū_{k+j})ᵀ R (c_j − ū_{k+j}) + δ_Hᵀ S_{k+H} δ_H,

with δ_j = (P vec(ḡ_{k+j}⁻¹ g_j − I), ξ_{j−1} − ξ̄_{k+j−1}) against the tracker's nominal x̄_{k+j} =
(ḡ, ν̄) (`nominal`), ξ̄ its segment velocities τ⁻¹(ḡ_j⁻¹ ḡ_{j+1})/h, P the left inverse of the hat map,
Q_k the tracker's `weight` (a TVLQR's Q, and Q_f from its last step on, where its nominal holds still)
and S its cost-to-go (`cost_to_go`: the Riccati matrix of the TVLQR, or of the LQR at an equilibrium).
δ_g is the vehicle's `local` to first order, and linear in the program's configuration entries, so every
term is a Drake `QuadraticCost` whose coefficients are updated in place before each solve: the program is
built once. The velocity part weighs the segment velocity arriving at knot j, which agrees with the node
velocity ν_j of `local` to O(h).

Each update at t_s = t₀ + i·period (step k of the nominal):
1. `set_start` the measured state; the costs against the nominal from step k;
2. the guess: the last plan shifted by the period's p steps and extended by its last segment; the
   nominal from step k at the first solve and after a failed one;
3. solve, then check the plan: the solver's verdict and the constraint re-check (`DmocSolution.success`),
   the wall time within ``deadline``, the controls finite and within the problem's bounds, and the
   vehicle's own step from the measured state under the plan's controls landing on the plan's knots
   (1e-6 in `local`) over the period: an independent re-simulation;
4. a plan that passes is applied open loop over the period; one that fails leaves the last good plan,
   tracked by a `Tvlqr` along it (the tracker's weights) over the plan's H steps, and the tracker itself
   before any good plan and after the last one's end. The output is always clipped to the problem's
   control bounds (as they are now: `set_control_bounds` applies).

The Simulator applies a solve's first control at the instant it measured (Drake processes unrestricted
updates before the vehicle's discrete update at the same time): it does not model the computation delay.
``deadline`` is what a real-time loop would enforce: a plan that took longer is discarded as late.
Every solve is logged (`solves`): its time, status, iterations, wall time, whether it was used.
"""

import dataclasses
import time as _time
import warnings
import weakref

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from dgmc_drake import checks
from dgmc_drake.control.disturbances import step_index
from dgmc_drake.control.lqr import TangentLqr, Tvlqr, riccati_recursion
from dgmc_drake.optimization.solvers import SOLVERS
from dgmc_drake.optimization.trajectory import DiscreteTrajectory, steps_at
from dgmc_drake.optimization.transcription import GuessPenetrationWarning, free_entries

ITERATION_LIMIT_OPTION = {"snopt": "Major iterations limit", "ipopt": "max_iter"}
ITERATION_LIMIT_STATUS = ("major iteration limit reached", "Max iteration exceeded")
"""`DmocMpc(max_iterations=…)`: the solver option, and the statuses of a solve stopped by it."""

_OWNERS = weakref.WeakKeyDictionary()
"""problem → a weak reference to the `DmocMpc` whose tracking costs its program carries."""

RESIMULATION_TOLERANCE = 1e-6
"""Largest |local(step, plan knot)| of the plan check's re-simulation."""


@dataclasses.dataclass(frozen=True)
class MpcSolve:
    """One update of `DmocMpc`: ``time`` (s) and nominal ``step`` k, the solver's ``success`` and ``status``,
    ``iterations``, ``solve_time_s`` (the whole update's wall time: the estimate, costs, guess, solve, checks and a
    fallback's construction), ``cost``, ``deadline_missed``, ``used`` (the plan is applied), ``reason`` (why not,
    else "") and
    ``disturbance`` (the estimate planned with, or None)."""

    time: float
    step: int
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    cost: float
    deadline_missed: bool
    used: bool
    reason: str
    disturbance: tuple = None


@dataclasses.dataclass(frozen=True)
class _Plan:
    """A checked DMOC plan from the measured ``state`` at ``start_time``: its controls, trajectory and the
    disturbance estimate it was planned with."""

    start_time: float
    state: np.ndarray
    controls: np.ndarray
    trajectory: DiscreteTrajectory
    disturbance: np.ndarray = None


@dataclasses.dataclass(frozen=True)
class _Fallback:
    """TVLQR along a plan: u = ū_k − K_k·local(x, x̄_k) (`Tvlqr`'s law, as plain arrays: the memory is copied
    with the context)."""

    start_time: float
    states: np.ndarray
    controls: np.ndarray
    gains: np.ndarray

    def control(self, vehicle, state, t):
        N = len(self.controls)
        k = step_index(t - self.start_time, vehicle.h)
        return self.controls[min(k, N - 1)] - self.gains[min(k, N - 1)] @ vehicle.local(state, self.states[min(k, N)])


@dataclasses.dataclass(frozen=True)
class _Memory:
    """`DmocMpc`'s abstract state: the last good plan, whether the latest update produced it, the next guess
    (the latest plan's trajectory, None after a failed solve), the log and the fallback along the last plan."""

    plan: _Plan = None
    current: bool = False
    guess: DiscreteTrajectory = None
    solves: tuple = ()
    fallback: object = None
    measured: np.ndarray = None
    applied: np.ndarray = None


class DmocMpc(LeafSystem):
    """DMOC model-predictive control (module docstring).

    Args:
        problem: a `DmocProblem` of the midpoint rule at a fixed h (N = the horizon H), built once with the
            scene's constraints and bounds; `effort_weight=0` makes the tracking cost the only one. Its
            start is overwritten at each update. A newer DmocMpc on the same problem replaces this one's
            tracking costs with its own (this one then refuses to solve): one controller per program at a
            time, e.g. one per simulated flight.
        tracker: a `Tvlqr` (the global plan) or a `TangentLqr` (an equilibrium: the goal) of the vehicle at
            the problem's h: the nominal, the weights Q and R, the terminal S, and the fallback.
        period: s between solves, a multiple p·h of the step with 1 ≤ p ≤ H (default h).
        deadline: s of wall time a solve may take before its plan is discarded as late (default None: no
            deadline).
        solver, solver_options: as `DmocProblem.solve`; ``tolerance`` its constraint re-check (default 1e-6).
        max_iterations: the solver's iteration limit (default none); a plan stopped there is used when every
            constraint holds within ``tolerance`` (SNOPT's iterates rarely do before convergence: the limit
            mostly caps a solve's time).
        start_time: t₀ of the first solve (default the tracker's).
        estimate_disturbance: offset-free MPC (default False). Each update estimates the world-frame force
            f̂ that took the vehicle from its last measured state under the applied control to the new one
            (one Gauss–Newton step on the vehicle's own step with `world_force_model`, its Jacobian by
            differences), and plans with it held constant over the horizon: the problem's vehicle's wind is
            set to its own wind plus f̂ (`set_wind`). Give the problem a vehicle object of its own, not the
            plant's. Needs period = h.

    Ports: ``state`` (input, the vehicle's state) and ``control`` (output), as `Tvlqr`'s.
    """

    def __init__(
        self,
        problem,
        tracker,
        period=None,
        deadline=None,
        solver="snopt",
        solver_options=None,
        start_time=None,
        max_iterations=None,
        tolerance=1e-6,
        estimate_disturbance=False,
    ):
        LeafSystem.__init__(self)
        if problem.force_rule != "midpoint" or problem.free_time:
            raise ValueError(
                f"DmocMpc takes a midpoint-rule problem at a fixed h, got force_rule={problem.force_rule!r}"
                f"{' with a free final time' if problem.free_time else ''}"
            )
        if not isinstance(tracker, (Tvlqr, TangentLqr)):
            raise TypeError(f"tracker must be a Tvlqr or a TangentLqr, got {type(tracker).__name__}")
        self.vehicle, self.problem, self.tracker = problem.vehicle, problem, tracker
        self.h, self.H = float(problem.h), problem.N
        for name, vehicle in (("tracker's", tracker.vehicle), ("problem's", problem.vehicle)):
            if not steps_at(vehicle, self.h):
                raise ValueError(f"the {name} vehicle steps at h = {vehicle.h!r} s, the problem at h = {self.h!r} s")
        if tuple(tracker.vehicle.control_names) != tuple(problem.vehicle.control_names):
            raise ValueError(
                f"the tracker's controls {tuple(tracker.vehicle.control_names)} are not the problem's "
                f"{tuple(problem.vehicle.control_names)}"
            )
        if problem.group.name != tracker.vehicle.group.name or problem.map != tracker.vehicle.map:
            raise ValueError(
                f"the problem ({problem.group.name}, {problem.map}) and the tracker's vehicle "
                f"({tracker.vehicle.group.name}, {tracker.vehicle.map}) differ"
            )
        period = self.h if period is None else checks.positive(period, "period")
        self.steps_per_period = p = int(round(period / self.h))
        if not (1 <= p <= self.H and abs(p * self.h - period) <= 1e-9 * max(period, 1.0)):
            raise ValueError(
                f"period must be a multiple p·h of the step h = {self.h:g} s with 1 ≤ p ≤ H = {self.H}, got {period!r}"
            )
        self.period = p * self.h
        self.deadline = None if deadline is None else checks.positive(deadline, "deadline")
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        if max_iterations is not None:
            max_iterations = checks.positive_integer(max_iterations, "max_iterations")
        self.tolerance = checks.positive(tolerance, "tolerance")
        if solver_options is not None and not isinstance(solver_options, dict):
            raise ValueError(
                f"solver_options must be a dict of solver options or None, got {type(solver_options).__name__}"
            )
        self.max_iterations = max_iterations
        limit = {} if max_iterations is None else {ITERATION_LIMIT_OPTION[solver]: max_iterations}
        self.solver, self.solver_options = solver, {**limit, **(solver_options or {})}
        self.estimate_disturbance = bool(estimate_disturbance)
        if self.estimate_disturbance:
            if getattr(self.vehicle, "wind_description", None) is None:
                raise ValueError(
                    f"estimate_disturbance needs a vehicle with a wind and a disturbance input (the helicopter, "
                    f"the boat), got {self.vehicle.get_name()!r}"
                )
            if p != 1:
                raise ValueError(
                    f"estimate_disturbance needs period = h (one step between measurements), got {self.period:g} s"
                )
        self.start_time = tracker.start_time if start_time is None else checks.finite(start_time, "start_time")
        offset = (self.start_time - tracker.start_time) / self.h
        if abs(offset - round(offset)) > 1e-6:
            raise ValueError(
                f"start_time must be the tracker's start plus a whole number of steps h = {self.h:g} s, "
                f"got {self.start_time!r} (the tracker starts at {tracker.start_time!r})"
            )
        if self.start_time < 0:
            raise ValueError(f"start_time must be ≥ 0 (a Drake periodic event's offset), got {start_time!r}")
        k = self.vehicle.group.dim
        hat = np.array([self.vehicle.group.hat(e).ravel() for e in np.eye(k)]).T
        self._hat_inverse = np.linalg.pinv(hat)  # δ = P vec(X) for X in the algebra
        n = self.vehicle.group.n
        mask = free_entries(self.vehicle.group).ravel()
        self._select = np.eye(n * n)[:, np.flatnonzero(mask)]
        self._fixed = np.where(mask, 0.0, np.eye(n).ravel())
        previous = _OWNERS.get(problem)
        previous = None if previous is None else previous()
        if previous is not None:  # one tracking cost per program: the earlier controller's goes
            for binding in previous._knot_costs + previous._control_costs:
                problem.prog.RemoveCost(binding)
            if previous.estimate_disturbance:  # its estimate leaves the model
                problem.vehicle.set_wind(previous.base_wind)
            previous._superseded = True
        _OWNERS[problem] = weakref.ref(self)
        self._superseded = False
        self.base_wind = np.array(self.vehicle.wind, dtype=float) if self.estimate_disturbance else None
        # one small cost per knot and per control: the solver's gradients come through AutoDiffXd over each binding's
        # own variables, so one block-diagonal cost over all of them evaluates slower (measured)
        problem_vars = [(problem.variables("g", j), problem.velocity(j - 1)) for j in range(1, self.H + 1)]
        self._knot_costs = [
            problem.prog.AddQuadraticCost(
                np.eye(len(g) + k), np.zeros(len(g) + k), 0.0, np.concatenate([g, xi]), is_convex=True
            )
            for g, xi in problem_vars
        ]
        m = problem.control_size
        self._control_costs = [
            problem.prog.AddQuadraticCost(np.eye(m), np.zeros(m), 0.0, problem.control(j), is_convex=True)
            for j in range(self.H)
        ]
        self._memory_index = self.DeclareAbstractState(AbstractValue.Make(_Memory()))
        self.DeclareVectorInputPort("state", self.vehicle.state_size)
        self.DeclareVectorOutputPort(
            "control", m, self._calc_control, prerequisites_of_calc={self.all_sources_ticket()}
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, self.start_time, self._update)

    # ------------------------------------------------------------------ the nominal and the costs
    def _segment_velocity(self, k):
        """ξ̄_k = τ⁻¹(ḡ_k⁻¹ ḡ_{k+1})/h of the nominal."""
        here, following = self.tracker.nominal(k)[0], self.tracker.nominal(k + 1)[0]
        return self.vehicle.local(following, here)[: self.vehicle.group.dim] / self.h

    def _knot_terms(self, reference, velocity):
        """(L, l): δ = L z − l for z = (g_j's free entries, ξ_{j−1}) against ḡ = reference's configuration."""
        g_inverse = self.vehicle.group.inverse(self.vehicle.configuration(reference))
        n, k = self.vehicle.group.n, self.vehicle.group.dim
        K = np.kron(g_inverse, np.eye(n))  # vec(ḡ⁻¹ G) = K vec(G), row-major
        L_g = self._hat_inverse @ K @ self._select
        l_g = -self._hat_inverse @ (K @ self._fixed - np.eye(n).ravel())
        L = np.block([[L_g, np.zeros((k, k))], [np.zeros((k, L_g.shape[1])), np.eye(k)]])
        return L, np.concatenate([l_g, velocity])

    def update_costs(self, k):
        """Points the tracking costs at the nominal from step k (module docstring)."""
        R = self.tracker.R
        for j, cost in enumerate(self._knot_costs, start=1):
            W = self.tracker.cost_to_go(k + self.H) if j == self.H else self.tracker.weight(k + j)
            L, l = self._knot_terms(self.tracker.nominal(k + j)[0], self._segment_velocity(k + j - 1))
            cost.evaluator().UpdateCoefficients(2 * L.T @ W @ L, -2 * L.T @ W @ l, float(l @ W @ l), True)
        for j, cost in enumerate(self._control_costs):
            u = self.tracker.nominal(k + j)[1]
            cost.evaluator().UpdateCoefficients(2 * R, -2 * R @ u, float(u @ R @ u), True)

    # ------------------------------------------------------------------ guesses
    def _nominal_guess(self, state, k):
        g = [self.vehicle.configuration(state)] + [
            self.vehicle.configuration(self.tracker.nominal(k + j)[0]) for j in range(1, self.H + 1)
        ]
        xi = [self._segment_velocity(k + j) for j in range(self.H)]
        controls = [self.tracker.nominal(k + j)[1] for j in range(self.H)]
        return DiscreteTrajectory(np.array(g), np.array(xi), np.array(controls), self.h, "midpoint")

    def _shifted_guess(self, trajectory, state):
        """The last solution shifted by the period's p steps, extended by repeating its last segment."""
        p, tau = self.steps_per_period, self.problem.maps.tau
        g, xi, controls = list(trajectory.g[p:]), list(trajectory.xi[p:]), list(trajectory.controls[p:])
        for _ in range(p):
            g.append(g[-1] @ tau(self.h * trajectory.xi[-1]))
            xi.append(trajectory.xi[-1])
            controls.append(trajectory.controls[-1])
        g[0] = self.vehicle.configuration(state)
        return DiscreteTrajectory(np.array(g), np.array(xi), np.array(controls), self.h, "midpoint")

    # ------------------------------------------------------------------ the update
    def estimate(self, previous, control, state):
        """f̂: the world-frame force (the ``disturbance`` input's units) under which the vehicle's step from
        ``previous`` under ``control`` lands on ``state``, to first order, against the vehicle's own wind."""
        if not self.estimate_disturbance:
            raise ValueError("estimate: this controller was built with estimate_disturbance=False")
        self.vehicle.set_wind(self.base_wind)
        predicted = self.vehicle.step(previous, control)
        size, epsilon = self.vehicle.disturbance_size, 1e-3
        J = (
            np.array(
                [
                    self.vehicle.local(
                        self.vehicle.step(previous, control, self.vehicle.world_force_model(epsilon * e)), predicted
                    )
                    for e in np.eye(size)
                ]
            ).T
            / epsilon
        )
        return np.linalg.lstsq(J, self.vehicle.local(state, predicted), rcond=None)[0]

    def plan_from(self, state, t, guess=None, disturbance=None):
        """One solve from ``state`` at time t, from ``guess`` (the last plan's trajectory, shifted here; None: the
        nominal): (`MpcSolve`, the checked `_Plan` or None, the solution's trajectory or None). The update's
        work, callable outside a Simulator."""
        if self._superseded:
            raise RuntimeError(
                "this DmocMpc's problem has been taken over by a newer DmocMpc (one tracking cost per program): "
                "use the newer one, or give each controller its own DmocProblem"
            )
        began = _time.perf_counter()
        state = self.vehicle.checked_state(state, "measured state")
        t = checks.finite(t, "t")
        if disturbance is not None:
            if not self.estimate_disturbance:
                raise ValueError("disturbance: this controller was built with estimate_disturbance=False")
            disturbance = np.asarray(disturbance, dtype=float)
            if disturbance.shape != (self.vehicle.disturbance_size,) or not np.all(np.isfinite(disturbance)):
                raise ValueError(
                    f"disturbance must be a finite {self.vehicle.disturbance_size}-vector, "
                    f"got shape {disturbance.shape}"
                )
        k = step_index(t - self.tracker.start_time, self.h)
        if self.estimate_disturbance:
            self.vehicle.set_wind(self.base_wind + (0.0 if disturbance is None else np.asarray(disturbance, float)))
        self.problem.set_start((self.vehicle.configuration(state), self.vehicle.velocity(state)))
        self.update_costs(k)
        guess = self._nominal_guess(state, k) if guess is None else self._shifted_guess(guess, state)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GuessPenetrationWarning)  # the log carries the outcome
            solution = self.problem.solve(
                self.solver, initial_guess=guess, solver_options=self.solver_options, tolerance=self.tolerance
            )
        trajectory = solution.trajectory if np.all(np.isfinite(solution.trajectory.controls)) else None
        feasible = (
            self.max_iterations is not None
            and solution.max_constraint_violation <= self.tolerance
            and any(text in solution.status for text in ITERATION_LIMIT_STATUS)
        )
        plan, reason = None, "" if solution.success or feasible else f"solve failed: {solution.status}"
        if not reason:
            plan, reason = self._checked_plan(state, t, solution.trajectory, disturbance)
        elapsed = _time.perf_counter() - began  # the plan is ready (or refused) now
        late = self.deadline is not None and elapsed > self.deadline
        if plan is not None and late:
            plan, reason = None, f"late: {elapsed:.3g} s > deadline {self.deadline:g} s"
        entry = MpcSolve(
            float(t),
            k,
            solution.success,
            solution.status,
            solution.iterations,
            elapsed,
            solution.cost,
            late,
            plan is not None,
            reason,
            None if disturbance is None else tuple(map(float, disturbance)),
        )
        return entry, plan, trajectory

    def _checked_plan(self, state, t, trajectory, disturbance=None):
        """(`_Plan`, "") if the plan's controls are finite and within bounds and the vehicle's own step lands on
        its knots over the period; (None, why) otherwise."""
        controls, (lower, upper) = trajectory.controls, self.problem.control_bounds
        slack = [1e-6 * (1 + np.where(np.isfinite(b), np.abs(b), 0.0)) for b in (lower, upper)]
        if (
            not np.all(np.isfinite(controls))
            or np.any(controls < lower - slack[0])
            or np.any(controls > upper + slack[1])
        ):
            return None, "the plan's controls are not finite or leave the bounds"
        controls = np.clip(controls, lower, upper)
        x, k = state, self.vehicle.group.dim
        for j in range(self.steps_per_period):
            x = self.vehicle.step(x, controls[j])
            planned = np.concatenate([trajectory.g[j + 1].ravel(), x[-k:]])
            error = np.abs(self.vehicle.local(planned, x)[:k]).max()
            if not error <= RESIMULATION_TOLERANCE:
                return None, f"re-simulation: the vehicle's step is {error:.3g} from the plan's knot {j + 1}"
        return _Plan(float(t), state, controls, trajectory, disturbance), ""

    def _fallback(self, plan):
        """TVLQR along ``plan`` with the tracker's weights, ending on its cost-to-go at the plan's end."""
        if self.estimate_disturbance:  # the model the plan was made with
            self.vehicle.set_wind(self.base_wind + (0.0 if plan.disturbance is None else plan.disturbance))
        states = self.vehicle.simulate(plan.state, plan.controls)
        linearizations = [self.vehicle.linearize(x, u) for x, u in zip(states[:-1], plan.controls)]
        end = step_index(plan.start_time - self.tracker.start_time, self.h) + self.H
        gains, _ = riccati_recursion(linearizations, self.tracker.Q, self.tracker.R, self.tracker.cost_to_go(end))
        return _Fallback(plan.start_time, states, plan.controls, gains)

    def _update(self, context, state):
        memory = context.get_abstract_state(self._memory_index).get_value()
        x, t = self.get_input_port(0).Eval(context), context.get_time()
        disturbance, began = None, _time.perf_counter()
        if self.estimate_disturbance and memory.measured is not None:
            disturbance = self.estimate(
                memory.measured, memory.applied, self.vehicle.checked_state(x, "measured state")
            )
        estimating = _time.perf_counter() - began
        entry, plan, trajectory = self.plan_from(x, t, memory.guess, disturbance)
        if estimating:  # the estimate is part of the update's work
            entry = dataclasses.replace(entry, solve_time_s=entry.solve_time_s + estimating)
        if plan is not None:
            memory = _Memory(plan, True, trajectory, memory.solves + (entry,), None)
        else:
            fallback = memory.fallback
            if memory.plan is not None and fallback is None:
                building = _time.perf_counter()
                fallback = self._fallback(memory.plan)
                entry = dataclasses.replace(entry, solve_time_s=entry.solve_time_s + _time.perf_counter() - building)
            memory = _Memory(memory.plan, False, None, memory.solves + (entry,), fallback)
        memory = dataclasses.replace(memory, measured=np.array(x, dtype=float), applied=self.control(memory, x, t))
        state.get_mutable_abstract_state(self._memory_index).set_value(memory)

    # ------------------------------------------------------------------ the output
    def control(self, memory, state, t):
        """The control at time t from the update's memory: the current plan's, or the fallback's."""
        state = self.vehicle.checked_state(state, "state")
        if memory.current:
            plan = memory.plan
            u = plan.controls[min(step_index(t - plan.start_time, self.h), self.H - 1)]
        elif memory.fallback is not None and step_index(t - memory.fallback.start_time, self.h) < self.H:
            u = memory.fallback.control(self.vehicle, state, t)
        else:
            u = self.tracker.control(state, t)
        lower, upper = self.problem.control_bounds
        return np.clip(u, lower, upper)

    def solves(self, context):
        """The `MpcSolve` of every update so far, in order (from a context of this system)."""
        return context.get_abstract_state(self._memory_index).get_value().solves

    def plan(self, context):
        """The last good plan's `DiscreteTrajectory` (None before any), from a context of this system."""
        plan = context.get_abstract_state(self._memory_index).get_value().plan
        return None if plan is None else plan.trajectory

    def _calc_control(self, context, output):
        memory = context.get_abstract_state(self._memory_index).get_value()
        output.SetFromVector(self.control(memory, self.get_input_port(0).Eval(context), context.get_time()))
