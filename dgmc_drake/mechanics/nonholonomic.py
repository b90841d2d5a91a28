"""The discrete reduced nonholonomic LDAP integrator (thesis Sec. 3.3, (3.36) and the ℓ-form (3.40)).

A system on M × G with shape r ∈ Rᵐ, shape velocity u, body velocity ξ ∈ 𝔤 and a quadratic reduced
Lagrangian ℓ(r, u, ξ) = ½ zᵀ𝕄(r) z, z = (u, ξ). The constraints are ξ = Ω − 𝒜(r)u with Ω in the
constrained symmetry space 𝔰_r = span{e_b(r)}. Over segment k, with the quadrature point
r_{k+α} = r_k + αh u_k (Dfn. 6):

    ξ_k = Σ_b w_k^b e_b(r_{k+α}) − 𝒜(r_{k+α}) u_k,   g_{k+1} = g_k τ(hξ_k),   r_{k+1} = r_k + h u_k,
    μ_k = ∂ℓ/∂ξ (r_{k+α}, u_k, ξ_k),
    ⟨DEP_τ(k), e_b(r_k)⟩ = 0                                  (3.36, the momentum equations)
    ∂ℓ_{k+α}/∂u − ∂ℓ_{k−1+α}/∂u − h(α ∂ℓ_{k−1+α}/∂r + (1−α) ∂ℓ_{k+α}/∂r)
        = 𝒜(r_k)ᵀ DEP_τ(k) + h(α F_{k−1} + (1−α) F_k)          (3.40, the shape equations)

with DEP_τ(k) = (dτ⁻¹_{hξ_k})ᵀμ_k − (dτ⁻¹_{−hξ_{k−1}})ᵀμ_{k−1} (3.35) and F_k the shape force held over
segment k. Shape coordinates listed as `kinematic` are driven at a given rate (their u_k is an input,
e.g. a car's steering) and have no shape equation. Each step solves the momentum and shape equations
for the dynamic u_k and the w_k by Newton's method, with the exact Jacobian from AutoDiffXd (the model's
functions are written in numpy and run on AutoDiffXd arrays); failure raises `ConvergenceError`.

As for the Lie-group integrator, the node state carries the momenta arriving at node k — the group
covector π_k = (dτ⁻¹_{−hξ_{k−1}})ᵀμ_{k−1} and the shape momentum ρ_k = ∂ℓ_{k−1+α}/∂u + hα∂ℓ_{k−1+α}/∂r + hαF_{k−1} —
and at the first node these are the continuous momenta, ∂ℓ/∂ξ and ∂ℓ/∂u, of the initial velocities.

The discrete momentum map (Dfn. 8) is J^loc_k = (dτ⁻¹_{hξ_k})ᵀμ_k with components ⟨J^loc_k, e_b(r_k)⟩;
`momentum_map` returns them, and Prop. 6 (their change) follows from the momentum equations.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

from dgmc_drake import checks
from dgmc_drake.mechanics.lie_group import (
    ConvergenceError,
    _newton_step,
    require_finite,
)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


class NonholonomicModel:
    """What a nonholonomic system supplies (subclass and override; numpy code that also runs on
    AutoDiffXd object arrays).

    Attributes: ``group`` (a `dgmc_drake.lie` group), ``shape_dim`` m, ``symmetry_dim`` s,
    ``kinematic`` (indices of rate-driven shape coordinates).
    """

    group = None
    shape_dim = 0
    symmetry_dim = 0
    kinematic = ()

    def mass_matrix(self, r: np.ndarray) -> np.ndarray:
        """𝕄(r), (m + n) × (m + n), for z = (u, ξ)."""
        raise NotImplementedError

    def mass_matrix_derivative(self, r: np.ndarray) -> np.ndarray:
        """∂𝕄/∂r_i stacked as (m, m + n, m + n); zeros by default (𝕄 constant)."""
        size = self.shape_dim + self.group.dim
        return np.zeros((self.shape_dim, size, size))

    def connection(self, r: np.ndarray) -> np.ndarray:
        """𝒜(r) as an n × m matrix."""
        raise NotImplementedError

    def symmetry_basis(self, r: np.ndarray) -> np.ndarray:
        """e_b(r) as the columns of an n × s matrix."""
        raise NotImplementedError


def _value_and_jacobian(residual, n):
    """Values and the (len, n) Jacobian of a residual whose entries are AutoDiffXd or plain floats."""
    values = np.empty(len(residual))
    jacobian = np.zeros((len(residual), n))
    for i, entry in enumerate(residual):
        if isinstance(entry, AutoDiffXd):
            values[i] = entry.value()
            derivatives = entry.derivatives()
            jacobian[i, : len(derivatives)] = derivatives
        else:
            values[i] = float(entry)
    return values, jacobian


def _seed(values):
    """AutoDiffXd copies of a float vector, with the identity as derivatives."""
    n = len(values)
    return np.array([AutoDiffXd(v, np.eye(n)[i]) for i, v in enumerate(values)], dtype=object)


class NonholonomicIntegrator:
    """One-step map of (3.36)/(3.40) for a `NonholonomicModel`.

    The node state is (g, r, π, ρ): configuration, shape, and the arriving momenta (module docstring);
    `node_state` builds it from velocities and `node_velocities` reads the velocities back.
    """

    def __init__(
        self,
        model: NonholonomicModel,
        h: float,
        tau: str = "exp",
        alpha: float = 0.5,
        tolerance: float = 1e-13,
        max_iterations: int = 30,
    ) -> None:
        self.model = model
        self.group = model.group
        self.tau = self.group.tau(tau)
        self.h = checks.time_step(h, "h")
        self.alpha = checks.fraction(alpha, "alpha")
        self.tolerance = checks.positive(tolerance, "tolerance")
        self.max_iterations = checks.positive_integer(max_iterations, "max_iterations")
        m = model.shape_dim
        self.dynamic = [i for i in range(m) if i not in set(model.kinematic)]
        name = self.tau.name
        maps = self.group.unchecked.tau(name)
        self._tau, self._d_inv = maps.tau, maps.d_inv

    def __repr__(self):
        return (
            f"NonholonomicIntegrator({type(self.model).__name__}, tau={self.tau.name!r}, "
            f"h={self.h}, alpha={self.alpha})"
        )

    # ------------------------------------------------------------------ the Lagrangian's derivatives
    def _split(self, r, u, xi):
        """(∂ℓ/∂u, ∂ℓ/∂ξ, ∂ℓ/∂r) of ℓ = ½ zᵀ𝕄(r)z."""
        m = self.model.shape_dim
        z = np.concatenate([u, xi])
        Mz = self.model.mass_matrix(r) @ z
        dM = self.model.mass_matrix_derivative(r)
        dl_dr = np.array([0.5 * z @ (dM[i] @ z) for i in range(m)], dtype=z.dtype) if m else np.zeros(0)
        return Mz[:m], Mz[m:], dl_dr

    def body_velocity(self, r: np.ndarray, u: ArrayLike, w: ArrayLike) -> np.ndarray:
        """ξ = Σ_b w^b e_b(r) − 𝒜(r)u."""
        return self.model.symmetry_basis(r) @ w - self.model.connection(r) @ u

    # ------------------------------------------------------------------ node state
    def node_state(
        self, g: ArrayLike, r: ArrayLike, u: ArrayLike, w: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(g, r, π, ρ) at a first node with shape velocity u and symmetry velocity w: the continuous momenta."""
        r, u, w = (np.asarray(v, dtype=float) for v in (r, u, w))
        dl_du, dl_dxi, _ = self._split(r, u, self.body_velocity(r, u, w))
        return np.asarray(g, dtype=float), r, dl_dxi, dl_du

    def node_velocities(
        self, r: np.ndarray, pi: ArrayLike, rho: ArrayLike, kinematic_rate: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, w, ξ) at a node whose momenta are π, ρ: the inverse of `node_state`'s Legendre map, with
        the kinematic rates given. Solves the projections ⟨π, e_b(r)⟩ and (ρ − 𝒜(r)ᵀπ) on dynamic rows."""
        E, A = self.model.symmetry_basis(r), self.model.connection(r)

        def residual(unknowns):
            u, w = self._assemble(unknowns, kinematic_rate)
            dl_du, dl_dxi, _ = self._split(r, u, self.body_velocity(r, u, w))
            return np.concatenate([E.T @ (dl_dxi - pi), ((dl_du - rho) - A.T @ (dl_dxi - pi))[self.dynamic]])

        scale = max(np.abs(pi).max(initial=0.0), np.abs(rho).max(initial=0.0))
        unknowns = self._newton(
            residual, np.zeros(len(self.dynamic) + self.model.symmetry_dim), "the node velocities", scale
        )
        u, w = self._assemble(unknowns, kinematic_rate)
        return u, w, self.body_velocity(r, u, w)

    def _assemble(self, unknowns, kinematic_rate):
        m = self.model.shape_dim
        u = np.empty(m, dtype=unknowns.dtype)
        u[list(self.model.kinematic)] = np.asarray(kinematic_rate, dtype=float)
        u[self.dynamic] = unknowns[: len(self.dynamic)]
        return u, unknowns[len(self.dynamic) :]

    # ------------------------------------------------------------------ one step
    def step(
        self,
        g: ArrayLike,
        r: np.ndarray,
        pi: ArrayLike,
        rho: ArrayLike,
        shape_force: ArrayLike,
        kinematic_rate: ArrayLike = (),
    ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(g, r, π, ρ) at node k+1, and (u_k, w_k, ξ_k), from node k under the segment's shape force
        (m, on the dynamic rows; kinematic rows ignored) and kinematic rates."""
        h, a = self.h, self.alpha
        force = np.asarray(shape_force, dtype=float)
        E_k, A_k = self.model.symmetry_basis(r), self.model.connection(r)

        def segment(unknowns):
            u, w = self._assemble(unknowns, kinematic_rate)
            r_mid = r + a * h * u
            xi = self.body_velocity(r_mid, u, w)
            dl_du, mu, dl_dr = self._split(r_mid, u, xi)
            leaving = self._d_inv(h * xi).T @ mu
            return u, w, r_mid, xi, dl_du, mu, dl_dr, leaving

        def residual(unknowns):
            u, w, r_mid, xi, dl_du, mu, dl_dr, leaving = segment(unknowns)
            dep = leaving - pi
            shape = dl_du - h * (1 - a) * dl_dr - h * (1 - a) * force - rho - A_k.T @ dep
            return np.concatenate([E_k.T @ dep, shape[self.dynamic]])

        guess = self._guess(r, pi, rho, kinematic_rate)
        scale = max(np.abs(pi).max(initial=0.0), np.abs(rho).max(initial=0.0))
        unknowns = self._newton(residual, guess, "the momentum and shape equations", scale)
        u, w, r_mid, xi, dl_du, mu, dl_dr, _ = segment(unknowns)
        g_next = g @ self._tau(h * xi)
        pi_next = self._d_inv(-h * xi).T @ mu
        rho_next = dl_du + h * a * dl_dr + h * a * force
        for value, what in (
            (g_next, "the next configuration"),
            (r + h * u, "the next shape"),
            (pi_next, "the next momentum"),
            (rho_next, "the next shape momentum"),
        ):
            require_finite(value, what, self)
        return (g_next, r + h * u, pi_next, rho_next), (u, w, xi)

    def _guess(self, r, pi, rho, kinematic_rate):
        u, w, _ = self.node_velocities(r, pi, rho, kinematic_rate)
        return np.concatenate([u[self.dynamic], w])

    def _newton(self, residual, guess, what, scale=1.0):
        x = np.asarray(guess, dtype=float)
        for _ in range(self.max_iterations):
            require_finite(x, f"an iterate of {what}", self)
            with np.errstate(over="ignore", invalid="ignore"):
                r, jacobian = _value_and_jacobian(residual(_seed(x)), len(x))
            require_finite(r, f"the residual of {what}", self)
            if np.abs(r).max(initial=0.0) <= self.tolerance * max(1.0, scale):
                return x
            x = x - _newton_step(jacobian, r, self)
        raise ConvergenceError(
            f"{self}: Newton's method did not solve {what} in {self.max_iterations} iterations "
            f"(residual {np.abs(r).max():.3g}); reduce h or keep the shape away from singular points"
        )

    def momentum_map(self, r: np.ndarray, xi: np.ndarray, mu: ArrayLike) -> np.ndarray:
        """Components ⟨J^loc, e_b(r)⟩ of the discrete momentum map J^loc = (dτ⁻¹_{hξ})ᵀμ (Dfn. 8)."""
        return self.model.symmetry_basis(r).T @ (self._d_inv(self.h * xi).T @ mu)
