"""Initial guesses (Sec. 2.9.1) and trajectory refinement (Sec. 2.9.2) for `DmocProblem`.

A guess is kinematic first: geodesic or Lie-algebra quadratic interpolation (`dgmc_drake.lie`)
gives ξ_{0:N−1} whose reconstruction meets both boundary configurations exactly and whose first and
last segments carry the boundary velocities. Then the forces are made to match: the node equations
(h/2)(F_{k−1} + F_k) = (dτ⁻¹_{hξ_k})ᵀ𝕀ξ_k − (dτ⁻¹_{−hξ_{k−1}})ᵀ𝕀ξ_{k−1} (k = 0..N, with the boundary
momenta at the ends) are N+1 equations for N segment forces, solved in least squares — exactly when
the goal velocity is free, otherwise up to the one compatibility condition of the midpoint rule. Last,
the controls that produce each segment force through the vehicle's `body_force` (inputs and control
parameters) are fitted by damped Gauss–Newton, and clipped to the control bounds.

Guard for the Cayley map: the interpolating curve is built with exp whatever τ is, and only the small
per-segment steps go through cay⁻¹, so goals near a half turn (where cay⁻¹(g_0⁻¹g_T) is singular) get
a regular guess (`dgmc_drake.lie.quadratic`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from dgmc_drake import checks
from dgmc_drake.lie import geodesic, quadratic
from dgmc_drake.mechanics.euler_poincare import legendre
from dgmc_drake.optimization.trajectory import DiscreteTrajectory, _integrator

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from dgmc_drake.lie.group import LieGroup
    from dgmc_drake.optimization.galerkin import GalerkinProblem

METHODS = ("quadratic", "geodesic")


@runtime_checkable
class GuessProblem(Protocol):
    """What the initial guesses read from a problem: `DmocProblem` and the indirect problems provide it."""

    vehicle: object
    group: object
    map: str
    N: int
    start: tuple
    goal: tuple
    h: float
    h_bounds: tuple
    free_time: bool
    nodal: bool
    force_rule: str
    inertia: np.ndarray
    control_size: int
    control_bounds: tuple


def _guess_h(problem):
    if problem.free_time:
        return float(np.sqrt(problem.h_bounds[0] * problem.h_bounds[1]))
    return problem.h


def kinematic_guess(
    problem: GuessProblem, method: str = "quadratic", h: float | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """(g (N+1, n, n), ξ (N, k), h): the interpolated configurations and velocities."""
    if method not in METHODS:
        raise ValueError(f"initial-guess method must be one of {METHODS}, got {method!r}")
    group, N, tau = problem.group, problem.N, problem.map
    h = _guess_h(problem) if h is None else h
    g0, nu0 = problem.start
    gT, nuT = problem.goal
    if gT is None:  # free goal configuration: coast from the start
        integrator = _integrator(problem.vehicle, h)
        g, nu, xi = [g0], nu0, []
        for _ in range(N):
            g_next, nu, x = integrator.step(g[-1], nu)
            g.append(g_next)
            xi.append(x)
        return np.array(g), np.array(xi), h
    nuT = np.zeros(group.dim) if nuT is None else nuT
    if N == 2:  # no middle segment: two equal steps, the group's square root of the displacement
        step = group.exp(group.log(group.inverse(g0) @ gT) / 2)
        x = group.tau(tau).inv(step) / h
        xi = np.array([x, x])
        return np.array([g0, g0 @ step, g0 @ step @ step]), xi, h
    interpolate = quadratic if method == "quadratic" else geodesic
    g, xi = interpolate(group, g0, nu0, gT, nuT, N, h, tau)
    return g, xi, h


def node_imbalances(
    leaving: np.ndarray, arriving: np.ndarray, start_momentum: ArrayLike, goal_momentum: ArrayLike | None = None
) -> np.ndarray:
    """DEP_0..DEP_N of (2.26)–(2.28): L(ξ_0) − μ(0), L(ξ_k) − P(ξ_{k−1}), μ(T) − P(ξ_{N−1}), from the
    segments' unforced momenta L and P (`dgmc_drake.mechanics.euler_poincare.legendre`, batches (N, k)).
    Without ``goal_momentum`` the last row is left out. Any scalar type."""
    rows = [leaving[:1] - start_momentum, leaving[1:] - arriving[:-1]]
    if goal_momentum is not None:
        rows.append(goal_momentum - arriving[-1:])
    return np.concatenate(rows)


def matching_forces(problem: GuessProblem, g: np.ndarray, xi: np.ndarray, h: float) -> tuple[np.ndarray, float]:
    """Forces that best satisfy the node equations for the given ξ, and the residual of those equations
    (zero when they are exactly satisfiable): segment forces F_{0:N−1} (N, k) under the midpoint rule;
    node forces F_{0:N} (N+1, k), always exact, under the nodal rule (F_N = 0 when the goal velocity is
    free)."""
    N, I = problem.N, problem.inertia
    goal = None if problem.goal[1] is None else I @ problem.goal[1]
    terms = legendre(problem.group.unchecked.tau(problem.map), I, h, xi)
    D = node_imbalances(terms.leaving, terms.arriving, I @ problem.start[1], goal)
    if problem.nodal:
        F = np.zeros((N + 1, problem.group.dim))
        F[: len(D)] = D / h
        return F, 0.0
    B = np.zeros((len(D), N))
    for k in range(len(D)):
        if k < N:
            B[k, k] = h / 2
        if k > 0:
            B[k, k - 1] = h / 2
    F, *_ = np.linalg.lstsq(B, D, rcond=None)
    return F, float(np.abs(B @ F - D).max())


def fit_controls(
    problem: GuessProblem,
    g_mid: np.ndarray,
    xi: ArrayLike,
    F: np.ndarray,
    start: ArrayLike | None = None,
    iterations: int = 20,
) -> np.ndarray:
    """The control vector c with body_force(g_mid, ξ, c) ≈ F in least squares (damped Gauss–Newton on
    the AutoDiffXd Jacobian of the vehicle's own force model)."""
    vehicle = problem.vehicle
    c = np.zeros(problem.control_size) if start is None else np.array(start, dtype=float)
    damping = 1e-6 * max(1.0, float(np.abs(F).max()))
    for _ in range(iterations):
        value = vehicle.body_force(g_mid, xi, InitializeAutoDiff(c).ravel())[0]
        value = np.array([v for v in value], dtype=object)
        r = ExtractValue(value).ravel() - F
        J = ExtractGradient(value)
        if J.shape[1] != len(c):  # a constant force model (no dependence on c)
            break
        step = np.linalg.solve(J.T @ J + damping * np.eye(len(c)), J.T @ r)
        c -= step
        if np.abs(step).max() < 1e-12 * max(1.0, np.abs(c).max()):
            break
    return np.clip(c, *problem.control_bounds)


def with_matching_controls(
    problem: GuessProblem, g: np.ndarray, xi: np.ndarray, h: float, start: ArrayLike | None = None
) -> DiscreteTrajectory:
    """A `DiscreteTrajectory` with the kinematics (g, ξ, h) and the controls that match them best
    (`matching_forces`, then `fit_controls` per segment, each from ``start[k]`` or the previous fit)."""
    if getattr(problem, "galerkin", False):
        return _galerkin_matching_controls(problem, g, xi, h, start)
    F, _ = matching_forces(problem, g, xi, h)
    tau = problem.group.tau(problem.map)
    controls, previous = [], None
    for k in range(len(F)):
        if problem.nodal:  # forces at the nodes, independent of the velocity
            where, velocity = g[k], np.zeros(problem.group.dim)
        else:
            where, velocity = g[k] @ tau(h / 2 * xi[k]), xi[k]
        previous = fit_controls(problem, where, velocity, F[k], previous if start is None else start[k])
        controls.append(previous)
    return DiscreteTrajectory(g, xi, np.array(controls), h, problem.force_rule)


def _matching_terms(problem, g, xi, h, internal, F):
    """The Galerkin terms (internal residuals, μ⁻, μ⁺) of every segment, (N, (s+1)k), and their Jacobians
    in each segment's own unknowns (β_k, F_k, F_{k+1}), (N, (s+1)k, q) (`row_jacobians`: complex steps for
    τ = cay, AutoDiffXd for exp)."""
    from dgmc_drake.mechanics.galerkin import segment_terms_batch
    from dgmc_drake.optimization.transcription import row_jacobians

    dim, scheme = problem.group.dim, problem.scheme
    inner = scheme.internal_count * dim

    def terms(V, rows):
        f0, f1 = V[:, inner : inner + dim], V[:, inner + dim :]
        force = lambda i, g_i, xi_i: (1 - scheme.times[i]) * f0 + scheme.times[i] * f1  # noqa: E731
        r, leaving, arriving, _, _ = segment_terms_batch(
            problem.group,
            problem.map,
            problem.inertia,
            force,
            g[rows],
            xi[rows],
            V[:, :inner].reshape(len(V), scheme.internal_count, dim),
            h,
            scheme,
        )
        return np.concatenate([r.reshape(len(V), -1), leaving, arriving], axis=1)

    return row_jacobians(terms, np.concatenate([internal, F[:-1], F[1:]], axis=1), complex_step=problem.map == "cay")


def galerkin_matching(
    problem: GalerkinProblem, g: np.ndarray, xi: np.ndarray, h: float, iterations: int = 12
) -> tuple[np.ndarray, np.ndarray, float]:
    """(internal nodes β (N, s−1, k), node forces F_{0:N} (N+1, k), largest residual) that satisfy the
    Galerkin rule's internal and node equations for the kinematics (g, ξ), the stage forces being the
    first-order hold of the node forces (exact for a vehicle whose control is the body force). With
    both end velocities fixed these are as many equations as unknowns; Gauss–Newton (least squares, so
    a free goal velocity takes the smallest forces) from the straight chart curve and zero forces, the
    segments' Jacobians from `_matching_terms`."""
    from dgmc_drake.optimization.trajectory import straight_internal

    N, dim, scheme = problem.N, problem.group.dim, problem.scheme
    inner = scheme.internal_count * dim
    internal = straight_internal(scheme, xi).reshape(N, inner)
    F = np.zeros((N + 1, dim))
    node_rows = N + (problem.goal[1] is not None)
    rows, unknowns = N * inner + node_rows * dim, N * inner + (N + 1) * dim
    residual = np.inf

    for _ in range(iterations):
        values, jacobians = _matching_terms(problem, g, xi, h, internal, F)
        A, r = np.zeros((rows, unknowns)), np.zeros(rows)
        for k in range(N):
            columns = np.r_[k * inner : (k + 1) * inner, N * inner + k * dim : N * inner + (k + 2) * dim]
            A[np.ix_(np.arange(k * inner, (k + 1) * inner), columns)] = jacobians[k, :inner]
            r[k * inner : (k + 1) * inner] = values[k, :inner]
            node = N * inner + k * dim + np.arange(dim)  # node k: μ⁻_k − (what arrives at node k)
            A[np.ix_(node, columns)] += jacobians[k, inner : inner + dim]
            r[node] += values[k, inner : inner + dim]
            if k == 0:
                r[node] -= problem.inertia @ problem.start[1]
            else:  # what arrives: μ⁺_{k−1}
                previous = np.r_[(k - 1) * inner : k * inner, N * inner + (k - 1) * dim : N * inner + (k + 1) * dim]
                A[np.ix_(node, previous)] -= jacobians[k - 1, inner + dim :]
                r[node] -= values[k - 1, inner + dim :]
        if problem.goal[1] is not None:  # node N: 𝕀ξ(T) − μ⁺_{N−1}
            node = N * inner + N * dim + np.arange(dim)
            previous = np.r_[(N - 1) * inner : N * inner, N * inner + (N - 1) * dim : N * inner + (N + 1) * dim]
            A[np.ix_(node, previous)] -= jacobians[N - 1, inner + dim :]
            r[node] += problem.inertia @ problem.goal[1] - values[N - 1, inner + dim :]
        residual = float(np.abs(r).max())
        if residual < 1e-10 * max(1.0, float(np.abs(F).max())):
            break
        step, *_ = np.linalg.lstsq(A, r, rcond=None)
        internal = internal - step[: N * inner].reshape(N, inner)
        F = F - step[N * inner :].reshape(N + 1, dim)
    return internal.reshape(N, scheme.internal_count, dim), F, residual


def _galerkin_matching_controls(problem, g, xi, h, start=None):
    """The Galerkin rule's guess: the internal nodes and node forces that satisfy its equations for the
    kinematics (`galerkin_matching`), then node controls fitted to those forces at each node (with the
    mean velocity of the adjacent segments)."""
    internal, F, _ = galerkin_matching(problem, g, xi, h)
    controls, previous = [], None
    for k in range(problem.N + 1):
        velocity = xi[min(k, problem.N - 1)] if k in (0, problem.N) else (xi[k - 1] + xi[k]) / 2
        guess = previous if start is None else start[min(k, len(start) - 1)]
        previous = fit_controls(problem, g[k], velocity, F[k], guess)
        controls.append(previous)
    return DiscreteTrajectory(g, xi, np.array(controls), h, "galerkin", internal)


def initial_guess(problem: GuessProblem, method: str = "quadratic") -> DiscreteTrajectory:
    """A `DiscreteTrajectory` for ``problem``: interpolated kinematics, matching forces and controls."""
    return with_matching_controls(problem, *kinematic_guess(problem, method))


def resample(trajectory: DiscreteTrajectory, group: LieGroup, tau: str, N: int) -> DiscreteTrajectory:
    """The trajectory resampled to N segments over the same duration (Sec. 2.9.2): configurations at the
    new nodes along each old segment's flow g_k τ(s h ξ_k), velocities ξ'_j = τ⁻¹(g'_j⁻¹ g'_{j+1})/h',
    controls from the old hold at each new segment's midpoint (interpolated between nodes under the
    nodal rule). Doubling N reproduces every old node."""
    tau_map = group.tau(tau)
    N = checks.segments(N, "N", minimum=1)
    old_h, old_N = trajectory.h, trajectory.N
    h = trajectory.duration / N
    times = h * np.arange(N + 1)
    segment = np.minimum((times / old_h + 1e-9).astype(int), old_N - 1)
    s = times / old_h - segment
    g = np.array([trajectory.g[k] @ tau_map(fraction * old_h * trajectory.xi[k]) for k, fraction in zip(segment, s)])
    g[-1] = trajectory.g[-1]
    xi = tau_map.inv(group.inverse(g[:-1]) @ g[1:]) / h
    if trajectory.force_rule in ("nodal", "galerkin"):  # node controls, linearly interpolated in time
        old_times = old_h * np.arange(old_N + 1)
        controls = np.stack([np.interp(times, old_times, column) for column in trajectory.controls.T], -1)
    else:
        controls = trajectory.controls[np.minimum(((times[:-1] + h / 2) / old_h).astype(int), old_N - 1)]
    return DiscreteTrajectory(g, xi, controls, h, trajectory.force_rule)


def through_points(problem: GuessProblem, points: ArrayLike, h: float | None = None) -> DiscreteTrajectory:
    """A `DiscreteTrajectory` guess for an SE(2) or SE(3) problem at rest at both ends whose positions
    pass through ``points`` (via points (P, 2) or (P, 3), e.g. a scene's ``guide``) on the way from the
    start to the goal: a cubic spline through start, points and goal in chord length, traversed with
    the rest-to-rest quintic time scaling s(t) = 10t³ − 15t⁴ + 6t⁵; orientation along the geodesic from
    the start's to the goal's with the same scaling; then the matching forces and controls, as for
    `initial_guess`. Smart initialisation for scenes where the straight guess crosses an obstacle."""
    from scipy.interpolate import CubicSpline

    group = problem.group
    if group.name not in ("SE2", "SE3"):
        raise ValueError(f"through_points needs an SE(2) or SE(3) problem, got {group.name}")
    g0, gT = problem.start[0], problem.goal[0]
    if gT is None:
        raise ValueError("through_points needs a fixed goal configuration")
    d = group.n - 1
    points = np.asarray(points, dtype=float)
    points = points.reshape(0, d) if points.size == 0 else points
    if points.ndim != 2 or points.shape[1] != d:
        raise ValueError(f"points must have shape (P, {d}) for {group.name}, got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError(f"points must be finite, got {points.tolist()}")
    h = _guess_h(problem) if h is None else h
    P = np.concatenate([g0[:d, d][None], points, gT[:d, d][None]])
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    keep = np.concatenate([[True], np.diff(chord) > 1e-9])
    P, chord = P[keep], chord[keep]
    tau = np.linspace(0.0, 1.0, problem.N + 1)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    if len(P) == 1:
        positions = np.repeat(P, len(s), axis=0)
    else:
        spline = CubicSpline(chord, P, bc_type="natural" if len(P) > 2 else "not-a-knot")
        positions = spline(s * chord[-1])
    turn = group.log(group.inverse(g0) @ gT)
    k = 1 if group.name == "SE2" else 3
    g = []
    for s_k, p_k in zip(s, positions):
        rotation_only = np.zeros(group.dim)
        rotation_only[:k] = s_k * turn[:k]
        g_k = g0 @ group.exp(rotation_only)
        g_k[:d, d] = p_k
        g.append(g_k)
    g[0], g[-1] = g0, gT
    g = np.array(g)
    xi = group.tau(problem.map).inv(group.inverse(g[:-1]) @ g[1:]) / h
    return with_matching_controls(problem, g, xi, h)
