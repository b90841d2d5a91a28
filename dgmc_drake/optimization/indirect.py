"""The indirect method (thesis Sec. 2.5, Prop. 2): the necessary conditions of the fully actuated
minimum-effort problem, solved by Newton's method with the analytic Jacobian.

The problem. A vehicle whose control is the body force itself (F = u, e.g. `RigidBody`), nodal forces
f̃_k = h u_k (the rule of (2.19), ``force_rule="nodal"`` in `DmocProblem`), fixed time step, fixed end
states. With L(ξ) = (dτ⁻¹_{hξ})ᵀ𝕀ξ and P(ξ) = (dτ⁻¹_{−hξ})ᵀ𝕀ξ the node forces are functions of the
velocities alone (2.26)–(2.28): f̃_0 = L(ξ_0) − 𝕀ξ(0), f̃_k = L(ξ_k) − P(ξ_{k−1}), f̃_N = 𝕀ξ(T) − P(ξ_{N−1}),
and the problem is min ½Σ|f̃_k|² over ξ_{0:N−1} subject to REC(ξ) = τ⁻¹(τ(hξ_0)⋯τ(hξ_{N−1}) Δ⁻¹) = 0,
Δ = g(0)⁻¹g(T). With f̃_k = h u_k, ½Σ|f̃_k|² = h · Σ (h/2)|u_k|²: the direct nodal problem's effort times
the constant h, so both have the same minimiser.

The conditions (our derivation, which agrees with (2.22)–(2.23)). Stationarity of ½Σ|f̃|² + ⟨λ, REC⟩ in
ξ_k reads η_k = −h dτ_{hξ_k}ᵀ Ad_{G_k}ᵀ Λ with the "reconstruction force"

    η_k = L'(ξ_k)ᵀ f̃_k − P'(ξ_k)ᵀ f̃_{k+1},        G_k = τ(hξ_0)⋯τ(hξ_{k−1}),  Λ = (dτ⁻¹_REC)ᵀλ,

(L', P' the Jacobians of L, P; (2.24) writes the same η_k out in ad/Ad form). Eliminating the one
covector Λ between consecutive k with Ad_{τ(x)}ᵀ(dτ⁻¹_x)ᵀ = (dτ⁻¹_{−x})ᵀ gives Prop. 2:

    (dτ⁻¹_{hξ_k})ᵀ η_k − (dτ⁻¹_{−hξ_{k−1}})ᵀ η_{k−1} = 0,   k = 1..N−1,        REC(ξ) = 0,

N·n equations in the N·n unknowns ξ_{0:N−1}. The thesis' η_k is the negative of ours; the equations are
homogeneous in η so the sign does not matter.

The Jacobian is analytic: block-banded (condition k involves ξ_{k−2}..ξ_{k+1}) from L', P', D dτ⁻¹ and the
Hessians of ⟨v, L(ξ)⟩, ⟨w, P(ξ)⟩ (exact, by AutoDiffXd through the closed-form maps — no finite
differences), plus the dense REC rows D_{ξ_k}REC = dτ⁻¹_REC h Ad_{G_k} dτ_{hξ_k} (Lemma 2). Newton's
method solves it, globalised Levenberg–Marquardt style: the full Newton step whenever it reduces |R|
(or, as a watchdog, keeps it within 10x of the best so far, four times at most before returning to the
best point), a damped step (JᵀJ + μI)⁻¹JᵀR otherwise, so convergence is quadratic near a root. We use our
own iteration rather than `scipy.optimize.root` because we have the exact Jacobian and want its
iteration count and step control, and scipy's methods converge less often or take more evaluations
(measured: docs/optimization.md, "The indirect method").
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

from dgmc_drake import checks
from dgmc_drake.mechanics.euler_poincare import legendre
from dgmc_drake.optimization.initialization import kinematic_guess, node_imbalances, resample
from dgmc_drake.optimization.refinement import resolutions
from dgmc_drake.optimization.trajectory import DiscreteTrajectory
from dgmc_drake.optimization.transcription import checked_state, velocity_subspace_basis
from dgmc_drake.vehicles import LieGroupVehicle

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import ArrayLike

    from dgmc_drake.optimization.transcription import DmocSolution


@dataclass
class IndirectSolution:
    """success: the residual reached ``tolerance``; ``trajectory`` is a nodal-rule `DiscreteTrajectory`
    with controls u_k = f̃_k / h; ``cost`` is Σ_{k=0}^{N} (h/2)|u_k|² (the direct nodal problem's).
    ``seeded_by_direct``: the Newton solve started from the direct solution after failing from the guess;
    ``multipliers`` ζ (N+1, m) and ``control_parameters`` φ (N+1, p): Props. 3–4's unknowns (else None)."""

    success: bool
    status: str
    iterations: int
    solve_time_s: float
    cost: float
    residual: float
    trajectory: DiscreteTrajectory
    seeded_by_direct: bool = False
    multipliers: np.ndarray = None
    control_parameters: np.ndarray = None

    @property
    def N(self) -> int:
        """The number of segments solved."""
        return self.trajectory.N


class FullyActuatedIndirect:
    """Prop. 2 for a fully actuated Lie-group vehicle (its control is the body force: F(g, ξ, u) = u).

    Args mirror `DmocProblem`: vehicle, N, start=(g(0), ξ(0)), goal=(g(T), ξ(T)) (both fixed), and h or a
    fixed duration (default ``vehicle.h``).
    """

    def __init__(
        self,
        vehicle: LieGroupVehicle,
        N: int,
        start: tuple[ArrayLike, ArrayLike],
        goal: tuple[ArrayLike, ArrayLike],
        *,
        h: float | None = None,
        duration: float | None = None,
    ) -> None:
        if not isinstance(vehicle, LieGroupVehicle):
            raise TypeError(f"the indirect method needs a Lie-group vehicle (float), got {type(vehicle).__name__}")
        if type(self) is FullyActuatedIndirect:
            _check_fully_actuated(vehicle)
        self.vehicle, self.group = vehicle, vehicle.group
        self.N = checks.segments(N, "N")
        if duration is not None and h is not None:
            raise ValueError("give either h or duration, not both")
        if np.ndim(duration) != 0:
            raise ValueError(f"Prop. 2 is posed at a fixed time step: duration must be a number, got {duration!r}")
        self.h = (
            checks.time_step(checks.positive(duration, "duration") / self.N, "h (duration / N)")
            if duration is not None
            else checks.time_step(vehicle.h if h is None else h, "h")
        )
        self.start = checked_state(self.group, start, "start", allow_free=False)
        self.goal = checked_state(self.group, (None, None) if goal is None else goal, "goal", allow_free=True)
        if self.goal[0] is None or self.goal[1] is None:
            raise ValueError("Prop. 2 needs a fixed goal configuration and velocity")
        # The rest of `initialization.GuessProblem`, which the initial guesses read: fixed h, nodal rule.
        self.free_time, self.nodal, self.force_rule = False, True, "nodal"
        self.h_bounds = (self.h, self.h)
        self.inertia = vehicle.integrator.inertia
        self.map = name = vehicle.integrator.tau.name
        self.control_size = len(vehicle.control_names)
        self.control_bounds = (np.full(self.control_size, -np.inf), np.full(self.control_size, np.inf))
        self.maps = maps = self.group.unchecked.tau(name)
        self._tau, self._d, self._d_inv, self._D_d_inv, self._tau_inv = (
            maps.tau,
            maps.d,
            maps.d_inv,
            maps.D_d_inv,
            maps.inv,
        )
        self.g0, self.xi0 = self.start
        self.gT, self.xiT = self.goal
        self.delta_inv = self.group.inverse(self.group.inverse(self.g0) @ self.gT)
        self._basis = np.eye(self.group.dim)
        self._second = self._constant_second_derivative()

    def _constant_second_derivative(self):
        """Q[j, i] = D²dτ⁻¹(e_j, e_i) when dτ⁻¹_x is a quadratic polynomial in x (the Cayley map on SO(3),
        SE(2), SE(3)): then D dτ⁻¹_x·d is affine in x and its second derivative is the constant
        D dτ⁻¹_{e_i}·e_j − D dτ⁻¹_0·e_j. Checked numerically; None (use AutoDiffXd) otherwise."""
        n = self.group.dim
        rng = np.random.default_rng(5)
        x, d = rng.normal(size=n), rng.normal(size=n)
        DS = lambda at, direction: self._D_d_inv(np.asarray(at, dtype=float), np.asarray(direction, dtype=float))
        curvature = DS(2 * x, d) - 2 * DS(x, d) + DS(np.zeros(n), d)
        if np.abs(curvature).max() > 1e-12 * max(1.0, np.abs(DS(x, d)).max()):
            return None
        zero = np.zeros(n)
        return np.array(
            [[DS(self._basis[i], self._basis[j]) - DS(zero, self._basis[j]) for i in range(n)] for j in range(n)]
        )

    # ------------------------------------------------------------------ pieces
    def _dS_T(self, x, m):
        """Matrices whose column j is (D dτ⁻¹_x · e_j)ᵀ m, for batches x (K, n), m (K, n)."""
        n = self.group.dim
        K = len(x)
        D = self._D_d_inv(np.broadcast_to(x[:, None, :], (K, n, n)), np.broadcast_to(self._basis, (K, n, n)))
        return np.einsum("kjab,ka->kbj", D, m)

    def _derivative(self, xi, sign):
        """L'(ξ) (sign +1) or P'(ξ) (sign −1) for a batch ξ (K, n) (`legendre`)."""
        M = getattr(self, "momentum_matrix", self.inertia)  # 𝕀, or P𝕀 in the sub-Riemannian case
        terms = legendre(self.maps, M, self.h, xi, derivatives=True)
        return terms.leaving_xi if sign > 0 else terms.arriving_xi

    def _hessian(self, xi, v, sign):
        """∂/∂ξ [L'(ξ)ᵀ v] (sign +1) or ∂/∂ξ [P'(ξ)ᵀ v] (sign −1), batch (K, n, n): rows the entries of
        L'ᵀv, columns ξ. With x = s h ξ, (L'ᵀv)_j = (𝕀e_j)ᵀ dτ⁻¹_x v + s h (𝕀ξ)ᵀ (D dτ⁻¹_x·e_j) v, so
        ∂_i(L'ᵀv)_j = s h [(𝕀e_j)ᵀ(D dτ⁻¹_x·e_i)v + (𝕀e_i)ᵀ(D dτ⁻¹_x·e_j)v] + h² (𝕀ξ)ᵀ D²dτ⁻¹(e_j, e_i) v:
        closed form when D²dτ⁻¹ is constant (cay), AutoDiffXd through the maps otherwise (exp)."""
        K, n = xi.shape
        if self._second is not None:
            x = sign * self.h * xi
            D = self._D_d_inv(np.broadcast_to(x[:, None, :], (K, n, n)), np.broadcast_to(self._basis, (K, n, n)))
            A = np.einsum("aj,kiab,kb->kji", self.inertia, D, v)
            B = np.einsum("ka,jiab,kb->kji", xi @ self.inertia, self._second, v)
            return sign * self.h * (A + np.swapaxes(A, 1, 2)) + self.h**2 * B
        seeded = np.empty((K, n), dtype=object)
        for i in range(n):
            unit = np.zeros(n)
            unit[i] = 1.0
            for k in range(K):
                seeded[k, i] = AutoDiffXd(float(xi[k, i]), unit)
        x = sign * self.h * seeded
        S = self._d_inv(x)
        first = np.swapaxes(S, -1, -2) @ self.inertia
        D = self._D_d_inv(np.broadcast_to(x[:, None, :], (K, n, n)), np.broadcast_to(self._basis, (K, n, n)))
        momentum = seeded @ self.inertia
        derivative = first + sign * self.h * np.einsum("kjab,ka->kbj", D, momentum)
        value = np.einsum("kab,ka->kb", derivative, v)  # (L'ᵀ v)_b = Σ_a L'_{ab} v_a
        return np.array([[entry.derivatives() for entry in row] for row in value]).reshape(K, n, n)

    def forces(self, xi: np.ndarray) -> np.ndarray:
        """f̃_0..f̃_N (N+1, n) of (2.26)–(2.28)."""
        I = self.inertia
        terms = legendre(self.maps, I, self.h, xi)
        return node_imbalances(terms.leaving, terms.arriving, I @ self.xi0, I @ self.xiT)

    def reconstruction(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(REC, the products G_0..G_N) with G_k = τ(hξ_0)⋯τ(hξ_{k−1})."""
        steps = self._tau(self.h * xi)
        G = [self.group.identity()]
        for step in steps:
            G.append(G[-1] @ step)
        return self._tau_inv(G[-1] @ self.delta_inv), np.array(G)

    def residual(self, xi: ArrayLike) -> np.ndarray:
        """R(ξ): the (N−1)·n conditions (2.22), then the n conditions (2.23)."""
        return self._evaluate(xi, jacobian=False)[0]

    def jacobian(self, xi: ArrayLike) -> np.ndarray:
        """dR/dξ, (N·n, N·n)."""
        return self._evaluate(xi, jacobian=True)[1]

    def _evaluate(self, xi, jacobian):
        N, n, h = self.N, self.group.dim, self.h
        xi = np.asarray(xi, dtype=float).reshape(N, n)
        f = self.forces(xi)
        Lp, Pp = self._derivative(xi, +1), self._derivative(xi, -1)
        eta = np.einsum("kab,ka->kb", Lp, f[:-1]) - np.einsum("kab,ka->kb", Pp, f[1:])
        S, Sm = self.maps.d_inv_both(h * xi)
        C = np.einsum("kab,ka->kb", S[1:], eta[1:]) - np.einsum("kab,ka->kb", Sm[:-1], eta[:-1])
        rec, G = self.reconstruction(xi)
        R = np.concatenate([C.ravel(), rec])
        if not jacobian:
            return R, None, eta, f
        T = lambda M: np.swapaxes(M, -1, -2)
        # ∂η_k/∂ξ_k, ∂η_k/∂ξ_{k−1}, ∂η_k/∂ξ_{k+1}
        E_same = self._hessian(xi, f[:-1], +1) + T(Lp) @ Lp - self._hessian(xi, f[1:], -1) + T(Pp) @ Pp
        E_before = -T(Lp[1:]) @ Pp[:-1]  # k = 1..N−1
        E_after = -T(Pp[:-1]) @ Lp[1:]  # k = 0..N−2
        dS_eta = h * self._dS_T(h * xi, eta)  # ∂(S(hξ)ᵀη)/∂ξ at fixed η
        dSm_eta = -h * self._dS_T(-h * xi, eta)  # ∂(S(−hξ)ᵀη)/∂ξ at fixed η
        J = np.zeros((N * n, N * n))
        # Row block k = 1..N−1 (condition C_k) has column blocks k−2..k+1:
        # C_k = S_kᵀη_k − Sm_{k−1}ᵀη_{k−1}, with η_k depending on ξ_{k−1}, ξ_k, ξ_{k+1}.
        St, Smt = T(S), T(Sm)
        k = np.arange(1, N)
        bands = {
            0: dS_eta[k] + St[k] @ E_same[k] - Smt[k - 1] @ E_after[k - 1],
            -1: St[k] @ E_before[k - 1] - (dSm_eta[k - 1] + Smt[k - 1] @ E_same[k - 1]),
            1: St[k[:-1]] @ E_after[k[:-1]],
            -2: -Smt[k[1:] - 1] @ E_before[k[1:] - 2],
        }
        rows = J[: (N - 1) * n].reshape(N - 1, n, N, n)
        for offset, rows_k in ((0, k), (-1, k), (1, k[:-1]), (-2, k[1:])):
            if len(rows_k):
                rows[rows_k - 1, :, rows_k + offset, :] = bands[offset]
        # REC rows (Lemma 2): dτ⁻¹_REC · h · Ad_{G_k} · dτ_{hξ_k}
        outer = self._d_inv(rec)
        Ad = self.group.unchecked.Ad(G[:-1])
        blocks = h * outer @ Ad @ self._d(h * xi)
        J[(N - 1) * n :, :] = np.concatenate(list(blocks), axis=1)
        return R, J, eta, f

    # ------------------------------------------------------------------ solving
    def solve(
        self,
        initial_guess: str | DiscreteTrajectory | ArrayLike = "quadratic",
        tolerance: float = 1e-8,
        max_iterations: int = 50,
    ) -> IndirectSolution:
        """Newton's method from ``initial_guess`` ("quadratic", "geodesic", a `DiscreteTrajectory` or ξ
        (N, n)). Converged when |R|∞ ≤ tolerance · max(1, |η|∞, |f̃|∞) for the dynamics rows and
        |REC|∞ ≤ tolerance. (The default 1e-8 stays above the residual that the Jacobian's conditioning lets
        Newton reach at large N: docs/optimization.md, "The indirect method". One more Newton step then
        polishes the converged point, kept if it lowers the residual.)"""
        if isinstance(initial_guess, str):
            initial_guess = kinematic_guess(self, initial_guess)[1]
        xi = np.array(initial_guess.xi if isinstance(initial_guess, DiscreteTrajectory) else initial_guess, dtype=float)
        if xi.shape != (self.N, self.group.dim) or not np.all(np.isfinite(xi)):
            raise ValueError(
                f"initial guess must be a finite ({self.N}, {self.group.dim}) array of velocities, got shape {xi.shape}"
            )
        began = _time.perf_counter()

        def evaluate(x, jacobian):
            R, J, eta, f = self._evaluate(x.reshape(xi.shape), jacobian)
            return R, J, self._measure(R, eta, f)

        x, success, status, iterations = newton(evaluate, xi.ravel(), tolerance, max_iterations)
        xi = x.reshape(xi.shape)
        elapsed = _time.perf_counter() - began
        f = self.forces(xi)
        u = f / self.h
        g = [self.g0]
        for step in self._tau(self.h * xi):
            g.append(g[-1] @ step)
        trajectory = DiscreteTrajectory(np.array(g), xi, u, self.h, "nodal")
        residual = float(np.abs(self.residual(xi)).max()) if np.all(np.isfinite(xi)) else float("inf")
        return IndirectSolution(
            success, status, iterations, elapsed, float(self.h / 2 * np.sum(u**2)), residual, trajectory
        )

    def _measure(self, R, eta, f):
        n = self.group.dim
        scale = max(1.0, float(np.abs(eta).max()), float(np.abs(f).max()))
        return max(float(np.abs(R[:-n]).max(initial=0.0)) / scale, float(np.abs(R[-n:]).max()))


def newton(
    evaluate: Callable[[np.ndarray, bool], tuple[np.ndarray, np.ndarray | None, float]],
    x: np.ndarray,
    tolerance: float,
    max_iterations: int,
) -> tuple[np.ndarray, bool, str, int]:
    """Newton's method on R(x) = 0, globalised Levenberg–Marquardt style (module docstring).

    ``evaluate(x, jacobian)`` returns (R, dR/dx or None, the scaled residual the tolerance applies to).
    Returns (x, converged, status, iterations).
    """
    status, iterations, success = "", 0, False
    damping, uphill, best_norm, best = 0.0, 0, np.inf, None
    with np.errstate(over="ignore", invalid="ignore"):
        R, J, measure = evaluate(x, True)
        for iterations in range(max_iterations + 1):
            if measure <= tolerance:
                success, status = True, f"converged: scaled residual {measure:.2e} in {iterations} Newton iterations"
                try:  # polish: one more Newton step, kept if it helps (down to the rounding floor)
                    polished = x - np.linalg.solve(J, R)
                    if np.linalg.norm(evaluate(polished, False)[0]) < np.linalg.norm(R):
                        x = polished
                except np.linalg.LinAlgError:
                    pass
                break
            if iterations == max_iterations:
                status = f"no convergence in {max_iterations} Newton iterations (scaled residual {measure:.2e})"
                break
            norm = np.linalg.norm(R)
            if norm < best_norm:
                best_norm, best, uphill = norm, (x, R, J, measure), 0
            elif uphill >= 4:  # the watchdog ran out: back to the best point, damped from there
                (x, R, J, measure), norm, uphill = best, best_norm, 0
                damping = max(damping, 1e-6 * np.sum(J * J) / len(R))
            scale = np.sum(J * J) / len(R)  # trace(JᵀJ)/n: the damping's unit; JᵀJ is formed only when damping
            normal = gradient = None
            while True:  # Levenberg–Marquardt
                try:
                    if damping:
                        if normal is None:
                            normal, gradient = J.T @ J, J.T @ R
                        step = np.linalg.solve(normal + damping * np.eye(len(R)), gradient)
                    else:
                        step = np.linalg.solve(J, R)
                except np.linalg.LinAlgError:
                    step = None
                trial = x - step if step is not None else x
                R_trial = evaluate(trial, False)[0] if step is not None else R
                # Accept a step that reduces |R|; or, as a watchdog, a Newton step that keeps |R| within 10x
                # of the best so far, at most 4 times before returning there: on its way into a root Newton
                # may trade a little reconstruction error for a lot of dynamics error.
                trial_norm = np.linalg.norm(R_trial) if step is not None else np.inf
                watchdog = not damping and trial_norm < 10 * best_norm
                if step is not None and np.all(np.isfinite(R_trial)) and (trial_norm < norm or watchdog):
                    uphill += bool(trial_norm >= best_norm)
                    damping = damping / 4 if damping > 1e-12 * scale else 0.0
                    break
                damping = max(4 * damping, 1e-6 * scale)
                if damping > 1e12 * scale:
                    step = None
                    break
            if step is None:
                status = (
                    f"stalled after {iterations} iterations at scaled residual {measure:.2e} (a local minimum of |R|)"
                )
                break
            x = trial
            R, J, measure = evaluate(x, True)
    return x, success, status, iterations


def solve_indirect_with_refinement(
    vehicle: LieGroupVehicle,
    N: int,
    start: tuple[ArrayLike, ArrayLike],
    goal: tuple[ArrayLike, ArrayLike],
    duration: float,
    coarsest: int = 16,
    seed_with_direct: bool = False,
    full_resolution_first: bool = True,
    first_iterations: int = 12,
    stage_iterations: int | None = None,
    **solve_options,
) -> tuple[IndirectSolution, list[IndirectSolution]]:
    """Prop. 2 solved at each of `resolutions(N, coarsest)`, each from the previous solution resampled on
    the group (Sec. 2.9.2): Newton's radius of convergence is small, and a coarse solution puts it
    inside. With ``full_resolution_first`` (default) Newton first tries N itself from the guess, for at
    most ``first_iterations`` steps, and the refinement runs only if that fails (the failed attempt is
    the first entry of the stages). With ``seed_with_direct``, a stage that fails is retried from the
    direct method's solution of the same (nodal-rule) problem at that N (SNOPT), its time included; the
    stage's ``seeded_by_direct`` says so; its own Newton solve then gets ``stage_iterations`` steps (default
    ``first_iterations``: a stage that has not converged by then rarely does, and the direct solution is
    the surer start), otherwise the solve's default. Returns (final solution, stage solutions); a failed
    stage stops the refinement."""
    stages, guess = [], solve_options.pop("initial_guess", "quadratic")
    if full_resolution_first:  # most goals converge at N directly, in a few Newton steps
        attempt = FullyActuatedIndirect(vehicle, N, start, goal, duration=duration).solve(
            initial_guess=guess, max_iterations=first_iterations, **solve_options
        )
        stages.append(attempt)
        if attempt.success:
            return attempt, stages
    levels = resolutions(N, coarsest)
    stage_options = dict(solve_options)
    if seed_with_direct or stage_iterations is not None:
        stage_options.setdefault("max_iterations", first_iterations if stage_iterations is None else stage_iterations)
    for index, n in enumerate(levels):
        problem = FullyActuatedIndirect(vehicle, n, start, goal, duration=duration)
        solution = problem.solve(initial_guess=guess, **stage_options)
        if not solution.success and seed_with_direct:
            from dgmc_drake.optimization.direct import DmocProblem

            direct = DmocProblem(vehicle, n, start, goal, duration=duration, force_rule="nodal").solve("snopt")
            solution = _seeded(solution, direct, problem.solve(initial_guess=direct.trajectory.xi, **solve_options))
        stages.append(solution)
        if not solution.success or index + 1 == len(levels):
            break
        guess = resample(solution.trajectory, problem.group, problem.map, levels[index + 1]).xi
    return stages[-1], stages


def _seeded(failed, direct, retry):
    """The retry of a failed Newton solve from the direct solution ``direct``: its time and iterations
    include the failed attempt's and the direct solver call's, its status says where it started."""
    retry.solve_time_s += failed.solve_time_s + direct.solve_time_s
    retry.iterations += failed.iterations
    retry.status += f" (from the direct solution: {direct.status})"
    retry.seeded_by_direct = True
    return retry


def _check_fully_actuated(vehicle):
    """Prop. 2 assumes F(g, ξ, u) = u (the vehicle's ``force_is_control``)."""
    dim = vehicle.group.dim
    if len(vehicle.control_names) != dim:
        raise ValueError(
            f"Prop. 2 needs a fully actuated vehicle (a control per dimension of {vehicle.group.name}); "
            f"{vehicle.get_name()} has {len(vehicle.control_names)} controls for {dim} dimensions"
        )
    if not vehicle.force_is_control:
        raise ValueError(
            f"Prop. 2 needs the control to be the body force (F = u, no external forces); "
            f"{vehicle.get_name()}'s force model differs"
        )


class UnderactuatedIndirect(FullyActuatedIndirect):
    """Prop. 3 for an underactuated vehicle with a position-dependent external force:
    F(g, ξ, c) = B(φ) u + f_ext(g), c = (u, φ). Two cases:
    - constant control covectors B (e.g. the `Boat` with ``damping=0`` under wind);
    - control parameters φ (the `Helicopter`'s blade angles), when the vehicle gives its covectors
      (`control_covectors(*φ)`) and their derivatives (`control_covector_derivatives(*φ)`).
    Velocity-dependent forces are not covered. Nodal rule, effort Σ_{k=0}^{N} (h/2)|u_k|², fixed end
    states and time step.

    With control parameters, the unknowns gain φ_{0:N}; the inputs are u_k = B(φ_k)ᵀζ_k. The equations
    gain (2.43), the stationarity in φ: Σ_i ⟨f^i(φ_k), ζ_k⟩ Df^i(φ_k)ᵀζ_k = 0, one per parameter per
    node. Tested: the direct nodal helicopter optimum (ζ from Drake's duals) satisfies these to the
    direct solver's accuracy, and Newton polishes it to the same cost. From the interpolated guess,
    Newton converged on one flight to a different, costlier stationary point (docs/optimization.md):
    these are necessary conditions only.

    Unknowns: ξ_{0:N−1} and the multipliers ζ_{0:N} of the node equations; u_k = Bᵀζ_k. Equations,
    from the stationarity of Σ (h/2)|u_k|² + ⟨DEP_k − hBu_k − h f_ext(g_k), ζ_k⟩ + ⟨λ, REC⟩ (our
    derivation, as for Prop. 2):

        DEP_k − h B Bᵀ ζ_k − h f_ext(g_k) = 0,  k = 0..N                                  (2.42)
        (dτ⁻¹_{hξ_k})ᵀ η_k − (dτ⁻¹_{−hξ_{k−1}})ᵀ η_{k−1} = 0,  k = 1..N−1,  REC = 0          (2.40), (2.41)
        η_k = L'(ξ_k)ᵀ ζ_k − P'(ξ_k)ᵀ ζ_{k+1} − h² dτ_{hξ_k}ᵀ Σ_{j>k} Ad_{(τ_k⋯τ_{j−1})⁻¹}ᵀ (D_g f_ext(g_j))ᵀ ζ_j

    with D_g f_ext the derivative along left perturbations g·exp(δ) (the vehicle's ``dF_dg``): one h from the
    impulse h f_ext, one from g_j's change h Ad dτ δ under ξ_k → ξ_k + δ. The sum is the third line of (2.44),
    computed by a backward recursion; ζ is the negative of Drake's dual of the direct nodal problem's node
    constraints (tested). (2N+1)·n equations in as many unknowns, plus (N+1)·p with p control parameters; u_k =
    B(φ_k)ᵀζ_k then. The Jacobian is exact: AutoDiffXd through these formulas, with the REC rows of Lemma 2.

    Prop. 4, the sub-Riemannian case (``velocity_subspace=X``, orthonormal columns spanning 𝔥, m of
    them): ξ_k = X s_k, momenta P𝕀ξ (P = XXᵀ, (2.50)), the node equations along 𝔥 (Xᵀ·(2.42), m
    each, multipliers ζ_k ∈ Rᵐ acting as Xζ_k), and η_k gains X⊥ρ_k with the multipliers ρ_k of ξ_k ∈ 𝔥
    (2.55), so the per-segment unknowns are (s_k, ρ_k) ∈ Rⁿ: N·n + (N+1)·m equations and unknowns.
    """

    def __init__(
        self,
        vehicle: LieGroupVehicle,
        N: int,
        start: tuple[ArrayLike, ArrayLike],
        goal: tuple[ArrayLike, ArrayLike],
        *,
        h: float | None = None,
        duration: float | None = None,
        velocity_subspace: ArrayLike | None = None,
    ) -> None:
        if not isinstance(vehicle, LieGroupVehicle):
            raise TypeError(f"the indirect method needs a Lie-group vehicle (float), got {type(vehicle).__name__}")
        self._check_underactuated(vehicle)
        FullyActuatedIndirect.__init__(self, vehicle, N, start, goal, h=h, duration=duration)
        n = self.group.dim
        self.subspace, self.complement = velocity_subspace_basis(velocity_subspace, n)
        if self.subspace is None:
            self.subspace, self.complement = np.eye(n), np.zeros((n, 0))
        else:
            for name, velocity in (("start", self.xi0), ("goal", self.xiT)):
                if np.abs(self.complement.T @ velocity).max() > 1e-9:
                    raise ValueError(f"{name} velocity {velocity.tolist()} is not in the velocity_subspace")
        self.m = self.subspace.shape[1]
        self.momentum_matrix = self.subspace @ self.subspace.T @ self.inertia

    def _check_underactuated(self, vehicle):
        """Prop. 3 assumes F(g, ξ, c) = B(φ) u + f_ext(g): a ``control_affine`` vehicle whose force does not
        depend on the velocity."""
        if not vehicle.control_affine or vehicle.force_depends_on_velocity:
            raise ValueError(
                f"Prop. 3 needs forces B(φ) u + f_ext(g), control-affine and independent of the velocity; "
                f"{vehicle.get_name()}'s differ (damping? set it to zero)"
            )
        names = list(vehicle.control_names)
        self.parameter_indices = np.array([names.index(p) for p in vehicle.control_parameter_names], dtype=int)
        self.input_indices = np.array([i for i in range(len(names)) if i not in set(self.parameter_indices)], dtype=int)
        self.p = len(self.parameter_indices)
        # With control parameters φ (2.43) the directions are `control_covectors(*φ)`, evaluated per node.
        self.B = None if self.p else np.asarray(vehicle.control_covectors(), float)
        if self.B is not None and np.linalg.matrix_rank(self.B) < len(names):
            raise ValueError(f"{vehicle.get_name()}'s control covectors are linearly dependent: {self.B.tolist()}")

    def _covectors(self, phi):
        """B(φ) (n, c) for one node's parameters (any scalar type)."""
        return np.asarray(self.vehicle.control_covectors(*phi))

    # ------------------------------------------------------------------ residual
    def _split(self, z):
        """(w (N, n) = (s_k, ρ_k) per segment, ζ (N+1, m), φ (N+1, p)); ξ_k = X s_k."""
        N, n, m = self.N, self.group.dim, self.m
        w = z[: N * n].reshape(N, n)
        zeta = z[N * n : N * n + (N + 1) * m].reshape(N + 1, m)
        phi = z[N * n + (N + 1) * m :].reshape(N + 1, self.p)
        return w, zeta, phi

    def _velocities(self, w):
        return w[:, : self.m] @ self.subspace.T

    def _inputs(self, zeta_tilde, phi):
        """u_k = B(φ_k)ᵀ ζ̃_k at every node (the effort-optimal inputs, ∂H/∂u = 0)."""
        if not self.p:
            return zeta_tilde @ self.B
        return np.array([self._covectors(phi[k]).T @ zeta_tilde[k] for k in range(len(zeta_tilde))])

    def _residual_parts(self, w, multipliers, phi=None):
        """(E1 (N+1, m), E2 (N+1, p), C (N−1, n), DEP, η) for any scalar type: (2.42), (2.43) and (2.40)
        ((2.53) and (2.55) with ρ in the sub-Riemannian case)."""
        N, n, h, I = self.N, self.group.dim, self.h, self.momentum_matrix
        xi = self._velocities(w)
        zeta = multipliers @ self.subspace.T  # ζ̃_k = X ζ_k
        S, Sm = self.maps.d_inv_both(h * xi)
        T = lambda M: np.swapaxes(M, -1, -2)
        terms = legendre(self.maps, I, h, xi)
        dep = node_imbalances(terms.leaving, terms.arriving, I @ self.xi0, I @ self.xiT)
        steps = self._tau(h * xi)
        g = [self.g0]
        for step in steps:
            g.append(g[-1] @ step)
        zero_v, zero_c = np.zeros(n), np.zeros(len(self.vehicle.control_names))
        external, derivative = [], []
        for g_k in g:
            F, dF_dg, _ = self.vehicle.body_force(
                g_k, zero_v, zero_c
            )  # f_ext: every input zero (φ acts only through u)
            external.append(F)
            derivative.append(dF_dg)
        if self.p:
            pushed, E2 = [], []
            for k in range(N + 1):
                B = self._covectors(phi[k])
                u = B.T @ zeta[k]
                pushed.append(B @ u)
                D = np.asarray(self.vehicle.control_covector_derivatives(*phi[k]))  # (n, c, p)
                E2.append(np.array([u @ (D[:, :, j].T @ zeta[k]) for j in range(self.p)]))  # (2.43)
            E1 = (dep - h * np.array(pushed) - h * np.array(external)) @ self.subspace
            E2 = np.array(E2)
        else:
            E1 = (dep - h * zeta @ (self.B @ self.B.T).T - h * np.array(external)) @ self.subspace
            E2 = np.zeros((N + 1, 0), dtype=E1.dtype)
        inverse_Ad = T(self.group.unchecked.Ad(self.group.unchecked.inverse(steps)))  # Ad_{τ_k⁻¹}ᵀ
        tail = [None] * N
        carry = np.zeros(n, dtype=zeta.dtype)
        for k in range(N - 1, -1, -1):
            carry = inverse_Ad[k] @ (derivative[k + 1].T @ zeta[k + 1] + carry)
            tail[k] = carry
        Lp, Pp = self._derivative(xi, +1), self._derivative(xi, -1)
        eta = (
            np.einsum("kab,ka->kb", Lp, zeta[:-1])
            - np.einsum("kab,ka->kb", Pp, zeta[1:])
            - h**2 * np.einsum("kab,ka->kb", self._d(h * xi), np.array(list(tail)))
        )
        if self.m < n:  # the constraint multipliers ρ_k along 𝔥⊥ (2.55)
            eta = eta + w[:, self.m :] @ self.complement.T
        C = np.einsum("kab,ka->kb", S[1:], eta[1:]) - np.einsum("kab,ka->kb", Sm[:-1], eta[:-1])
        return E1, E2, C, dep, eta

    def _evaluate_z(self, z, jacobian):
        N, n, h = self.N, self.group.dim, self.h
        w, zeta, phi = self._split(np.asarray(z, dtype=float))
        xi = self._velocities(w)
        rec, G = self.reconstruction(xi)
        if not jacobian:
            E1, E2, C, dep, eta = self._residual_parts(w, zeta, phi)
            return np.concatenate([E1.ravel(), E2.ravel(), C.ravel(), rec]), None, (dep, eta)
        seeded = np.array([AutoDiffXd(v, row) for v, row in zip(z, np.eye(len(z)))], dtype=object)
        w_ad, zeta_ad, phi_ad = self._split(seeded)
        E1, E2, C, dep, eta = self._residual_parts(w_ad, zeta_ad, phi_ad)
        rows = np.concatenate([E1.ravel(), E2.ravel(), C.ravel()])
        values = np.array([r.value() for r in rows])
        J = np.zeros((len(z), len(z)))
        J[: len(rows)] = np.array([r.derivatives() if len(r.derivatives()) else np.zeros(len(z)) for r in rows])
        outer = self._d_inv(rec)
        blocks = h * outer @ self.group.unchecked.Ad(G[:-1]) @ self._d(h * xi) @ self.subspace  # d/ds_k; 0 along ρ_k
        blocks = np.concatenate([blocks, np.zeros((N, n, n - self.m))], axis=2)
        J[len(rows) :, : N * n] = np.concatenate(list(blocks), axis=1)
        scalar = lambda a: np.vectorize(lambda v: v.value() if isinstance(v, AutoDiffXd) else float(v))(a)
        return np.concatenate([values, rec]), J, (scalar(dep), scalar(eta))

    def residual(self, z: ArrayLike) -> np.ndarray:
        return self._evaluate_z(z, False)[0]

    def jacobian(self, z: ArrayLike) -> np.ndarray:
        return self._evaluate_z(z, True)[1]

    def initial_unknowns(self, method: str = "quadratic") -> np.ndarray:
        """(ξ, ζ) from the direct nodal guess: its ξ, and ζ_k = B(BᵀB)⁻¹u_k for its matched controls."""
        from dgmc_drake.optimization.initialization import with_matching_controls

        g, xi, h = kinematic_guess(self, method)
        guess = with_matching_controls(self, g, xi, h)
        w = np.concatenate([xi @ self.subspace, np.zeros((self.N, self.group.dim - self.m))], axis=1)
        return self._pack(w, guess.controls)

    def _pack(self, w, controls, zeta_tilde=None):
        """z from per-segment w, node controls (u, φ) in the vehicle's order, and ζ̃ (default: the least-
        squares multipliers with u_k = B(φ_k)ᵀζ̃_k)."""
        if self.p:
            phi = controls[:, self.parameter_indices]
            if zeta_tilde is None:
                zeta_tilde = np.array(
                    [np.linalg.pinv(self._covectors(f).T) @ u for f, u in zip(phi, controls[:, self.input_indices])]
                )
        else:
            phi = np.zeros((self.N + 1, 0))
            if zeta_tilde is None:
                zeta_tilde = controls @ np.linalg.pinv(self.B)
        return np.concatenate([w.ravel(), (zeta_tilde @ self.subspace).ravel(), phi.ravel()])

    def unknowns_from_direct(self, solver: str = "snopt") -> tuple[np.ndarray, DmocSolution]:
        """(ξ, ζ) from the direct nodal problem's solution: its ξ, and ζ = ∓ the duals of its node
        constraints (the sign that makes the residual smaller: solvers differ in their convention)."""
        from dgmc_drake.optimization.direct import DmocProblem

        subspace = None if self.m == self.group.dim else self.subspace
        problem = DmocProblem(
            self.vehicle, self.N, self.start, self.goal, h=self.h, force_rule="nodal", velocity_subspace=subspace
        )
        solution = problem.solve(solver)
        duals = problem.node_duals(solution.result)
        w = np.concatenate(
            [solution.trajectory.xi @ self.subspace, np.zeros((self.N, self.group.dim - self.m))], axis=1
        )
        phi = solution.trajectory.controls[:, self.parameter_indices] if self.p else np.zeros((self.N + 1, 0))
        candidates = [np.concatenate([w.ravel(), sign * duals.ravel(), phi.ravel()]) for sign in (-1, 1)]
        # ρ (sub-Riemannian) is not among Drake's duals: it starts at 0 and Newton finds it.
        return min(candidates, key=lambda z: np.abs(self.residual(z)).max()), solution

    def solve(
        self,
        initial_guess: str | ArrayLike = "quadratic",
        tolerance: float = 1e-8,
        max_iterations: int = 50,
        seed_with_direct: bool = False,
    ) -> IndirectSolution:
        """Newton (`newton`) from ``initial_guess``: "quadratic", "geodesic" or the unknowns z = (ξ, ζ).
        With ``seed_with_direct``, a failed Newton solve is retried from `unknowns_from_direct` (the
        direct solver call's time counts, and ``seeded_by_direct`` says so)."""
        solution = self._solve(initial_guess, tolerance, max_iterations)
        if not solution.success and seed_with_direct:
            z, direct = self.unknowns_from_direct()
            solution = _seeded(solution, direct, self._solve(z, tolerance, max_iterations))
        return solution

    def _solve(self, initial_guess, tolerance, max_iterations):
        z = (
            self.initial_unknowns(initial_guess)
            if isinstance(initial_guess, str)
            else np.asarray(initial_guess, dtype=float)
        )
        size = self.N * self.group.dim + (self.N + 1) * (self.m + self.p)
        if z.shape != (size,) or not np.all(np.isfinite(z)):
            raise ValueError(f"initial guess must be the finite unknowns ((s, ρ), ζ, φ) of length {size}")
        n = self.group.dim
        began = _time.perf_counter()

        def evaluate(x, jacobian):
            R, J, (dep, eta) = self._evaluate_z(x, jacobian)
            scale = max(1.0, float(np.abs(dep).max()), float(np.abs(eta).max()))
            return R, J, max(float(np.abs(R[:-n]).max()) / scale, float(np.abs(R[-n:]).max()))

        z, success, status, iterations = newton(evaluate, z, tolerance, max_iterations)
        elapsed = _time.perf_counter() - began
        w, zeta, phi = self._split(z)
        xi = self._velocities(w)
        u = self._inputs(zeta @ self.subspace.T, phi)
        controls = np.zeros((self.N + 1, len(self.vehicle.control_names)))
        controls[:, self.input_indices] = u
        controls[:, self.parameter_indices] = phi
        g = [self.g0]
        for step in self._tau(self.h * xi):
            g.append(g[-1] @ step)
        trajectory = DiscreteTrajectory(np.array(g), xi, controls, self.h, "nodal")
        residual = float(np.abs(self.residual(z)).max()) if np.all(np.isfinite(z)) else float("inf")
        return IndirectSolution(
            success,
            status,
            iterations,
            elapsed,
            float(self.h / 2 * np.sum(u**2)),
            residual,
            trajectory,
            multipliers=zeta,
            control_parameters=phi,
        )
