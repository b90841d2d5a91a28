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

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgmc_drake import checks
from dgmc_drake.mechanics.euler_poincare import force_along_segment, midpoint, midpoint_momenta

if TYPE_CHECKING:
    from collections.abc import Callable
    from typing import TypeVar

    from numpy.typing import ArrayLike

    from dgmc_drake.lie.group import LieGroup

    ForceModel = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    """A force model ``force(g, xi) -> (F, dF_dg, dF_dxi)`` (module docstring)."""
    _Values = TypeVar("_Values")


class ConvergenceError(RuntimeError):
    """Newton's method did not solve the implicit momentum equation: no state is returned."""


def require_finite(values: _Values, what: str, source: object) -> _Values:
    """Raises `ConvergenceError` if the floats (or AutoDiffXd values) ``values`` hold NaN or ±inf: an
    integrator never returns, nor iterates on, a non-finite state. ``what`` names the quantity and
    ``source`` the integrator or vehicle in the message."""
    numeric = checks.numeric_values(values)
    if numeric is not None and not np.all(np.isfinite(numeric)):
        raise ConvergenceError(
            f"{source}: the step diverged ({what} is not finite); reduce h or check the forces and controls"
        )
    return values


def _newton_step(jacobian, residual, source):
    """The Newton correction J⁻¹r (r of floats, or of AutoDiffXd for the implicit-function-theorem
    correction), or `ConvergenceError` if the Jacobian is singular (a non-finite one makes the next
    residual non-finite, which the iterations refuse)."""
    try:
        if np.asarray(residual).dtype == object:
            return np.linalg.inv(jacobian) @ residual
        return np.linalg.solve(jacobian, residual)
    except np.linalg.LinAlgError:
        raise ConvergenceError(
            f"{source}: Newton's method hit a singular Jacobian; reduce h or check the forces"
        ) from None


def no_force(dim: int) -> ForceModel:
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

    def __init__(
        self,
        group: LieGroup,
        inertia: ArrayLike,
        h: float,
        tau: str = "cay",
        tolerance: float = 1e-14,
        max_iterations: int = 30,
    ) -> None:
        self.group = group
        self.tau = group.tau(tau)
        self.inertia = checks.inertia(inertia, group.dim)
        self.inertia_inv = np.linalg.inv(self.inertia)
        self.h = checks.time_step(h, "h")
        self.tolerance = checks.positive(tolerance, "tolerance")
        self.max_iterations = checks.positive_integer(max_iterations, "max_iterations")
        self._maps = self.tau.unchecked

    def __repr__(self):
        return f"LieGroupIntegrator({self.group.name}, tau={self.tau.name!r}, h={self.h})"

    def step(
        self, g: ArrayLike, nu: ArrayLike, force: ForceModel | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns (g_{k+1}, ν_{k+1}, ξ_k) from (g_k, ν_k) under the segment force model `force`.

        On AutoDiffXd object arrays (g, ν, and whatever the force model closes over) Newton runs on the
        values and the derivatives come from the implicit function theorem: one Newton correction
        evaluated on AutoDiffXd at the converged ξ gives dξ = −J⁻¹ ∂r, exactly.
        """
        g = self.group.checked_element(g, "g")
        nu = self.group.checked_algebra(nu, "nu")
        if g.ndim != 2 or nu.ndim != 1:
            raise ValueError(
                f"step takes one state: g of shape (n, n) and nu of shape (k,), got {g.shape} and {nu.shape}"
            )
        force = force or no_force(self.group.dim)
        autodiff = g.dtype == object or nu.dtype == object
        g_value, nu_value = (checks.numeric_values(g), checks.numeric_values(nu)) if autodiff else (g, nu)
        float_force = (lambda g_, xi_: tuple(checks.numeric_values(v) for v in force(g_, xi_))) if autodiff else force
        xi, parts = self._solve(g_value, nu_value, float_force)
        F = parts[1]
        if autodiff:  # the implicit-function-theorem correction, on AutoDiffXd
            xi = xi - _newton_step(self._jacobian(xi, parts), self._residual(g, nu, xi, force)[0], self)
            F = force(midpoint(self._maps, g, self.h, xi).configuration, xi)[0]
        g_next = require_finite(g @ self._maps.tau(self.h * xi), "the next configuration", self)
        arriving = midpoint_momenta(self._maps, self.inertia, self.h, xi, F).arriving
        return g_next, require_finite(self.inertia_inv @ arriving, "the next velocity", self), xi

    def _residual(self, g, nu, xi, force):
        """(μ⁻(ξ) − 𝕀ν, (midpoint geometry, F, dF/dδ, dF/dξ)) for the segment velocity ξ."""
        mid = midpoint(self._maps, g, self.h, xi)
        F, dF_dmid, dF_dxi = force(mid.configuration, xi)
        leaving = midpoint_momenta(self._maps, self.inertia, self.h, xi, F).leaving
        return leaving - self.inertia @ nu, (mid, F, dF_dmid, dF_dxi)

    def _jacobian(self, xi, parts):
        """∂(residual)/∂ξ (`midpoint_momenta`, the force's dependence through the midpoint included)."""
        mid, F, dF_dmid, dF_dxi = parts
        force_xi, _ = force_along_segment(mid.tangent, self.h, xi, dF_dmid, dF_dxi)
        return midpoint_momenta(self._maps, self.inertia, self.h, xi, F, force_xi).leaving_xi

    def _solve(self, g, nu, force):
        """Newton's method on floats: the converged ξ, with the residual's parts there."""
        half = self.h / 2
        momentum = self.inertia @ nu
        # Predictor: ξ_k ≈ ν(t_k + h/2), half an Euler step of 𝕀ν̇ = ad*_ν 𝕀ν + F (2.3); its O(h²)
        # error saves Newton one or two iterations over starting from ν.
        with np.errstate(over="ignore", invalid="ignore"):
            xi = nu + half * (self.inertia_inv @ (self.group.unchecked.ad(nu).T @ momentum + force(g, nu)[0]))
            residual, parts = self._residual(g, nu, xi, force)
            return self._iterate(g, nu, xi, residual, parts, momentum, force)

    def _iterate(self, g, nu, xi, residual, parts, momentum, force):
        """The Newton iteration of `_solve` from its predictor ξ; a non-finite iterate is a `ConvergenceError`."""
        half = self.h / 2
        for _ in range(self.max_iterations):
            require_finite(residual, "the momentum residual", self)  # a non-finite ξ or force shows here
            scale = max(
                1.0,
                np.abs(momentum).max(),
                np.abs(residual + momentum + half * parts[1]).max(),
                half * np.abs(parts[1]).max(),
            )
            if np.abs(residual).max() <= self.tolerance * scale:
                return xi, parts
            step = _newton_step(self._jacobian(xi, parts), residual, self)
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
            residual, parts = trial
        raise ConvergenceError(
            f"{self}: Newton's method did not solve the momentum equation in {self.max_iterations} iterations "
            f"(residual {np.abs(residual).max():.3g}, tolerance {self.tolerance * scale:.3g}) from nu={nu.tolist()}; "
            "reduce h or check the forces"
        )

    def energy(self, nu: np.ndarray) -> float:
        """½ νᵀ𝕀ν, the kinetic energy at a node."""
        return 0.5 * nu @ self.inertia @ nu

    def spatial_momentum(self, g: ArrayLike, nu: ArrayLike) -> np.ndarray:
        """Ad*_{g⁻¹} 𝕀ν = Ad_{g⁻¹}ᵀ 𝕀ν: conserved without forces (discrete Noether)."""
        return self.group.Ad(self.group.inverse(g)).T @ (self.inertia @ nu)


def step_batch(
    integrator: LieGroupIntegrator, g: ArrayLike, nu: ArrayLike, force: ForceModel
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`LieGroupIntegrator.step` for a batch of independent states, vectorised over the batch (floats).

    ``g`` (m, n, n) and ``nu`` (m, k) are m states; ``force(g, xi)`` is a batched force model returning
    (F (m, k), dF/dδ (m, k, k), dF/dξ (m, k, k)) for configurations (m, n, n) and velocities (m, k). Each
    state's Newton iteration is the one of `LieGroupIntegrator.step` (same predictor, residual, Jacobian
    and tolerance; without backtracking, as every full step of a well-posed step reduces the residual
    near the solution); a state whose iteration has not converged after ``max_iterations`` raises
    `ConvergenceError`. Returns (g_{k+1} (m, n, n), ν_{k+1} (m, k), ξ_k (m, k))."""
    it = integrator
    g, nu = checks.as_array(g, "g"), checks.as_array(nu, "nu")
    if g.dtype == object or nu.dtype == object or g.ndim != 3 or nu.ndim != 2 or len(g) != len(nu):
        raise ValueError(
            f"step_batch takes float g of shape (m, n, n) and nu of shape (m, k), got {g.shape} and {nu.shape}"
        )
    with np.errstate(over="ignore", invalid="ignore"):
        return _step_batch(it, g, nu, force)


def _step_batch(it, g, nu, force):
    """The Newton iteration of `step_batch` on checked arrays."""
    h, I, maps = it.h, it.inertia, it._maps
    momentum = nu @ I.T
    ad_nu = it.group.unchecked.ad(nu)
    xi = nu + h / 2 * ((np.einsum("mji,mj->mi", ad_nu, momentum) + force(g, nu)[0]) @ it.inertia_inv.T)
    for _ in range(it.max_iterations + 1):
        mid = midpoint(maps, g, h, xi)
        F, dF_dmid, dF_dxi = force(mid.configuration, xi)
        force_xi, _ = force_along_segment(mid.tangent, h, xi, dF_dmid, dF_dxi)
        terms = midpoint_momenta(maps, I, h, xi, F, force_xi)
        residual = require_finite(terms.leaving - momentum, "the momentum residual", it)
        scale = np.maximum(
            np.maximum(1.0, np.abs(momentum).max(-1)),
            np.maximum(np.abs(terms.leaving + h / 2 * F).max(-1), h / 2 * np.abs(F).max(-1)),
        )
        converged = np.abs(residual).max(-1) <= it.tolerance * scale
        if converged.all():
            return (
                require_finite(g @ maps.tau(h * xi), "the next configuration", it),
                require_finite(terms.arriving @ it.inertia_inv.T, "the next velocity", it),
                xi,
            )
        step = _newton_step(terms.leaving_xi, residual[..., None], it)[..., 0]
        xi = xi - np.where(converged[:, None], 0.0, step)
    raise ConvergenceError(
        f"{it}: Newton's method did not solve the momentum equation for {int((~converged).sum())} of "
        f"{len(g)} states in {it.max_iterations} iterations (largest residual {np.abs(residual).max():.3g}); "
        "reduce h or check the forces"
    )
