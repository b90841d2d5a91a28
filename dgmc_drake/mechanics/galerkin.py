"""Galerkin variational integrators of order 2s on a Lie group: the high-order discretisation of DMOC.

The discrete Euler–Poincaré integrator of `dgmc_drake.mechanics.lie_group` takes the discrete Lagrangian
L_d = h ℓ(τ⁻¹(g_k⁻¹g_{k+1})/h) and the midpoint force rule: second order. A Galerkin discrete Lagrangian
(Marsden & West 2001, Sec. 2.2.6; on Lie groups in the τ-chart at g_k) is of order 2s instead:

- Over segment k the curve is g(t) = g_k τ(θ(t)), θ a polynomial of degree s in t ∈ [t_k, t_k + h]
  through the s + 1 equally spaced nodes θ(0) = 0, θ(h/s)·… = h β_1, …, h β_{s−1} and θ(h) = Θ_k = h ξ_k
  (so g_{k+1} = g_k τ(h ξ_k), the reconstruction (2.9) as before). The s − 1 vectors β_j (velocity-like,
  θ/h) are the segment's internal unknowns.
- Its body velocity ξ(t) = g⁻¹ġ = dτ_{−θ(t)} θ̇(t), and the action S_k = h Σ_i w_i ℓ(ξ(c_i h)) by the s-point
  Gauss–Legendre rule (nodes c_i, weights w_i on [0, 1]).
- Forces by the same rule: the virtual work of a body force F(t) over the segment,
  ∫⟨F, g⁻¹δg⟩ dt ≈ h Σ_i w_i ⟨F_i, g_i⁻¹δg_i⟩, with F_i = F(g(c_i h), ξ(c_i h), c(t_k + c_i h)) and the
  controls c(t) linear between the node controls c_k and c_{k+1} (a first-order hold).

The Lagrange–d'Alembert principle for variations δg_k = g_k η_k and δθ then gives, per segment, the s − 1
internal equations ∂S_k/∂θ_j + Q_j = 0 (Q_j = h Σ_i w_i ℓ_j(c_i) dτ_{−θ_i}ᵀ F_i, ℓ_j the Lagrange basis of
the nodes), and at every node the momentum match μ⁻_k = μ⁺_{k−1} of

    μ⁻_k = (dτ⁻¹_{Θ_k})ᵀ P_k − W_k,    μ⁺_k = (dτ⁻¹_{−Θ_k})ᵀ P_k,    P_k = ∂S_k/∂Θ_k + Q_s,
    W_k = h Σ_i w_i Ad_{τ(θ_i)⁻¹}ᵀ F_i    (the work of moving the whole segment with g_k),

the same structure as (2.7) with 𝕀ξ_k replaced by P_k. For s = 1 (θ linear) this is a second-order
scheme close to, but not the same as, the midpoint one. The order is tested on the rigid body under a
smooth torque, against a tight continuous reference under the same first-order-hold torque
(tests/test_galerkin.py; the measured rates: docs/optimization.md, "The Galerkin rule").

Scalar types: the terms take floats, AutoDiffXd, Drake symbolic expressions and, for τ = cay (all
maps rational), complex numbers, which is how `DmocProblem(force_rule="galerkin")` takes their
Jacobian by complex steps.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

from dgmc_drake import checks
from dgmc_drake.mechanics.lie_group import ConvergenceError, _newton_step, require_finite

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import ArrayLike

    from dgmc_drake.lie.group import LieGroup

    StageForce = Callable[[int, np.ndarray, np.ndarray], ArrayLike]
    """A stage force model ``force(i, g_i, xi_i) -> F_i`` (`hold_force`)."""


class GalerkinScheme:
    """The tableau of an s-stage Galerkin discrete Lagrangian: θ nodes, Gauss–Legendre nodes and weights
    on [0, 1], and the Lagrange basis of the θ nodes (values and derivatives) at the Gauss nodes."""

    def __init__(self, stages: int = 3) -> None:
        self.stages = s = checks.positive_integer(stages, "stages")
        self.nodes = np.linspace(0.0, 1.0, s + 1)
        c, w = np.polynomial.legendre.leggauss(s)
        self.times, self.weights = (c + 1) / 2, w / 2
        self.basis = np.zeros((s, s + 1))
        self.basis_rate = np.zeros((s, s + 1))
        for j in range(s + 1):
            others = np.delete(self.nodes, j)
            poly = np.poly1d(others, r=True) / np.prod(self.nodes[j] - others)
            self.basis[:, j] = poly(self.times)
            self.basis_rate[:, j] = poly.deriv()(self.times)

    @property
    def order(self) -> int:
        """2s, the order of accuracy."""
        return 2 * self.stages

    @property
    def internal_count(self) -> int:
        """s − 1, the internal node vectors β_j per segment."""
        return self.stages - 1

    def __repr__(self):
        return f"GalerkinScheme(stages={self.stages})"


def segment_terms(
    group: LieGroup,
    tau: str,
    inertia: np.ndarray,
    force: StageForce | None,
    g: ArrayLike,
    xi: ArrayLike,
    internal: ArrayLike,
    h: ArrayLike,
    scheme: GalerkinScheme,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """(internal residuals (s−1, k), μ⁻, μ⁺, stage configurations, stage velocities) of one segment:
    `segment_terms_batch` on a batch of one.

    Args:
        group: the `dgmc_drake.lie` group; tau: "cay" or "exp".
        inertia: 𝕀 (k, k).
        force: ``force(i, g_i, ξ_i) -> F_i`` (k,), the body force at Gauss stage i (its control already
            interpolated to the stage's time), or None for no force.
        g: g_k (n, n); xi: ξ_k (k,), so Θ_k = h ξ_k; internal: β (s−1, k); h: the time step.
        scheme: a `GalerkinScheme`.
    """
    one = None if force is None else (lambda i, g_i, xi_i: np.asarray(force(i, g_i[0], xi_i[0]))[None])
    residuals, leaving, arriving, stage_g, stage_xi = segment_terms_batch(
        group, tau, inertia, one, np.asarray(g)[None], np.asarray(xi)[None], np.asarray(internal)[None], h, scheme
    )
    return residuals[0], leaving[0], arriving[0], [x[0] for x in stage_g], [x[0] for x in stage_xi]


def segment_terms_batch(
    group: LieGroup,
    tau: str,
    inertia: np.ndarray,
    force: StageForce | None,
    g: np.ndarray,
    xi: np.ndarray,
    internal: ArrayLike,
    h: ArrayLike,
    scheme: GalerkinScheme,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """The Galerkin terms of a batch of B segments (module docstring), on floats, complex numbers (for
    complex-step derivatives) or Drake scalars (object arrays): g (B, n, n), xi (B, k), internal
    (B, s−1, k), h a scalar or (B,); ``force(i, g_i, ξ_i)`` takes and returns batches, (B, n, n), (B, k)
    → (B, k), or is None. Returns (internal residuals (B, s−1, k), μ⁻ (B, k), μ⁺ (B, k), stage
    configurations [s × (B, n, n)], stage velocities [s × (B, k)])."""
    s, dim = scheme.stages, group.dim
    maps = group.unchecked.tau(tau)
    d_map, d_inv, D_d_inv, tau_map = maps.d, maps.d_inv, maps.D_d_inv, maps.tau
    batch = len(xi)
    h = np.broadcast_to(np.asarray(h), (batch,))[:, None]
    # The nodes are θ_j = h v_j with v = (0, β_1, …, β_{s−1}, ξ): θ(c_i h) = h Σ_j ℓ_j(c_i) v_j and
    # θ̇(c_i h) = Σ_j ℓ_j'(c_i) v_j.
    v = np.concatenate(
        [np.zeros((batch, 1, dim), dtype=xi.dtype), np.asarray(internal).reshape(batch, s - 1, dim), xi[:, None, :]],
        axis=1,
    )
    theta = h[:, :, None] * np.einsum("ij,bjk->bik", scheme.basis, v)
    rate = np.einsum("ij,bjk->bik", scheme.basis_rate, v)
    basis = np.broadcast_to(np.eye(dim), (batch, dim, dim))
    # ∂S/∂θ_j + Q_j for j = 1..s, summed over the stages (lists, so that the scalar type follows the
    # terms: float kinematics with AutoDiffXd forces give AutoDiffXd sums)
    grad, work = [0.0] * (s + 1), 0.0
    stage_g, stage_xi = [], []
    for i in range(s):
        D = d_map(-theta[:, i])
        velocity = np.einsum("bkl,bl->bk", D, rate[:, i])
        Dt_p = np.einsum("blk,bl->bk", D, velocity @ inertia.T)
        derivatives = D_d_inv(np.broadcast_to(-theta[:, i][:, None, :], (batch, dim, dim)), basis)  # (B, m, k, k)
        # p·∂ξ/∂θ along e_m: (Dᵀp)·(D_d_inv(−θ)[e_m] ξ)
        along_theta = np.einsum("bmkl,bl,bk->bm", derivatives, velocity, Dt_p)
        step = tau_map(theta[:, i])
        stage_g.append(g @ step)
        stage_xi.append(velocity)
        F = None if force is None else force(i, stage_g[-1], velocity)
        weight = h * scheme.weights[i]
        for j in range(1, s + 1):
            term = scheme.basis[i, j] * along_theta + scheme.basis_rate[i, j] / h * Dt_p  # ∂/∂θ_j, θ_j = h v_j
            if F is not None:
                term = term + scheme.basis[i, j] * np.einsum("blk,bl->bk", D, F)
            grad[j] = grad[j] + weight * term
        if F is not None:
            work = work + weight * np.einsum("blk,bl->bk", group.unchecked.Ad(group.unchecked.inverse(step)), F)
    Theta = h * v[:, -1]
    P = grad[s]
    leaving = np.einsum("blk,bl->bk", d_inv(Theta), P) - work
    arriving = np.einsum("blk,bl->bk", d_inv(-Theta), P)
    residuals = np.stack(grad[1:s], axis=1) if s > 1 else np.zeros((batch, 0, dim))
    return residuals, leaving, arriving, stage_g, stage_xi


def hold_force(
    body_force: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, ...]],
    scheme: GalerkinScheme,
    c0: np.ndarray,
    c1: np.ndarray,
) -> StageForce:
    """The stage force model of a vehicle force ``body_force(g, ξ, c)`` under the first-order hold
    between the node controls c0 and c1: stage i sees c = (1 − c_i) c0 + c_i c1."""

    def force(i, g, xi):
        fraction = scheme.times[i]
        return body_force(g, xi, (1 - fraction) * c0 + fraction * c1)[0]

    return force


class GalerkinIntegrator:
    """One-step map (g_k, ν_k) ↦ (g_{k+1}, ν_{k+1}) of the s-stage Galerkin variational integrator
    (module docstring): 𝕀ν_k is the node momentum (ν_0 = ξ(0)); each step solves the s − 1 internal
    equations and μ⁻_k = 𝕀ν_k for (β, ξ_k) by Newton's method with an AutoDiffXd Jacobian, then sets
    𝕀ν_{k+1} = μ⁺_k.

    Args:
        group, inertia, h, tau: as `LieGroupIntegrator`.
        stages: s (order 2s).
        tolerance, max_iterations: Newton's stopping rule (relative to the momentum scale) and cap.
    """

    def __init__(
        self,
        group: LieGroup,
        inertia: ArrayLike,
        h: float,
        stages: int = 3,
        tau: str = "cay",
        tolerance: float = 1e-13,
        max_iterations: int = 30,
    ) -> None:
        self.group = group
        self.tau = group.tau(tau)
        self.inertia = checks.inertia(inertia, group.dim)
        self.inertia_inv = np.linalg.inv(self.inertia)
        self.h = checks.time_step(h, "h")
        self.scheme = GalerkinScheme(stages)
        self.tolerance = checks.positive(tolerance, "tolerance")
        self.max_iterations = checks.positive_integer(max_iterations, "max_iterations")

    def __repr__(self):
        return f"GalerkinIntegrator({self.group.name}, stages={self.scheme.stages}, tau={self.tau.name!r}, h={self.h})"

    def _terms(self, g, z, force):
        s, dim = self.scheme.stages, self.group.dim
        internal, xi = z[: (s - 1) * dim], z[(s - 1) * dim :]
        return segment_terms(self.group, self.tau.name, self.inertia, force, g, xi, internal, self.h, self.scheme)

    def step(
        self, g: ArrayLike, nu: ArrayLike, force: StageForce | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(g_{k+1}, ν_{k+1}, ξ_k, β (s−1, k)) from (g_k, ν_k) under the stage force model ``force(i, g_i,
        ξ_i) -> F_i`` (see `hold_force`; None: no force). Floats only."""
        g = self.group.checked_element(g, "g")
        nu = self.group.checked_algebra(nu, "nu")
        checks.float_only(g, "g", "GalerkinIntegrator")
        checks.float_only(nu, "nu", "GalerkinIntegrator")
        s, dim = self.scheme.stages, self.group.dim
        momentum = self.inertia @ nu
        z = np.concatenate([np.tile(nu, s - 1) * np.repeat(self.scheme.nodes[1:s], dim), nu])
        scale = max(1.0, np.abs(momentum).max())
        for _ in range(self.max_iterations):
            seeded = np.array([AutoDiffXd(v, row) for v, row in zip(z, np.eye(len(z)))], dtype=object)
            residuals, leaving, arriving, _, _ = self._terms(g, seeded, force)
            r = np.concatenate([np.asarray(residuals, dtype=object).ravel(), leaving - momentum])
            value, jacobian = checks.values_and_jacobian(r, len(z))
            require_finite(value, "the segment residual", self)
            if np.abs(value).max() <= self.tolerance * scale:
                break
            z = require_finite(z - _newton_step(jacobian, value, self), "the segment unknowns", self)
        else:
            raise ConvergenceError(
                f"{self}: Newton's method did not solve the segment equations in {self.max_iterations} "
                f"iterations (residual {np.abs(value).max():.3g}) from nu={nu.tolist()}; reduce h"
            )
        arriving = checks.numeric_values(arriving)  # at the converged z, from the last evaluation
        xi = z[(s - 1) * dim :]
        g_next = require_finite(g @ self.tau.unchecked.tau(self.h * xi), "the next configuration", self)
        nu_next = require_finite(self.inertia_inv @ arriving, "the next velocity", self)
        return g_next, nu_next, xi, z[: (s - 1) * dim].reshape(s - 1, dim)
