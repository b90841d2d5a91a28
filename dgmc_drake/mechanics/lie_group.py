"""The forced discrete Euler–Poincaré (LDAP) integrator on a Lie group (thesis Sec. 2.3, 2.7).

Reduced Lagrangian ℓ(ξ) = ½⟨𝕀ξ, ξ⟩ with 𝕀 symmetric positive definite. Over segment k (from g_k to
g_{k+1} = g_k τ(hξ_k), (2.9)) the discrete Legendre transforms are

    μ⁻(ξ_k) = (dτ⁻¹_{hξ_k})ᵀ 𝕀ξ_k − f_k⁻        (momentum at g_k, leaving)
    μ⁺(ξ_k) = (dτ⁻¹_{−hξ_k})ᵀ 𝕀ξ_k + f_k⁺       (momentum at g_{k+1}, arriving)

and the discrete Euler–Poincaré equations (2.7) say that they agree at every node: μ⁻(ξ_k) = μ⁺(ξ_{k−1}),
with f̃_k = f⁺_{k−1} + f⁻_k (2.6). The boundary conditions (2.11)–(2.12) are the same statement at the ends
with the continuous momenta 𝕀ξ(0), 𝕀ξ(T). So the state at node k is (g_k, ν_k) with 𝕀ν_k the node
momentum: ν_k is the body velocity at t_k (ν_0 = ξ(0)), and one step solves the implicit momentum
equation μ⁻(ξ_k) = 𝕀ν_k for ξ_k by Newton's method, then sets 𝕀ν_{k+1} = μ⁺(ξ_k).

Forces follow the midpoint rule of Sec. 2.4.2: the segment force F_k is evaluated at the segment's
midpoint g_{k+½} = g_k τ(hξ_k/2) with the segment velocity ξ_k, and split equally, f⁻_k = f⁺_k = (h/2)F_k.
F_k is a body covector in 𝔤*: controls along control covectors, gravity and other position-dependent
forces, velocity-dependent dissipation (Sec. 2.7, 2.10.3). A force model is a callable
``force(g, xi) -> (F, dF_dg, dF_dxi)`` with dF_dg the derivative along left perturbations g·exp(δ).
"""

import numpy as np

from dgmc_drake.lie import _checks


class ConvergenceError(RuntimeError):
    """Newton's method did not solve the implicit momentum equation: no state is returned."""


def check_inertia(inertia, dim, name="inertia"):
    """A symmetric positive definite (dim, dim) float matrix, or a `ValueError` naming it."""
    matrix = _checks.as_array(inertia, name)
    if matrix.dtype == object or matrix.shape != (dim, dim):
        raise ValueError(f"{name} must be a ({dim}, {dim}) float matrix, got shape {matrix.shape}")
    if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=1e-12 * np.abs(matrix).max()):
        raise ValueError(f"{name} must be symmetric, got {matrix.tolist()}")
    smallest = np.linalg.eigvalsh(matrix).min()
    if smallest <= 0:
        raise ValueError(f"{name} must be positive definite, but has eigenvalue {smallest:.6g}: {matrix.tolist()}")
    return matrix


check_positive = _checks.positive
check_positive_integer = _checks.positive_integer
check_fraction = _checks.fraction


def no_force(dim):
    """The zero force model."""
    zero, zeros = np.zeros(dim), np.zeros((dim, dim))
    return lambda g, xi: (zero, zeros, zeros)


class LieGroupIntegrator:
    """One-step map (g_k, ν_k) ↦ (g_{k+1}, ν_{k+1}) of the forced discrete Euler–Poincaré equations.

    Args:
        group: a `dgmc_drake.lie` group (SO3, SE2, SE3 or a MatrixGroup).
        inertia: 𝕀 as a (k, k) symmetric positive definite matrix.
        h: the time step (> 0).
        tau: "cay" or "exp".
        tolerance: Newton stops when |residual|∞ ≤ tolerance · (momentum scale).
        max_iterations: Newton iteration cap; beyond it a `ConvergenceError` is raised.
    """

    def __init__(self, group, inertia, h, tau="cay", tolerance=1e-14, max_iterations=30):
        self.group = group
        self.tau = group.tau(tau)
        self.inertia = check_inertia(inertia, group.dim)
        self.inertia_inv = np.linalg.inv(self.inertia)
        self.h = check_positive(h, "h")
        self.tolerance = check_positive(tolerance, "tolerance")
        self.max_iterations = check_positive_integer(max_iterations, "max_iterations")
        name = self.tau.name
        self._tau = getattr(group, f"_{name}")
        self._d = getattr(group, f"_d{name}")
        self._d_inv = getattr(group, f"_d{name}_inv")
        self._D_d_inv = getattr(group, f"_D_d{name}_inv")
        self._basis = np.eye(group.dim)

    def __repr__(self):
        return f"LieGroupIntegrator({self.group.name}, tau={self.tau.name!r}, h={self.h})"

    def _leaving_jacobian(self, xi, A):
        # ∂/∂ξ_j [A(hξ)ᵀ 𝕀ξ] = A(hξ)ᵀ 𝕀 e_j + h (D dτ⁻¹_{hξ}·e_j)ᵀ 𝕀ξ.
        derivatives = self._D_d_inv(np.broadcast_to(self.h * xi, self._basis.shape), self._basis)
        momentum = self.inertia @ xi
        columns = np.swapaxes(derivatives, -1, -2) @ momentum
        return A.T @ self.inertia + self.h * columns.T

    def step(self, g, nu, force=None):
        """Returns (g_{k+1}, ν_{k+1}, ξ_k) from (g_k, ν_k) under the segment force model `force`.

        On AutoDiffXd object arrays (g, ν, and whatever the force model closes over) Newton runs on the
        values and the derivatives come from the implicit function theorem: one Newton correction
        evaluated on AutoDiffXd at the converged ξ gives dξ = −J⁻¹ ∂r, exactly.
        """
        g = self.group.checked_element(g, "g")
        nu = self.group.checked_algebra(nu, "nu")
        if g.ndim != 2 or nu.ndim != 1:
            raise ValueError(f"step takes one state: g of shape (n, n) and nu of shape (k,), got {g.shape} and {nu.shape}")
        force = force or no_force(self.group.dim)
        autodiff = g.dtype == object or nu.dtype == object
        g_value, nu_value = (_checks.numeric_values(g), _checks.numeric_values(nu)) if autodiff else (g, nu)
        float_force = (lambda g_, xi_: tuple(_checks.numeric_values(v) for v in force(g_, xi_))) if autodiff else force
        xi, A, F, dF_dg, dF_dxi = self._solve(g_value, nu_value, float_force)
        if autodiff:  # the implicit-function-theorem correction, on AutoDiffXd
            jacobian = self._jacobian(xi, A, F, dF_dg, dF_dxi)
            xi = xi - np.linalg.inv(jacobian) @ self._residual(g, nu, xi, force)[0]
            F = force(g @ self._tau(self.h / 2 * xi), xi)[0]
        g_next = g @ self._tau(self.h * xi)
        arriving = self._d_inv(-self.h * xi).T @ (self.inertia @ xi) + self.h / 2 * F
        return g_next, self.inertia_inv @ arriving, xi

    def _residual(self, g, nu, xi, force):
        """(μ⁻(ξ) − (h/2)F − 𝕀ν, A, F and its Jacobians) for the segment velocity ξ."""
        half = self.h / 2
        A = self._d_inv(self.h * xi)
        F, dF_dg, dF_dxi = force(g @ self._tau(half * xi), xi)
        return A.T @ (self.inertia @ xi) - half * F - self.inertia @ nu, A, F, dF_dg, dF_dxi

    def _jacobian(self, xi, A, F, dF_dg, dF_dxi):
        """∂(residual)/∂ξ; along ξ, g_mid moves as g_mid·exp((h/2) dτ_{−hξ/2} dξ) (the left-trivialised
        tangent of τ)."""
        half = self.h / 2
        return self._leaving_jacobian(xi, A) - half * (dF_dxi + dF_dg @ (half * self._d(-half * xi)))

    def _solve(self, g, nu, force):
        """Newton's method on floats: the converged ξ, with (A, F, dF/dδ, dF/dξ) there."""
        half = self.h / 2
        momentum = self.inertia @ nu
        # Predictor: ξ_k ≈ ν(t_k + h/2), half an Euler step of 𝕀ν̇ = ad*_ν 𝕀ν + F (2.3); its O(h²)
        # error saves Newton one or two iterations over starting from ν.
        xi = nu + half * (self.inertia_inv @ (self.group._ad(nu).T @ momentum + force(g, nu)[0]))
        residual, A, F, dF_dg, dF_dxi = self._residual(g, nu, xi, force)
        for _ in range(self.max_iterations):
            scale = max(1.0, np.abs(momentum).max(), np.abs(A.T @ (self.inertia @ xi)).max(), half * np.abs(F).max())
            if np.abs(residual).max() <= self.tolerance * scale:
                return xi, A, F, dF_dg, dF_dxi
            step = np.linalg.solve(self._jacobian(xi, A, F, dF_dg, dF_dxi), residual)
            # Backtracking on |r|: the full Newton step is taken whenever it reduces the residual (always
            # near the solution); far from it (large h, strongly configuration-dependent forces) halving
            # keeps the iteration from running off.
            size = np.linalg.norm(residual)
            for _ in range(30):
                trial = self._residual(g, nu, xi - step, force)
                if np.linalg.norm(trial[0]) < size:
                    break
                step = step / 2
            else:  # no decrease: take the smallest step, with its own residual
                trial = self._residual(g, nu, xi - step, force)
            xi = xi - step
            residual, A, F, dF_dg, dF_dxi = trial
        raise ConvergenceError(
            f"{self}: Newton's method did not solve the momentum equation in {self.max_iterations} iterations "
            f"(residual {np.abs(residual).max():.3g}, tolerance {self.tolerance * scale:.3g}) from nu={nu.tolist()}; "
            "reduce h or check the forces"
        )

    def energy(self, nu):
        """½ νᵀ𝕀ν, the kinetic energy at a node."""
        return 0.5 * nu @ self.inertia @ nu

    def spatial_momentum(self, g, nu):
        """Ad*_{g⁻¹} 𝕀ν = Ad_{g⁻¹}ᵀ 𝕀ν: conserved without forces (discrete Noether)."""
        return self.group.Ad(self.group.inverse(g)).T @ (self.inertia @ nu)


def step_batch(integrator, g, nu, force):
    """`LieGroupIntegrator.step` for a batch of independent states, vectorised over the batch (floats).

    ``g`` (m, n, n) and ``nu`` (m, k) are m states; ``force(g, xi)`` is a batched force model returning
    (F (m, k), dF/dδ (m, k, k), dF/dξ (m, k, k)) for configurations (m, n, n) and velocities (m, k). Each
    state's Newton iteration is the one of `LieGroupIntegrator.step` (same predictor, residual, Jacobian
    and tolerance; without backtracking, as every full step of a well-posed step reduces the residual
    near the solution); a state whose iteration has not converged after ``max_iterations`` raises
    `ConvergenceError`. Returns (g_{k+1} (m, n, n), ν_{k+1} (m, k), ξ_k (m, k))."""
    it = integrator
    g, nu = np.asarray(g, float), np.asarray(nu, float)
    if g.ndim != 3 or nu.ndim != 2 or len(g) != len(nu):
        raise ValueError(f"step_batch takes g of shape (m, n, n) and nu of shape (m, k), got {g.shape} and {nu.shape}")
    h, half, I = it.h, it.h / 2, it.inertia
    momentum = nu @ I.T
    ad_nu = it.group._ad(nu)
    xi = nu + half * ((np.einsum("mji,mj->mi", ad_nu, momentum) + force(g, nu)[0]) @ it.inertia_inv.T)
    basis = it._basis
    for _ in range(it.max_iterations + 1):
        A = it._d_inv(h * xi)
        F, dF_dg, dF_dxi = force(g @ it._tau(half * xi), xi)
        leaving = np.einsum("mji,mj->mi", A, xi @ I.T)
        residual = leaving - half * F - momentum
        scale = np.maximum(np.maximum(1.0, np.abs(momentum).max(-1)), np.maximum(np.abs(leaving).max(-1), half * np.abs(F).max(-1)))
        converged = np.abs(residual).max(-1) <= it.tolerance * scale
        if converged.all():
            g_next = g @ it._tau(h * xi)
            arriving = np.einsum("mji,mj->mi", it._d_inv(-h * xi), xi @ I.T) + half * F
            return g_next, arriving @ it.inertia_inv.T, xi
        derivatives = it._D_d_inv(np.broadcast_to((h * xi)[:, None, :], xi.shape[:1] + basis.shape), basis)
        columns = np.swapaxes(derivatives, -1, -2) @ (xi @ I.T)[:, None, :, None]
        jacobian = np.swapaxes(A, -1, -2) @ I + h * np.swapaxes(columns[..., 0], -1, -2)
        jacobian = jacobian - half * (dF_dxi + dF_dg @ (half * it._d(-half * xi)))
        step = np.linalg.solve(jacobian, residual[..., None])[..., 0]
        xi = xi - np.where(converged[:, None], 0.0, step)
    raise ConvergenceError(f"{it}: Newton's method did not solve the momentum equation for {int((~converged).sum())} of "
                           f"{len(g)} states in {it.max_iterations} iterations (largest residual {np.abs(residual).max():.3g}); "
                           "reduce h or check the forces")
