"""DMOC: the direct discrete optimal control problem (2.16) as a Drake `MathematicalProgram`.

    problem = DmocProblem(vehicle, N, start=(g0, xi0), goal=(gT, xiT))
    problem.prog                        # add your own costs and constraints here
    solution = problem.solve("snopt")   # or "ipopt"

Formulation (lifted: the configurations stay variables, as in (2.16)):

- Variables: segment velocities ξ_0..ξ_{N−1}; per segment the vehicle's control vector c_k = (u_k, φ_k)
  (inputs u and control parameters φ, Sec. 2.7); the non-constant entries of g_1..g_N (g_0 is the
  start); and the time step h when the final time is free (``duration=(T_min, T_max)``).
- Reconstruction: g_{k+1} = g_k τ(h ξ_k), entrywise.
- Discrete Euler–Poincaré at every node k = 0..N (2.7, with the boundary momenta (2.11)–(2.12)):
  μ⁻_k = μ⁺_{k−1}, where μ⁻_k = (dτ⁻¹_{hξ_k})ᵀ𝕀ξ_k − (h/2)F_k, μ⁺_k = (dτ⁻¹_{−hξ_k})ᵀ𝕀ξ_k + (h/2)F_k,
  μ⁺_{−1} = 𝕀ξ(0) and μ⁻_N = 𝕀ξ(T). The node-N equation is dropped when the goal velocity is free.
- Goal configuration: the n equations vee((E − E⁻¹)/2) = 0 for E = g_goal⁻¹ g_N (zero exactly at
  E = I near the guess; (2.16)'s τ⁻¹(E) = 0 says the same to first order), dropped when free.
- Bounds on ξ, c and h; costs: control effort Σ (h/2) u_kᵀ W u_k over the inputs (not the
  control parameters), time N h with a weight, and `add_running_cost` for your own.

Force rule ("force_rule": "midpoint"). The thesis' midpoint rule writes the segment force as the mean of
nodal forces, ½(f_k + f_{k+1}); that map from N+1 nodal forces to N segment forces has a kernel (the
alternating mode f_k = (−1)^k c), so nodal forces are not unique. We therefore parametrise by the
segment forces themselves: F_k = F(g_k τ(hξ_k/2), ξ_k, c_k), the vehicle's own `body_force` at the
segment midpoint, split f⁻_k = f⁺_k = (h/2)F_k. This is exactly `LieGroupIntegrator`'s rule, so the
vehicle's integrator re-simulates a solution from its controls (held per segment) to rounding — the
independent check the tests make. With N+1 node equations and N segment forces the problem is
well-posed and LICQ holds.

Force rule "nodal" (the thesis' (2.39), the rule of the indirect method's Prop. 2–3): controls c_0..c_N
at the nodes, node k receiving the impulse h F(g_k, c_k):
(dτ⁻¹_{hξ_k})ᵀ𝕀ξ_k − (dτ⁻¹_{−hξ_{k−1}})ᵀ𝕀ξ_{k−1} = h F(g_k, c_k), with the boundary momenta at the ends,
and effort Σ_{k=0}^{N} (h/2) u_kᵀWu_k. A node has no one velocity, so this rule refuses vehicles whose
forces depend on it (the boat's damping). `DiscreteTrajectory.resimulate` replays both rules.

Force rule "galerkin" (`dgmc_drake.mechanics.galerkin`): the s-stage Galerkin discrete Lagrangian
(``stages=s``, default 3), of order 2s where the two rules above are of order 2. Controls c_0..c_N at
the nodes with a first-order hold between them (the continuous signal is their linear interpolation,
`DiscreteTrajectory.controls_piecewise`); per segment the s − 1 internal node vectors β_j (variables
``problem.internal``) with their s − 1 internal equations, and the node equations μ⁻_k = μ⁺_{k−1} of
that module, with the node momenta m_0..m_N as variables (``problem.node_momenta``) so that each
segment is one constraint. Its Jacobian is taken by complex steps for τ = cay (all maps rational) and
on AutoDiffXd for exp; symbolic expressions of these terms grow too large to be fast. Effort is the
exact integral ½∫uᵀWu dt of the hold, Σ (h/6)(u_kᵀWu_k + u_kᵀWu_{k+1} + u_{k+1}ᵀWu_{k+1}).
Re-simulated on the continuous vehicle, the controls of a solution reach the goal to O(h^{2s}) (the
so3-monte-carlo bench measures it against DirectCollocation). Not with a velocity_subspace.

Evaluation (midpoint and nodal rules): with τ = cay every map is rational, so the constraints are
symbolic expressions evaluated by Drake in C++ (the fastest pattern measured, DESIGN.md); with τ = exp
(transcendental with small-angle branches) they are Python constraints on AutoDiffXd, one per node or segment so the sparsity stays
small.
"""

import os
import tempfile
import time as _time
from dataclasses import dataclass, field

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import eq
from pydrake.solvers import CommonSolverOption, IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from dgmc_drake.lie import _checks
from dgmc_drake.mechanics.galerkin import GalerkinScheme, hold_force, segment_terms, segment_terms_batch
from dgmc_drake.optimization.trajectory import DiscreteTrajectory, straight_internal

FORCE_RULES = ("midpoint", "nodal", "galerkin")
SOLVERS = ("snopt", "ipopt")


def _subspace(basis, dim):
    """(orthonormal basis of 𝔥 (k, m), of 𝔥⊥ (k, k−m)) from the columns of ``basis``, or (None, None)."""
    if basis is None:
        return None, None
    basis = np.asarray(basis, dtype=float)
    if basis.ndim != 2 or basis.shape[0] != dim or not 0 < basis.shape[1] < dim or not np.all(np.isfinite(basis)):
        raise ValueError(f"velocity_subspace must be a finite ({dim}, m) matrix with 0 < m < {dim}, got shape {basis.shape}")
    Q, R = np.linalg.qr(basis, mode="complete")
    m = basis.shape[1]
    if np.abs(np.diag(R)[:m]).min() < 1e-9 * max(1.0, np.abs(basis).max()):
        raise ValueError(f"velocity_subspace: the columns must be linearly independent, got {basis.tolist()}")
    return Q[:, :m], Q[:, m:]


def _free_entries(group):
    """Mask of the entries of a group element that vary (not the constant last row of SE(n))."""
    samples = group.exp(np.random.default_rng(7).normal(size=(4, group.dim)))
    return np.any(np.abs(samples - group.identity()) > 1e-9, axis=0)


def _bounds(value, size, name, default):
    """(lower, upper) arrays of length `size` from None, a pair of scalars or a pair of arrays."""
    if value is None:
        return np.full(size, -default), np.full(size, default)
    try:
        lower, upper = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (lower, upper) pair, got {value!r}") from None
    lower = np.broadcast_to(np.asarray(lower, dtype=float), (size,)).copy()
    upper = np.broadcast_to(np.asarray(upper, dtype=float), (size,)).copy()
    if np.any(np.isnan(lower)) or np.any(np.isnan(upper)):
        raise ValueError(f"{name} must not contain NaN, got {value!r}")
    return lower, upper


def goal_error(group, goal, g):
    """vee((E − E⁻¹)/2) with E = goal⁻¹ g: n equations, zero at g = goal (and only at rotations by π
    otherwise, far from any guess); any scalar type."""
    E = group._inverse(goal) @ g
    return group._vee((E - group._inverse(E)) / 2)


def checked_state(group, state, name, allow_free):
    """(g, ξ) of floats from a (configuration, velocity) pair, either None where ``allow_free``; a
    `ValueError` naming ``name`` otherwise."""
    try:
        g, xi = state
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (configuration, velocity) pair, got {state!r}") from None
    if (g is None or xi is None) and not allow_free:
        raise ValueError(f"{name} must fix both the configuration and the velocity")
    if g is not None:
        g = group.checked_element(g, f"{name} configuration")
        _checks.float_only(g, f"{name} configuration", "DMOC")
        if g.ndim != 2:
            raise ValueError(f"{name} configuration must be one group element, got shape {g.shape}")
    if xi is not None:
        xi = group.checked_algebra(xi, f"{name} velocity")
        _checks.float_only(xi, f"{name} velocity", "DMOC")
        if xi.ndim != 1:
            raise ValueError(f"{name} velocity must be one vector of shape ({group.dim},), got shape {xi.shape}")
    return g, xi


@dataclass
class DmocSolution:
    """What `DmocProblem.solve` returns.

    ``success`` is the solver's own verdict (SNOPT info 1; IPOPT success or stop at an acceptable point)
    *and* our re-check:
    the largest violation of any constraint of the program, evaluated on the returned point, is within
    ``tolerance``. ``iterations`` are major iterations (SNOPT) or iterations (IPOPT), parsed from the
    solver's log.
    """

    success: bool
    status: str
    solver: str
    iterations: int
    solve_time_s: float
    cost: float
    max_constraint_violation: float
    trajectory: DiscreteTrajectory
    result: object = field(repr=False)


class DmocProblem:
    """The direct DMOC problem for a Lie-group vehicle (`RigidBody`, `Boat`, `Helicopter`, `PointMass`).

    Args:
        vehicle: the vehicle; its group, inertia, map (τ) and `body_force` define the discrete dynamics.
        N: number of segments (≥ 2).
        start: (g(0), ξ(0)), fixed. A configuration is an (n, n) group element.
        goal: (g(T), ξ(T)); either entry may be None (free), or goal=None for both free.
        h: fixed time step (default ``vehicle.h``); or give ``duration``.
        duration: a fixed final time T (h = T/N), or a pair (T_min, T_max) for a free final time.
        effort_weight: W, a scalar or a vector over the inputs (default 1); 0 drops the effort cost.
        time_weight: weight on the final time N h (default 0).
        velocity_bounds, control_bounds: (lower, upper), scalars or vectors (±inf allowed).
        force_rule: "midpoint", "nodal" or "galerkin" (see the module docstring).
        stages: the Galerkin rule's s (order 2s; default 3); only with force_rule="galerkin".
        velocity_subspace: a (k, m) matrix whose columns span 𝔥 ⊂ 𝔤 (m < k): the sub-Riemannian problem
            of Sec. 2.8, ξ_k ∈ 𝔥. Its momenta are μ = P𝕀ξ with P the orthogonal projection onto 𝔥
            (2.50), the node equations hold along 𝔥 only (2.48), and force components along 𝔥⊥ are
            taken up by the constraint reactions. `replay` re-simulates such a solution.
    """

    def __init__(self, vehicle, N, start, goal=None, *, h=None, duration=None, effort_weight=1.0, time_weight=0.0,
                 velocity_bounds=None, control_bounds=None, force_rule="midpoint", velocity_subspace=None, stages=None):
        self.vehicle = vehicle
        integrator = getattr(vehicle, "integrator", None)
        if integrator is None or not hasattr(vehicle, "body_force"):
            raise TypeError(f"DmocProblem needs a Lie-group vehicle (with an integrator and body_force), got {type(vehicle).__name__}")
        self.group = group = vehicle.group
        self.N = N = _checks.positive_integer(N, "N")
        if N < 2:
            raise ValueError(f"N must be at least 2, got {N}")
        if force_rule not in FORCE_RULES:
            raise ValueError(f"force_rule must be one of {FORCE_RULES}, got {force_rule!r}")
        self.force_rule = force_rule
        self.galerkin = force_rule == "galerkin"
        if stages is not None and not self.galerkin:
            raise ValueError(f"stages applies to force_rule='galerkin' only, got force_rule={force_rule!r}")
        if self.galerkin and velocity_subspace is not None:
            raise ValueError("force_rule='galerkin' does not take a velocity_subspace; use 'midpoint'")
        self.scheme = GalerkinScheme(3 if stages is None else stages) if self.galerkin else None
        self.map = integrator.tau.name
        self.inertia = integrator.inertia
        self.start = self._state(start, "start", allow_free=False)
        self.goal = self._state((None, None) if goal is None else goal, "goal", allow_free=True)
        self.symbolic = self.map == "cay" and not self.galerkin
        self.prog = prog = MathematicalProgram()

        names = list(vehicle.control_names)
        self.control_size = len(names)
        self.parameter_indices = np.array([names.index(p) for p in vehicle.control_parameter_names], dtype=int)
        self.input_indices = np.array([i for i in range(len(names)) if i not in set(self.parameter_indices)], dtype=int)

        # time step
        self.free_time = duration is not None and np.ndim(duration) == 1
        if self.free_time:
            if h is not None:
                raise ValueError("give either h or a free duration (T_min, T_max), not both")
            try:
                t_min, t_max = (float(v) for v in duration)
            except (TypeError, ValueError):
                raise ValueError(f"duration must be a number or a (T_min, T_max) pair, got {duration!r}") from None
            if not (0 < t_min <= t_max < np.inf):
                raise ValueError(f"duration bounds must satisfy 0 < T_min <= T_max < inf, got {duration!r}")
            self.h = prog.NewContinuousVariables(1, "h")[0]
            self.h_bounds = (t_min / N, t_max / N)
            prog.AddBoundingBoxConstraint(*self.h_bounds, self.h)
        else:
            if duration is not None and h is not None:
                raise ValueError("give either h or duration, not both")
            if duration is not None:
                h = _checks.positive(duration, "duration") / N
            self.h = _checks.positive(vehicle.h if h is None else h, "h")
            self.h_bounds = (self.h, self.h)

        # variables
        self.xi = prog.NewContinuousVariables(N, group.dim, "xi")
        self.nodal = force_rule == "nodal"
        if self.nodal:
            _check_velocity_independent(vehicle)
        self.controls = prog.NewContinuousVariables(N + 1 if self.nodal or self.galerkin else N, self.control_size, "c")
        self.internal = None
        if self.galerkin:
            self.internal = prog.NewContinuousVariables(N, self.scheme.internal_count * group.dim, "beta")
        self.mask = _free_entries(group)
        self.g_variables = prog.NewContinuousVariables(N, int(self.mask.sum()), "g")
        self.g = [self.start[0]] + [self._element(v) for v in self.g_variables]

        self.subspace, self.complement = _subspace(velocity_subspace, group.dim)
        for name, velocity in (("start", self.start[1]), ("goal", self.goal[1])):
            if velocity is not None and self.complement is not None and np.abs(self.complement.T @ velocity).max() > 1e-9:
                raise ValueError(f"{name} velocity {velocity.tolist()} is not in the velocity_subspace")
        if self.complement is not None:
            for k in range(N):
                prog.AddLinearEqualityConstraint(self.complement.T, np.zeros(self.complement.shape[1]), self.xi[k])
        self.velocity_bounds = _bounds(velocity_bounds, group.dim, "velocity_bounds", np.inf)
        self.control_bounds = _bounds(control_bounds, self.control_size, "control_bounds", np.inf)
        for name, (lower, upper) in (("velocity_bounds", self.velocity_bounds), ("control_bounds", self.control_bounds)):
            if np.any(lower > upper):
                raise ValueError(f"{name}: lower bound exceeds upper bound: {lower.tolist()} > {upper.tolist()}")
        for k in range(N):
            if np.isfinite(self.velocity_bounds).any():
                prog.AddBoundingBoxConstraint(*self.velocity_bounds, self.xi[k])
        for row in self.controls:
            if np.isfinite(self.control_bounds).any():
                prog.AddBoundingBoxConstraint(*self.control_bounds, row)

        self._maps(group)
        # numpy's object loops over Drake expressions leave the FPU's invalid flag set (no value is NaN)
        # and numpy would report it as a RuntimeWarning per operation; building is exact either way.
        with np.errstate(invalid="ignore"):
            self._add_dynamics()
            self._add_costs(effort_weight, time_weight)

    # ------------------------------------------------------------------ construction helpers
    def _state(self, state, name, allow_free):
        return checked_state(self.group, state, name, allow_free)

    def _element(self, entries):
        E = np.array(self.group.identity(), dtype=object if np.asarray(entries).dtype == object else float)
        E[self.mask] = entries
        return E

    def _maps(self, group):
        name = self.map
        self._tau = getattr(group, f"_{name}")
        self._d_inv = getattr(group, f"_d{name}_inv")

    def _segment_force(self, g, xi, control, h):
        return self.vehicle.body_force(g @ self._tau(h / 2 * xi), xi, control)[0]

    def momentum(self, xi):
        """𝕀ξ, or P𝕀ξ in the sub-Riemannian case (2.50)."""
        momentum = self.inertia @ xi
        return momentum if self.subspace is None else self._projector @ momentum

    def leaving(self, g, xi, control, h):
        """μ⁻ = (dτ⁻¹_{hξ})ᵀ𝕀ξ − (h/2)F: the momentum a segment takes from its first node."""
        return self._d_inv(h * xi).T @ self.momentum(xi) - h / 2 * self._segment_force(g, xi, control, h)

    def arriving(self, g, xi, control, h):
        """μ⁺ = (dτ⁻¹_{−hξ})ᵀ𝕀ξ + (h/2)F: the momentum a segment brings to its last node."""
        return self._d_inv(-h * xi).T @ self.momentum(xi) + h / 2 * self._segment_force(g, xi, control, h)

    def _along(self, covector):
        """The node equations' components: all of them, or those along 𝔥 (2.48)."""
        return covector if self.subspace is None else self.subspace.T @ covector

    def terminal_error(self, g_N):
        """`goal_error` of g_N against the goal configuration."""
        return goal_error(self.group, self.goal[0], g_N)

    def _add(self, function, groups, name):
        """Adds function(*groups) == 0: symbolic when τ = cay, otherwise a Python AutoDiffXd constraint."""
        if self.symbolic:
            values = np.asarray(function(*[self._rebuild(kind, v) for kind, v in groups]))
            binding = self.prog.AddConstraint(eq(values, np.zeros(len(values))))
        else:
            evaluate, flat = self._on_flat(lambda *parts: np.asarray(function(*parts)), groups)
            size = self._size(function, groups)
            binding = self.prog.AddConstraint(_autodiff_wrapper(evaluate), np.zeros(size), np.zeros(size), flat)
        binding.evaluator().set_description(name)
        return binding

    def _on_flat(self, function, groups):
        """(z ↦ function(*parts of z), the concatenated variables): ``groups`` as one Drake Python
        evaluator's variable vector, split back into g matrices, vectors and h."""
        sizes = [len(v) for _, v in groups]
        kinds = [kind for kind, _ in groups]

        def evaluate(z):
            parts, at = [], 0
            for kind, size in zip(kinds, sizes):
                parts.append(self._rebuild(kind, z[at: at + size]))
                at += size
            return function(*parts)

        return evaluate, np.concatenate([np.atleast_1d(v) for _, v in groups])

    def _size(self, function, groups):
        probe = [self._rebuild(kind, self._probe_value(kind, v)) for kind, v in groups]
        return len(np.asarray(function(*probe)))

    def _probe_value(self, kind, variables):
        if kind == "g":
            return self.group.identity()[self.mask]
        return np.full(len(variables), 0.1) if kind != "h" else np.array([self.h_bounds[0]])

    def _rebuild(self, kind, values):
        if kind == "g":
            return self._element(values)
        if kind == "h":
            return values[0]
        return values

    def _segment_groups(self, k):
        """Variables of segment k as (kind, array) pairs: g_k (unless it is the start), ξ_k, the segment's
        control c_k (midpoint rule; the mean of its two node controls under the nodal rule) and h."""
        groups = [] if k == 0 else [("g", self.g_variables[k - 1])]
        groups += [("v", self.xi[k]), ("v", self.controls[k])]
        if self.nodal or self.galerkin:
            groups.append(("v", self.controls[k + 1]))
        if self.galerkin and self.scheme.internal_count:
            groups.append(("v", self.internal[k]))
        if self.free_time:
            groups.append(("h", np.array([self.h])))
        return groups

    def _segment_arguments(self, k, parts):
        """(g_k, ξ_k, c_k, h) from the values of `_segment_groups(k)`."""
        parts = list(parts)
        g = self.g[0] if k == 0 else parts.pop(0)
        xi, control = parts.pop(0), parts.pop(0)
        if self.nodal or self.galerkin:
            control = (control + parts.pop(0)) / 2
        if self.galerkin and self.scheme.internal_count:
            parts.pop(0)
        h = parts.pop(0) if self.free_time else self.h
        return g, xi, control, h

    def _galerkin_arguments(self, k, parts):
        """(g_k, ξ_k, c_k, c_{k+1}, β_k, h) from the values of `_segment_groups(k)` (Galerkin rule)."""
        parts = list(parts)
        g = self.g[0] if k == 0 else parts.pop(0)
        xi, c0, c1 = parts.pop(0), parts.pop(0), parts.pop(0)
        internal = parts.pop(0) if self.scheme.internal_count else np.zeros(0)
        h = parts.pop(0) if self.free_time else self.h
        return g, xi, c0, c1, internal, h

    def _galerkin_segment(self, k, parts):
        """`segment_terms` of segment k (internal residuals, μ⁻, μ⁺, stage g, stage ξ) from the values of
        `_segment_groups(k)` (floats or AutoDiffXd)."""
        g, xi, c0, c1, internal, h = self._galerkin_arguments(k, parts)
        force = hold_force(self.vehicle.body_force, self.scheme, c0, c1)
        return segment_terms(self.group, self.map, self.inertia, force, g, xi, internal, h, self.scheme)

    def _add_dynamics(self):
        N = self.N
        self.reconstruction_bindings, self.dynamics_bindings = [], []
        for k in range(N):
            groups = self._segment_groups(k) + [("g", self.g_variables[k])]

            def reconstruction(*parts, k=k):
                g, xi, _, h = self._segment_arguments(k, parts[:-1])
                return (parts[-1] - g @ self._tau(h * xi))[self.mask]

            self.reconstruction_bindings.append(self._add(reconstruction, groups, f"reconstruction {k}"))

        self._projector = None if self.subspace is None else self.subspace @ self.subspace.T
        start_momentum = self.momentum(self.start[1])
        if self.nodal:
            self._add_nodal_dynamics(start_momentum)
        elif self.galerkin:
            self._add_galerkin_dynamics(start_momentum)
        else:
            self._add_midpoint_dynamics(start_momentum)

        self.goal_binding = None
        if self.goal[0] is not None:
            self.goal_binding = self._add(lambda g_N: self.terminal_error(g_N), [("g", self.g_variables[N - 1])], "goal configuration")

    def _add_midpoint_dynamics(self, start_momentum):
        """μ⁻_k = μ⁺_{k−1} at every node, with the segment forces at the segment midpoints."""
        N = self.N
        for k in range(N + 1):
            if k == N and self.goal[1] is None:
                break
            before = self._segment_groups(k - 1) if k > 0 else []
            after = self._segment_groups(k) if k < N else []

            def node(*parts, k=k, split=len(before)):
                incoming = self.arriving(*self._segment_arguments(k - 1, parts[:split])) if k > 0 else start_momentum
                outgoing = self.leaving(*self._segment_arguments(k, parts[split:])) if k < N else self.momentum(self.goal[1])
                return self._along(outgoing - incoming)

            self.dynamics_bindings.append(self._add(node, before + after, f"discrete Euler-Poincare node {k}"))

    def _add_galerkin_dynamics(self, start_momentum):
        """Node momenta m_0..m_N are variables (``problem.node_momenta``; m_0 = 𝕀ξ(0) and, when fixed,
        m_N = 𝕀ξ(T) by bounds), so each segment is one constraint, its terms evaluated once: the s − 1
        internal equations, μ⁻_k = m_k and μ⁺_k = m_{k+1} (together the node equations μ⁻_k = μ⁺_{k−1})."""
        N = self.N
        self.node_momenta = self.prog.NewContinuousVariables(N + 1, self.group.dim, "m")
        self.prog.AddBoundingBoxConstraint(start_momentum, start_momentum, self.node_momenta[0])
        if self.goal[1] is not None:
            goal_momentum = self.momentum(self.goal[1])
            self.prog.AddBoundingBoxConstraint(goal_momentum, goal_momentum, self.node_momenta[N])
        for k in range(N):
            groups = self._segment_groups(k) + [("v", self.node_momenta[k]), ("v", self.node_momenta[k + 1])]
            if self.map == "cay":  # rational maps: complex-step Jacobians, batched over the directions
                evaluate, flat = self._galerkin_complex_step(k, groups[:-2])
                size = (self.scheme.internal_count + 2) * self.group.dim
                binding = self.prog.AddConstraint(evaluate, np.zeros(size), np.zeros(size), flat)
                binding.evaluator().set_description(f"Galerkin segment {k}")
                self.dynamics_bindings.append(binding)
                continue

            def segment(*parts, k=k):
                internal, leaving, arriving, _, _ = self._galerkin_segment(k, parts[:-2])
                return np.concatenate([np.asarray(internal).ravel(), leaving - parts[-2], arriving - parts[-1]])

            self.dynamics_bindings.append(self._add(segment, groups, f"Galerkin segment {k}"))

    def _galerkin_complex_step(self, k, groups):
        """(Drake constraint function, variables) of segment k's Galerkin equations for τ = cay, whose maps
        are rational: values from `segment_terms_batch` on floats, and on AutoDiffXd the Jacobian with
        respect to the segment's own variables by complex steps, all directions in one batch (exact to
        rounding, no subtraction), chained with the input's gradient. The vehicle's force model is
        evaluated once per stage on AutoDiffXd carrying those directions. Measured on the rigid body:
        the same iterates as the AutoDiffXd evaluation of `segment_terms`, in half the time (README)."""
        kinds, sizes = [kind for kind, _ in groups], [len(v) for _, v in groups]
        n, dim, internal_count = sum(sizes), self.group.dim, self.scheme.internal_count
        rows = (internal_count + 2) * dim
        momentum_jacobian = np.zeros((rows, 2 * dim))
        momentum_jacobian[internal_count * dim:] = -np.eye(2 * dim)
        flat = np.concatenate([np.atleast_1d(v) for _, v in groups]
                              + [self.node_momenta[k], self.node_momenta[k + 1]])

        def terms(X):
            batch, parts, at = len(X), [], 0
            for kind, size in zip(kinds, sizes):
                block = X[:, at: at + size]
                at += size
                if kind == "g":
                    E = np.array(np.broadcast_to(self.group.identity(), (batch,) + self.mask.shape), dtype=X.dtype)
                    E[:, self.mask] = block
                    parts.append(E)
                else:
                    parts.append(block[:, 0] if kind == "h" else block)
            g, xi, c0, c1, internal, h = self._galerkin_arguments(k, parts)  # g_0: one matrix, broadcast
            force = _complex_step_force(self.vehicle.body_force, self.scheme, c0, c1)
            r, leaving, arriving, _, _ = segment_terms_batch(self.group, "cay", self.inertia, force, g, xi,
                                                             internal.reshape(batch, internal_count, dim), h, self.scheme)
            return np.concatenate([r.reshape(batch, -1), leaving, arriving], axis=1)

        def evaluate(z):
            autodiff = z.dtype == object
            x = ExtractValue(z).ravel() if autodiff else np.asarray(z, dtype=float)
            local, momenta = x[:n], x[n:]
            offset = np.concatenate([np.zeros(internal_count * dim), momenta])
            if not autodiff:
                return terms(local[None])[0] - offset
            out = terms(local[None, :] + 1j * _COMPLEX_STEP * np.eye(n))
            jacobian = np.hstack([out.imag.T / _COMPLEX_STEP, momentum_jacobian])
            return InitializeAutoDiff(out[0].real - offset, jacobian @ ExtractGradient(z)).ravel()

        return evaluate, flat

    def _add_nodal_dynamics(self, start_momentum):
        """(dτ⁻¹_{hξ_k})ᵀ𝕀ξ_k − (dτ⁻¹_{−hξ_{k−1}})ᵀ𝕀ξ_{k−1} = h F(g_k, c_k) at every node (2.39)."""
        N = self.N
        for k in range(N + 1):
            if k == N and self.goal[1] is None:
                break
            groups = [("v", self.xi[k - 1])] if k > 0 else []
            groups += [("v", self.xi[k])] if k < N else []
            groups += [("g", self.g_variables[k - 1])] if k > 0 else []
            groups.append(("v", self.controls[k]))
            if self.free_time:
                groups.append(("h", np.array([self.h])))

            def node(*parts, k=k):
                parts = list(parts)
                before = parts.pop(0) if k > 0 else None
                after = parts.pop(0) if k < N else None
                g = parts.pop(0) if k > 0 else self.g[0]
                control = parts.pop(0)
                h = parts.pop(0) if self.free_time else self.h
                incoming = self._d_inv(-h * before).T @ self.momentum(before) if k > 0 else start_momentum
                outgoing = self._d_inv(h * after).T @ self.momentum(after) if k < N else self.momentum(self.goal[1])
                force = self.vehicle.body_force(g, np.zeros(self.group.dim), control)[0]
                return self._along(outgoing - incoming - h * force)

            self.dynamics_bindings.append(self._add(node, groups, f"discrete Euler-Poincare node {k} (nodal forces)"))

    def _add_costs(self, effort_weight, time_weight):
        weight = np.broadcast_to(np.asarray(effort_weight, dtype=float), (len(self.input_indices),))
        if np.any(weight < 0) or not np.all(np.isfinite(weight)):
            raise ValueError(f"effort_weight must be finite and non-negative, got {effort_weight!r}")
        self.time_weight = float(time_weight)
        if not np.isfinite(self.time_weight) or self.time_weight < 0:
            raise ValueError(f"time_weight must be finite and non-negative, got {time_weight!r}")
        self.effort_weight = weight
        if np.any(weight > 0) and len(self.input_indices) and self.galerkin:
            # ½∫uᵀWu dt of the first-order hold, segment by segment: (h/6)(aᵀWa + aᵀWb + bᵀWb).
            W = np.diag(weight)
            for k in range(self.N):
                u = np.concatenate([self.controls[k][self.input_indices], self.controls[k + 1][self.input_indices]])
                if self.free_time:
                    a, b = u[: len(weight)], u[len(weight):]
                    self.prog.AddCost(self.h / 6 * ((a * weight) @ a + (a * weight) @ b + (b * weight) @ b))
                else:
                    Q = self.h / 3 * np.block([[W, W / 2], [W / 2, W]])
                    self.prog.AddQuadraticCost(Q, np.zeros(len(u)), u, is_convex=True)
        elif np.any(weight > 0) and len(self.input_indices):
            for row in self.controls:
                u = row[self.input_indices]
                if self.free_time:
                    self.prog.AddCost(self.h / 2 * (u * weight) @ u)
                else:
                    self.prog.AddQuadraticCost(self.h * np.diag(weight), np.zeros(len(u)), u, is_convex=True)
        if self.time_weight > 0 and self.free_time:  # with a fixed h the time is a constant
            self.prog.AddLinearCost(self.time_weight * self.N * self.h)

    # ------------------------------------------------------------------ the user's hooks
    def add_running_cost(self, cost):
        """Adds Σ_k h · cost(g_mid, ξ_k, c_k) over the segments; ``cost`` maps (g (n, n), ξ (k,), c (m,))
        to a scalar and must accept the program's scalar types (symbolic for τ = cay under the midpoint and
        nodal rules, AutoDiffXd otherwise). Under the Galerkin rule the segment's term is its Gauss rule h Σ_i w_i cost(g_i, ξ_i, c_i) over the
        stages (c_i the held control at the stage's time)."""
        with np.errstate(invalid="ignore"):
            return self._add_running_cost(cost)

    def _add_running_cost(self, cost):
        bindings = []
        for k in range(self.N):
            groups = self._segment_groups(k)

            def running(*parts, k=k):
                if self.galerkin:
                    _, _, c0, c1, _, h = self._galerkin_arguments(k, parts)
                    _, _, _, stage_g, stage_xi = self._galerkin_segment(k, parts)
                    return h * sum(w * cost(gi, xii, (1 - c) * c0 + c * c1) for w, c, gi, xii
                                   in zip(self.scheme.weights, self.scheme.times, stage_g, stage_xi))
                g, xi, control, h = self._segment_arguments(k, parts)
                return h * cost(g @ self._tau(h / 2 * xi), xi, control)

            if self.symbolic:
                bindings.append(self.prog.AddCost(running(*[self._rebuild(kind, v) for kind, v in groups])))
            else:
                evaluate, flat = self._on_flat(running, groups)
                bindings.append(self.prog.AddCost(evaluate, flat))
        return bindings

    # ------------------------------------------------------------------ guesses, evaluation, solving
    def set_initial_guess(self, trajectory):
        """Writes a `DiscreteTrajectory` (N segments) into the program's initial guess."""
        if trajectory.N != self.N:
            raise ValueError(f"initial guess has N = {trajectory.N} segments, the problem has N = {self.N}")
        if trajectory.force_rule != self.force_rule:
            raise ValueError(f"initial guess follows the {trajectory.force_rule!r} force rule, the problem {self.force_rule!r}")
        self.prog.SetInitialGuess(self.xi, trajectory.xi)
        self.prog.SetInitialGuess(self.controls, trajectory.controls)
        if self.galerkin:
            internal = trajectory.internal
            if internal is None or internal.shape[1] != self.scheme.internal_count:
                internal = straight_internal(self.scheme, trajectory.xi)
            if self.scheme.internal_count:
                self.prog.SetInitialGuess(self.internal, internal.reshape(self.N, -1))
            self.prog.SetInitialGuess(self.node_momenta, self.galerkin_node_momenta(trajectory, internal))
        self.prog.SetInitialGuess(self.g_variables, np.array([g[self.mask] for g in trajectory.g[1:]]))
        if self.free_time:
            self.prog.SetInitialGuess(self.h, float(np.clip(trajectory.h, *self.h_bounds)))

    def galerkin_node_momenta(self, trajectory, internal=None):
        """m_0..m_N of a Galerkin-rule trajectory: each segment's μ⁻ at its first node, the last μ⁺ at node N."""
        internal = straight_internal(self.scheme, trajectory.xi) if internal is None else internal
        momenta = []
        for k in range(self.N):
            force = hold_force(self.vehicle.body_force, self.scheme, trajectory.controls[k], trajectory.controls[k + 1])
            _, leaving, arriving, _, _ = segment_terms(self.group, self.map, self.inertia, force, trajectory.g[k],
                                                       trajectory.xi[k], internal[k], trajectory.h, self.scheme)
            momenta.append(leaving)
        return np.array(momenta + [arriving], dtype=float)

    def initial_guess(self, method="quadratic"):
        """A dynamically consistent guess (Sec. 2.9.1); see `dgmc_drake.optimization.initial_guess`."""
        from dgmc_drake.optimization.initialization import initial_guess

        return initial_guess(self, method)

    def trajectory_from(self, result):
        """The `DiscreteTrajectory` at a `MathematicalProgramResult`. Its configurations are rebuilt from
        the returned velocities by the reconstruction equation, so they are group elements to rounding
        (the lifted configuration variables satisfy it only to the solver's feasibility tolerance)."""
        h = float(result.GetSolution(self.h)) if self.free_time else self.h
        xi = result.GetSolution(self.xi)
        g = [self.start[0]]
        for step in self.group.tau(self.map)(h * xi):
            g.append(g[-1] @ step)
        internal = None
        if self.galerkin:
            internal = (result.GetSolution(self.internal).reshape(self.N, self.scheme.internal_count, self.group.dim)
                        if self.scheme.internal_count else np.zeros((self.N, 0, self.group.dim)))
        return DiscreteTrajectory(np.array(g), xi, result.GetSolution(self.controls), h, self.force_rule, internal)

    def max_constraint_violation(self, x):
        """max over every constraint of the program of its bound violation at the decision-variable
        values x (e.g. ``result.get_x_val()``), evaluated here rather than taken from the solver."""
        return max_violation(self.prog, x)

    def solve(self, solver="snopt", initial_guess=None, solver_options=None, tolerance=1e-6):
        """Solves the program and returns a `DmocSolution`.

        Args:
            solver: "snopt" or "ipopt".
            initial_guess: a `DiscreteTrajectory`, "quadratic" or "geodesic" (the default is "quadratic";
                None keeps a guess already set with `set_initial_guess`, or the quadratic one if none).
            solver_options: {name: value} passed to the solver unchanged.
            tolerance: largest constraint violation accepted by the success re-check.
        """
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        if isinstance(initial_guess, str) or (initial_guess is None and np.all(np.isnan(self.prog.initial_guess()))):
            initial_guess = self.initial_guess(initial_guess or "quadratic")
        if initial_guess is not None:
            self.set_initial_guess(initial_guess)
        options = dict(solver_options or {})
        if solver == "snopt" and len(self.parameter_indices):
            # With control parameters (the helicopter) the optimum has ~90 free directions; SNOPT's default
            # 10 limited-memory Hessian updates cannot resolve them and it crawls: measured 488 → 194
            # major iterations (29.9 → 14.3 s) for a 20 m flight at N = 40, 720 → 244 with free time,
            # same optimum. For the rigid body no change, for the boat ~50 % more iterations: hence only here.
            options = {"Hessian updates": 100, **options}
        result, elapsed, iterations, violation, success, status = run_solver(self.prog, solver, options, tolerance)
        return DmocSolution(success, status, solver, iterations, elapsed, float(result.get_optimal_cost()), violation,
                            self.trajectory_from(result), result)

    def replay(self, trajectory):
        """(g, node covectors) from stepping the discrete dynamics forward from the start with the
        trajectory's controls (midpoint rule): each step solves its node equation for ξ_k by Newton's
        method (an AutoDiffXd Jacobian), in 𝔥 for the sub-Riemannian problem. The re-check for problems
        the vehicle's own integrator does not cover; the last covector is to be compared with the goal
        momentum P𝕀ξ(T)."""
        if self.force_rule != "midpoint":
            raise ValueError(f"replay covers the midpoint rule; use trajectory.resimulate for the {self.force_rule} rule")
        basis = np.eye(self.group.dim) if self.subspace is None else self.subspace
        h, g, incoming = trajectory.h, [self.start[0]], self.momentum(self.start[1])
        covectors = [incoming]
        for k, control in enumerate(trajectory.controls):
            s = basis.T @ trajectory.xi[k]
            for _ in range(50):
                seeded = np.array([AutoDiffXd(v, row) for v, row in zip(s, np.eye(len(s)))])
                residual = basis.T @ (self.leaving(g[-1], basis @ seeded, control, h) - incoming)
                value = np.array([r.value() for r in residual])
                if np.abs(value).max() < 1e-13 * max(1.0, np.abs(incoming).max()):
                    break
                s = s - np.linalg.solve(np.array([r.derivatives() for r in residual]), value)
            xi = basis @ s
            g.append(g[-1] @ self._tau(h * xi))
            incoming = self.arriving(g[-2], xi, control, h)
            covectors.append(incoming)
        return np.array(g), np.array(covectors)

    def record(self, solution, program):
        """The result-file record (DESIGN.md contract) of a solution of this problem."""
        trajectory = solution.trajectory
        controls = trajectory.controls
        record = {
            "program": program, "vehicle": self.vehicle.get_name(), "group": self.group.name, "map": self.map,
            "force_rule": self.force_rule, "solver": solution.solver, "success": solution.success,
            "status": solution.status, "iterations": solution.iterations, "solve_time_s": solution.solve_time_s,
            "N": self.N, "time": trajectory.time, "configurations": trajectory.g.reshape(self.N + 1, -1),
            "velocities": trajectory.xi, "controls": controls[:, self.input_indices], "cost": solution.cost,
            "max_constraint_violation": solution.max_constraint_violation, "min_clearance": None,
            "parameters": self.vehicle.parameters(), "scene": None,
            "control_names": [self.vehicle.control_names[i] for i in self.input_indices],
        }
        if self.subspace is not None:
            record["velocity_subspace"] = self.subspace
        if self.galerkin:
            record["galerkin_stages"] = self.scheme.stages
        if len(self.parameter_indices):
            record["control_parameters"] = controls[:, self.parameter_indices]
            record["control_parameter_names"] = [self.vehicle.control_names[i] for i in self.parameter_indices]
        return record


SNOPT_DEFAULTS = {"Major feasibility tolerance": 1e-9}
"""Drake's default (1e-6) leaves re-simulated endpoints ~1e-6 off; the solutions are cheap to tighten."""

IPOPT_DEFAULTS = {"spral_scaling": "none"}
"""Drake's IPOPT factorises with SPRAL, whose default matching-based scaling dominated every solve we
measured (the snakeboard gait: 6.6 s of 8.3 s in factorisation over 40 iterations; without scaling
0.25 s of 1.0 s, and the same iterates)."""


def run_solver(prog, solver, solver_options=None, tolerance=1e-6):
    """Solves ``prog`` with "snopt" or "ipopt" (our defaults, then ``solver_options``), reading the
    iteration count from the solver's log and re-checking every constraint ourselves. Returns (result,
    solve time, iterations, max violation, success, status), success meaning the solver's optimum
    *and* a violation within ``tolerance``. A solver that aborts on an exception from a cost or
    constraint raises `SolverAborted` with that message."""
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    engine = SnoptSolver() if solver == "snopt" else IpoptSolver()
    if not engine.available() or not engine.enabled():
        raise RuntimeError(f"{solver} is not available in this Drake build")
    options = SolverOptions()
    handle, log = tempfile.mkstemp(prefix=f"dgmc-{solver}-", suffix=".log")
    os.close(handle)
    if solver == "snopt":
        options.SetOption(CommonSolverOption.kPrintFileName, log)
        defaults = SNOPT_DEFAULTS
    else:
        defaults = {"output_file": log, "file_print_level": 4, "print_level": 0, **IPOPT_DEFAULTS}
    for key, value in {**defaults, **(solver_options or {})}.items():
        options.SetOption(engine.solver_id(), key, value)
    began = _time.perf_counter()
    try:
        result = engine.Solve(prog, None, options)
    except RuntimeError as error:
        os.unlink(log)
        raise SolverAborted(f"{solver} aborted: {error}") from error
    elapsed = _time.perf_counter() - began
    try:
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


def max_violation(prog, x):
    """The largest bound violation of any constraint of ``prog`` at the decision-variable values x."""
    worst = 0.0
    for binding in prog.GetAllConstraints():
        value = np.atleast_1d(prog.EvalBinding(binding, x))
        lower, upper = binding.evaluator().lower_bound(), binding.evaluator().upper_bound()
        worst = max(worst, float(np.max(np.maximum(lower - value, value - upper), initial=0.0)))
    return worst


def snopt_status(result):
    """(SNOPT reported an optimum, "SNOPT info N: meaning") for a `MathematicalProgramResult`."""
    return _status("snopt", result)


def snopt_iterations(log):
    """Major iterations from a SNOPT print file's text (-1 when absent)."""
    return _iterations("snopt", log)


def _check_velocity_independent(vehicle):
    """The nodal rule evaluates forces at nodes, where there is no one velocity: refuse forces that use it."""
    rng = np.random.default_rng(3)
    for _ in range(3):
        g = vehicle.group.exp(rng.normal(size=vehicle.group.dim))
        _, _, dF_dxi = vehicle.body_force(g, rng.normal(size=vehicle.group.dim), rng.normal(size=len(vehicle.control_names)))
        if np.any(np.asarray(dF_dxi, dtype=float) != 0):
            raise ValueError(f"force_rule 'nodal' needs forces independent of the velocity; {vehicle.get_name()}'s "
                             "depend on it (e.g. damping): use force_rule='midpoint'")


_COMPLEX_STEP = 1e-30
"""The imaginary step of complex-step derivatives: f'(x) = Im f(x + iε)/ε to rounding for any tiny ε."""


def _complex_step_force(body_force, scheme, c0, c1):
    """A batched stage force model for `segment_terms_batch` on complex-step batches (B directions):
    the vehicle's ``body_force`` runs once per stage on AutoDiffXd whose B derivatives are the batch's
    imaginary parts, and its result goes back to the complex batch. On a real batch of one it runs on
    floats."""
    def force(i, g, xi):
        fraction = scheme.times[i]
        control = (1 - fraction) * c0 + fraction * c1
        if not np.iscomplexobj(g) and not np.iscomplexobj(xi) and not np.iscomplexobj(control):
            return np.asarray(body_force(g[0], xi[0], control[0])[0], dtype=float)[None]
        batch = len(xi)

        def autodiff(values):
            values = np.asarray(values)
            real, derivatives = values[0].real, (values.imag / _COMPLEX_STEP).reshape(batch, -1)
            return np.array([AutoDiffXd(v, d) for v, d in zip(real.ravel(), derivatives.T)], dtype=object).reshape(real.shape)

        value, jacobian = _checks.values_and_jacobian(body_force(autodiff(g), autodiff(xi), autodiff(control))[0], batch)
        return value[None] + 1j * _COMPLEX_STEP * jacobian.T
    return force


def _autodiff_wrapper(evaluate):
    """A Drake constraint function that takes floats or AutoDiffXd."""
    def wrapped(z):
        if z.dtype == object:
            return evaluate(z)
        return np.asarray([float(v) if not isinstance(v, AutoDiffXd) else v.value() for v in evaluate(z)])
    return wrapped


_SNOPT_INFO = {
    1: "optimality conditions satisfied", 2: "feasible point found", 3: "requested accuracy could not be achieved",
    11: "infeasible linear constraints", 12: "infeasible linear equalities", 13: "nonlinear infeasibilities minimized",
    14: "infeasibilities minimized", 21: "unbounded objective", 31: "iteration limit reached",
    32: "major iteration limit reached", 33: "the superbasics limit is too small", 41: "current point cannot be improved",
    42: "singular basis", 43: "cannot satisfy the general constraints", 44: "ill-conditioned null-space basis",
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
    import re

    if solver == "snopt":
        found = re.findall(r"No\. of major iterations\s+(\d+)", log)
    else:
        found = re.findall(r"Number of Iterations\.*:\s*(\d+)", log)
    return int(found[-1]) if found else -1
