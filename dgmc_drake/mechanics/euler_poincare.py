"""The discrete Euler–Poincaré terms of a segment (thesis (2.7), Sec. 2.4.2), defined once.

A segment k from g_k to g_{k+1} = g_k τ(hξ_k) (2.9) carries the momenta

    L(ξ) = (dτ⁻¹_{hξ})ᵀ M ξ     (leaving g_k),        P(ξ) = (dτ⁻¹_{−hξ})ᵀ M ξ     (arriving at g_{k+1}),

with M the momentum matrix (𝕀, or P𝕀 on a velocity subspace (2.50)). Under the midpoint force rule the
segment force F_k = F(g_k τ(hξ_k/2), ξ_k, c_k) is split equally onto the two nodes,

    μ⁻_k = L(ξ_k) − (h/2) F_k,        μ⁺_k = P(ξ_k) + (h/2) F_k,

and the discrete Euler–Poincaré equations say μ⁻_k = μ⁺_{k−1} at every node, with the continuous
momenta at the ends (2.11)–(2.12). The integrator (`LieGroupIntegrator`, `step_batch`), every DMOC force
rule, the indirect method and the helicopter's trims evaluate these functions; each takes leading batch
axes and returns the analytic derivatives on request.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from dgmc_drake.lie.group import UncheckedTau


class Momenta(NamedTuple):
    """The leaving and arriving momenta of a batch of segments (L and P, or μ⁻ and μ⁺), and, when asked
    for, their derivatives in ξ (..., k, k) and h (..., k)."""

    leaving: np.ndarray
    arriving: np.ndarray
    leaving_xi: np.ndarray = None
    arriving_xi: np.ndarray = None
    leaving_h: np.ndarray = None
    arriving_h: np.ndarray = None


def legendre(
    tau: UncheckedTau, momentum_matrix: np.ndarray, h: float, xi: ArrayLike, derivatives: bool = False
) -> Momenta:
    """(L, P) = ((dτ⁻¹_{hξ})ᵀMξ, (dτ⁻¹_{−hξ})ᵀMξ) for segment velocities ξ (..., k) and a step h, as
    `Momenta`; ``tau`` is an `UncheckedTau`. With ``derivatives``: ∂L/∂ξ_j = (dτ⁻¹_{hξ})ᵀMe_j +
    h (D dτ⁻¹_{hξ}·e_j)ᵀMξ and ∂L/∂h = (D dτ⁻¹_{hξ}·ξ)ᵀMξ; for P the same at −hξ, with the chain rule's signs."""
    xi = np.asarray(xi)
    x = h * xi
    A, Am = tau.d_inv_both(x)
    momentum = xi @ momentum_matrix.T
    leaving = np.einsum("...ab,...a->...b", A, momentum)
    arriving = np.einsum("...ab,...a->...b", Am, momentum)
    if not derivatives:
        return Momenta(leaving, arriving)
    k = xi.shape[-1]
    basis = np.broadcast_to(np.eye(k), x.shape[:-1] + (k, k))
    # the derivative matrices D dτ⁻¹_{±x}·e_j (..., j, a, b), their transposes applied to Mξ as columns j
    D, Dm = tau.D_d_inv_both(np.broadcast_to(x[..., None, :], basis.shape), basis)
    columns = np.einsum("...jab,...a->...bj", D, momentum)
    columns_m = np.einsum("...jab,...a->...bj", Dm, momentum)
    # D dτ⁻¹ is linear in its direction: along ξ it is Σ_j ξ_j D dτ⁻¹·e_j
    leaving_h = np.einsum("...bj,...j->...b", columns, xi)
    arriving_h = -np.einsum("...bj,...j->...b", columns_m, xi)
    leaving_xi = np.swapaxes(A, -1, -2) @ momentum_matrix + h * columns
    arriving_xi = np.swapaxes(Am, -1, -2) @ momentum_matrix - h * columns_m
    return Momenta(leaving, arriving, leaving_xi, arriving_xi, leaving_h, arriving_h)


class MidpointGeometry(NamedTuple):
    """The midpoint of a batch of segments: g_mid = g τ(hξ/2), the half step τ(hξ/2), and the
    left-trivialised tangent dτ_{−hξ/2} with which g_mid moves: δg_mid = g_mid·(dτ_{−hξ/2} δ(hξ/2))^."""

    configuration: np.ndarray
    half_step: np.ndarray
    tangent: np.ndarray


def midpoint(tau: UncheckedTau, g: ArrayLike, h: float, xi: ArrayLike) -> MidpointGeometry:
    """The `MidpointGeometry` of segments from g (..., n, n) with velocities ξ (..., k) and step h."""
    x = h * np.asarray(xi) / 2
    half = tau.tau(x)
    return MidpointGeometry(np.asarray(g) @ half, half, tau.d(-x))


def force_along_segment(
    tangent: np.ndarray, h: float, xi: ArrayLike, dF_dmid: np.ndarray, dF_dxi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(dF/dξ, dF/dh) of F(g τ(hξ/2), ξ) from its derivatives along g_mid·exp(δ) and in ξ: the midpoint
    moves by (h/2) dτ_{−hξ/2} dξ and by (1/2) dτ_{−hξ/2} ξ dh."""
    moved = dF_dmid @ tangent
    return dF_dxi + h / 2 * moved, np.einsum("...ab,...b->...a", moved, np.asarray(xi)) / 2


def midpoint_momenta(
    tau: UncheckedTau,
    momentum_matrix: np.ndarray,
    h: float,
    xi: ArrayLike,
    force: np.ndarray,
    force_xi: np.ndarray | None = None,
    force_h: np.ndarray | None = None,
) -> Momenta:
    """μ⁻ = L(ξ) − (h/2)F and μ⁺ = P(ξ) + (h/2)F (2.7 under the midpoint rule of Sec. 2.4.2) as `Momenta`,
    for segment forces F (..., k); with ``force_xi`` (dF/dξ through the midpoint, `force_along_segment`)
    also their ξ-derivatives, and with ``force_h`` their h-derivatives."""
    terms = legendre(tau, momentum_matrix, h, xi, derivatives=force_xi is not None)
    leaving, arriving = terms.leaving - h / 2 * force, terms.arriving + h / 2 * force
    if force_xi is None:
        return Momenta(leaving, arriving)
    leaving_xi, arriving_xi = terms.leaving_xi - h / 2 * force_xi, terms.arriving_xi + h / 2 * force_xi
    if force_h is None:
        return Momenta(leaving, arriving, leaving_xi, arriving_xi)
    return Momenta(
        leaving,
        arriving,
        leaving_xi,
        arriving_xi,
        terms.leaving_h - force / 2 - h / 2 * force_h,
        terms.arriving_h + force / 2 + h / 2 * force_h,
    )
