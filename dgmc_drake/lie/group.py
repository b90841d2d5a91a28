"""The Lie-group interface shared by SO(3), SE(2), SE(3) and general matrix subgroups.

Conventions (thesis Sec. 2.3, 2.6): algebra elements are coordinate vectors ξ ∈ Rᵏ in the group's
basis {E_α} (``hat(ξ) = ξ^α E_α``); covectors μ ∈ 𝔤* are coordinate vectors in the dual basis, paired
by ⟨μ, ξ⟩ = μ_α ξ^α. Linear maps on 𝔤 (Ad, ad, dτ, dτ⁻¹, D dτ⁻¹·δ) are returned as k×k matrices
acting on coordinates, so their duals are transposes: ad*_ξ = ad_ξᵀ, (dτ⁻¹)* = (dτ⁻¹)ᵀ.

The tangent maps are *right-trivialised* (2.10): Dτ(ξ)·δ = (dτ_ξ δ)^ τ(ξ).

Every public method accepts leading batch axes: ξ of shape (..., k), g of shape (..., n, n), and
returns matrices of shape (..., k, k). Arguments are checked (shape, finiteness, group membership)
and bad input raises a `ValueError` naming the argument and its shape.

Scalar types: arrays of floats everywhere. Object arrays of pydrake ``AutoDiffXd`` or
``symbolic.Expression`` entries work where the formula is polynomial or rational in its argument:
``hat, vee, inverse, compose, Ad, ad, ad_star, cay, cay_inv, dcay, dcay_inv, D_dcay_inv`` and the
truncated series ``dexp_series, dexp_inv_series, D_dexp_inv_series``. The exponential family
``exp, dexp, dexp_inv, D_dexp_inv`` branches on the angle (small-angle series), so it takes
``AutoDiffXd`` but refuses symbolic entries with a `TypeError`; ``log`` takes floats only.
The generic `MatrixGroup` evaluates with numpy/scipy linear algebra and takes floats only, except
for its polynomial maps (hat, vee, ad, ad_star, dcay_inv, D_dcay_inv and the series).
"""

from __future__ import annotations

import functools
from fractions import Fraction
from math import comb, factorial
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from dgmc_drake import checks

if TYPE_CHECKING:
    from collections.abc import Iterable

    from numpy.typing import ArrayLike

MEMBERSHIP_TOLERANCE = 1e-6
"""Largest entry of the membership residual (e.g. |RᵀR − I|) accepted for a group element."""

TAU_MAPS = ("cay", "exp")

_DEXP_INV_POLES = "dexp⁻¹ is singular here: it has poles at angles 2πk, k ≠ 0 (and grows like 1/|θ − 2πk| near them)"


def _bernoulli(count):
    """B₀..B_{count−1} with B₁ = −1/2 (the convention of (2.13)): Σ_{j≤m} C(m+1, j) Bⱼ = 0."""
    numbers = [Fraction(1)]
    for m in range(1, count):
        numbers.append(-sum(Fraction(comb(m + 1, j)) * numbers[j] for j in range(m)) / (m + 1))
    return numbers


_BERNOULLI = _bernoulli(40)


_TAU_NAMES = {
    "cay": ("cay", "cay_inv", "dcay", "dcay_inv", "D_dcay_inv"),
    "exp": ("exp", "log", "dexp", "dexp_inv", "D_dexp_inv"),
}


class UncheckedTau:
    """τ, τ⁻¹, dτ, dτ⁻¹ and D dτ⁻¹ of one map without argument checks (``group.tau(name).unchecked``):
    the same formulas, scalar types and batching as the checked maps, for inner loops whose arguments
    are known to be well formed."""

    def __init__(self, group: LieGroup, name: str) -> None:
        self.name = name
        self.tau, self.inv, self.d, self.d_inv, self.D_d_inv = (getattr(group, f"_{n}") for n in _TAU_NAMES[name])
        self._ad = group._ad

    def d_inv_both(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dτ⁻¹_x, dτ⁻¹_{−x}). For cay, y ↦ y − [x, y]/2 − xyx/4 (2.14) gives dcay⁻¹_{−x} = dcay⁻¹_x + ad_x."""
        A = self.d_inv(x)
        return (A, A + self._ad(x)) if self.name == "cay" else (A, self.d_inv(-x))

    def D_d_inv_both(self, x: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(D dτ⁻¹_x·d, D dτ⁻¹_{−x}·d). For cay, differentiating dcay⁻¹_{−x} = dcay⁻¹_x + ad_x along −d
        gives D dcay⁻¹_{−x}·d = −D dcay⁻¹_x·d − ad_d."""
        D = self.D_d_inv(x, d)
        return (D, -D - self._ad(d)) if self.name == "cay" else (D, self.D_d_inv(-x, d))


class UncheckedMaps:
    """A group's algebra and group maps without argument checks (``group.unchecked``): hat, vee,
    inverse, ad, Ad and ``tau(name)`` (an `UncheckedTau`); same formulas as the checked maps."""

    def __init__(self, group: LieGroup) -> None:
        self.hat, self.vee, self.inverse, self.ad, self.Ad = (
            group._hat,
            group._vee,
            group._inverse,
            group._ad,
            group._Ad,
        )
        self.left_derivative = group._left_derivative
        self._taus = {name: UncheckedTau(group, name) for name in TAU_MAPS}

    def tau(self, name: str) -> UncheckedTau:
        """The `UncheckedTau` of "cay" or "exp"."""
        return self._taus[name]


class TauMap:
    """One choice of τ ∈ {cay, exp} on one group: τ, τ⁻¹, dτ, dτ⁻¹ and D dτ⁻¹ as callables.

    Obtained with ``group.tau("cay")`` or ``group.tau("exp")``; the mechanics and DMOC layers take
    one of these so the caller chooses the map once. ``unchecked`` holds the same maps without
    argument checks (`UncheckedTau`).
    """

    def __init__(self, group: LieGroup, name: str) -> None:
        if name not in TAU_MAPS:
            raise ValueError(f"tau: map name must be one of {TAU_MAPS}, got {name!r}")
        self.group = group
        self.name = name
        self._names = _TAU_NAMES[name]
        self.unchecked = group.unchecked.tau(name)

    def __repr__(self):
        return f"{self.group.name}.tau({self.name!r})"

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """τ(ξ)."""
        return getattr(self.group, self._names[0])(x)

    def inv(self, g: ArrayLike) -> np.ndarray:
        """τ⁻¹(g)."""
        return getattr(self.group, self._names[1])(g)

    def d(self, x: ArrayLike) -> np.ndarray:
        """[dτ_ξ], the right-trivialised tangent (2.10)."""
        return getattr(self.group, self._names[2])(x)

    def d_inv(self, x: ArrayLike) -> np.ndarray:
        """[dτ_ξ⁻¹]."""
        return getattr(self.group, self._names[3])(x)

    def D_d_inv(self, x: ArrayLike, d: ArrayLike) -> np.ndarray:
        """[D dτ⁻¹_ξ · δ], the derivative of dτ⁻¹ at ξ along δ (Sec. 2.5)."""
        return getattr(self.group, self._names[4])(x, d)


class LieGroup:
    """A matrix Lie group with generic implementations of every map.

    The generic maps use the basis and numpy/scipy linear algebra: exp by `scipy.linalg.expm`,
    log by `scipy.linalg.logm`, dexp by the block-exponential (Van Loan) identity
    expm([[ad, I], [0, 0]]) = [[·, Σ adʲ/(j+1)!], [0, I]], D dexp⁻¹ by `scipy.linalg.expm_frechet`, and
    the Cayley maps from (2.14). The specialised groups override them with closed forms.
    """

    name = "G"

    def __init__(self, basis: ArrayLike) -> None:
        basis = np.asarray(basis, dtype=float)
        self.basis = basis
        self.dim, self.n = basis.shape[0], basis.shape[1]
        flat = basis.reshape(self.dim, -1)
        # vee is the coordinate map of the subalgebra: least squares against the basis.
        self._dual = np.linalg.pinv(flat).T.reshape(basis.shape)

    def __repr__(self):
        return f"{self.name} (dim {self.dim}, {self.n}x{self.n} matrices)"

    @functools.cached_property
    def unchecked(self) -> UncheckedMaps:
        """The maps without argument checks, for inner loops (`UncheckedMaps`)."""
        return UncheckedMaps(self)

    # ------------------------------------------------------------------ argument checks
    def checked_algebra(self, x: ArrayLike, name: str = "x") -> np.ndarray:
        """`x` as an array of algebra coordinates (..., k); a `ValueError` naming `name` otherwise."""
        return checks.vector(x, name, self.dim)

    def _pair(self, x, d, names=("x", "d")):
        x, d = self.checked_algebra(x, names[0]), self.checked_algebra(d, names[1])
        try:
            np.broadcast_shapes(x.shape, d.shape)
        except ValueError:
            raise ValueError(
                f"{names[0]} with shape {x.shape} and {names[1]} with shape {d.shape} have incompatible batch shapes"
            ) from None
        return x, d

    def checked_element(self, g: ArrayLike, name: str = "g") -> np.ndarray:
        """`g` as an array of group elements (..., n, n); a `ValueError` naming `name` if it is not one."""
        g = checks.square(g, name, self.n)
        values = checks.numeric_values(g)  # AutoDiffXd entries are checked by their values
        if values is not None:
            residual = self._membership_residual(values)
            if residual > MEMBERSHIP_TOLERANCE:
                raise ValueError(
                    f"{name} with shape {g.shape} is not an element of {self.name}: "
                    f"{self._membership_description} is off by {residual:.3g} "
                    f"(tolerance {MEMBERSHIP_TOLERANCE:g})"
                )
        return g

    _membership_description = "the matrix"

    def _membership_residual(self, g):
        """Largest violation of the group's defining equations (0 for a generic matrix group)."""
        return 0.0

    def _numeric(self, x, name, function):
        checks.numeric_only(x, name, f"{self.name}.{function}")

    @staticmethod
    def _defined(compute, argument, name, reason):
        """compute(), refusing a non-finite float result (or a singular solve) with `reason`."""
        try:
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                value = compute()
        except np.linalg.LinAlgError:
            value = None
        if value is None or (value.dtype != object and not np.all(np.isfinite(value))):
            raise ValueError(f"{name} with shape {argument.shape}: {reason}")
        return value

    # ------------------------------------------------------------------ public maps
    def hat(self, x: ArrayLike) -> np.ndarray:
        """The algebra element ξ^α E_α as an n×n matrix ((2.31) for SO(3))."""
        return self._hat(self.checked_algebra(x, "x"))

    def vee(self, X: ArrayLike) -> np.ndarray:
        """Coordinates of an algebra matrix in the basis (inverse of `hat`); a `ValueError` if X is not in
        the algebra (`checks.in_algebra`; ``unchecked.vee`` projects without checking)."""
        X = checks.square(X, "X", self.n)
        return self._vee(checks.in_algebra(X, "X", self._hat, self._vee, self.name))

    def identity(self, shape: Iterable[int] = ()) -> np.ndarray:
        """The identity element, broadcast to batch `shape`."""
        return np.broadcast_to(np.eye(self.n), tuple(shape) + (self.n, self.n)).copy()

    def is_element(self, g: ArrayLike, tolerance: float = MEMBERSHIP_TOLERANCE) -> np.ndarray:
        """True where g (float array) satisfies the group's defining equations to `tolerance`."""
        g = checks.square(g, "g", self.n)
        checks.float_only(g, "g", f"{self.name}.is_element")
        flat = g.reshape((-1, self.n, self.n))
        return np.array([self._membership_residual(m) <= tolerance for m in flat]).reshape(g.shape[:-2])

    def inverse(self, g: ArrayLike) -> np.ndarray:
        """g⁻¹."""
        return self._inverse(self.checked_element(g, "g"))

    def compose(self, g: ArrayLike, h: ArrayLike) -> np.ndarray:
        """g·h."""
        return self.checked_element(g, "g") @ self.checked_element(h, "h")

    def exp(self, x: ArrayLike) -> np.ndarray:
        """exp(ξ) = expm(hat ξ) (Sec. 2.2.2)."""
        x = self.checked_algebra(x, "x")
        self._numeric(x, "x", "exp")
        return self._defined(lambda: self._exp(x), x, "x", "the angle is too large to evaluate (|ξ|² overflows)")

    def log(self, g: ArrayLike) -> np.ndarray:
        """exp⁻¹(g): the coordinates ξ with exp(ξ) = g and rotation angle in [0, π] (floats only)."""
        g = self.checked_element(g, "g")
        checks.float_only(g, "g", f"{self.name}.log")
        return self._log(g)

    def cay(self, x: ArrayLike) -> np.ndarray:
        """cay(ξ) = (I − ξ/2)⁻¹(I + ξ/2) (Sec. 2.2.2)."""
        return self._cay(self.checked_algebra(x, "x"))

    def cay_inv(self, g: ArrayLike) -> np.ndarray:
        """cay⁻¹(g) = −2(I + g)⁻¹(I − g) (2.60); undefined at rotations by π."""
        g = self.checked_element(g, "g")
        return self._defined(
            lambda: self._cay_inv(g), g, "g", "cay⁻¹ is undefined at rotations by π (it grows like 1/(π − θ) near them)"
        )

    def dexp(self, x: ArrayLike) -> np.ndarray:
        """[dexp_ξ] = Σ adʲ/(j+1)! (2.13), summed in closed form."""
        x = self.checked_algebra(x, "x")
        self._numeric(x, "x", "dexp")
        return self._defined(lambda: self._dexp(x), x, "x", "the angle is too large to evaluate (|ξ|² overflows)")

    def dexp_inv(self, x: ArrayLike) -> np.ndarray:
        """[dexp⁻¹_ξ] = Σ Bⱼ adʲ/j! (2.13), summed in closed form."""
        x = self.checked_algebra(x, "x")
        self._numeric(x, "x", "dexp_inv")
        return self._defined(lambda: self._dexp_inv(x), x, "x", _DEXP_INV_POLES)

    def dcay(self, x: ArrayLike) -> np.ndarray:
        """[dcay_ξ]: y ↦ (I − ξ/2)⁻¹ y (I + ξ/2)⁻¹ (2.14)."""
        return self._dcay(self.checked_algebra(x, "x"))

    def dcay_inv(self, x: ArrayLike) -> np.ndarray:
        """[dcay⁻¹_ξ]: y ↦ (I − ξ/2) y (I + ξ/2) = y − [ξ, y]/2 − ξyξ/4 (2.14)."""
        return self._dcay_inv(self.checked_algebra(x, "x"))

    def D_dexp_inv(self, x: ArrayLike, d: ArrayLike) -> np.ndarray:
        """[D dexp⁻¹_ξ · δ]: the derivative of ξ ↦ dexp⁻¹_ξ along δ, as a matrix acting on y (Sec. 2.5)."""
        x, d = self._pair(x, d)
        self._numeric(x, "x", "D_dexp_inv")
        self._numeric(d, "d", "D_dexp_inv")
        return self._defined(lambda: self._D_dexp_inv(x, d), x, "x", _DEXP_INV_POLES)

    def D_dcay_inv(self, x: ArrayLike, d: ArrayLike) -> np.ndarray:
        """[D dcay⁻¹_ξ · δ]: y ↦ −[δ, y]/2 − (ξyδ + δyξ)/4 (Sec. 2.5, (2.34) for SO(3))."""
        x, d = self._pair(x, d)
        return self._D_dcay_inv(x, d)

    def Ad(self, g: ArrayLike) -> np.ndarray:
        """[Ad_g]: ξ ↦ vee(g hat(ξ) g⁻¹)."""
        return self._Ad(self.checked_element(g, "g"))

    def ad(self, x: ArrayLike) -> np.ndarray:
        """[ad_ξ]: η ↦ [ξ, η] = vee(hat ξ hat η − hat η hat ξ)."""
        return self._ad(self.checked_algebra(x, "x"))

    def ad_star(self, x: ArrayLike) -> np.ndarray:
        """[ad*_ξ] = [ad_ξ]ᵀ: ⟨ad*_ξ μ, η⟩ = ⟨μ, ad_ξ η⟩ (footnote 2, Sec. 2.3)."""
        return np.swapaxes(self.ad(x), -1, -2)

    def dexp_series(self, x: ArrayLike, order: int) -> np.ndarray:
        """(2.13) truncated after ad^order: error O(|ad_ξ|^(order+1)/(order+2)!)."""
        x = self.checked_algebra(x, "x")
        ad = self._ad(x)
        return self._ad_series(ad, [Fraction(1, factorial(j + 1)) for j in range(self._order(order) + 1)])

    def dexp_inv_series(self, x: ArrayLike, order: int) -> np.ndarray:
        """(2.13) truncated after ad^order: Σ_{j≤order} Bⱼ adʲ/j!; (2.36) is order 2.

        The series converges for angles below 2π; its truncation error is of the size of the first
        omitted term, B_{order+1} |ad_ξ|^(order+1)/(order+1)! (odd Bernoulli numbers past B₁ vanish).
        """
        x = self.checked_algebra(x, "x")
        ad = self._ad(x)
        return self._ad_series(ad, [_BERNOULLI[j] / factorial(j) for j in range(self._order(order) + 1)])

    def D_dexp_inv_series(self, x: ArrayLike, d: ArrayLike, order: int) -> np.ndarray:
        """Derivative of `dexp_inv_series` along δ: Σ Bⱼ/j! Σᵢ adⁱ ad_δ ad^(j−1−i)."""
        x, d = self._pair(x, d)
        ad, ad_d = self._ad(x), self._ad(d)
        order = self._order(order)
        powers = [np.broadcast_to(np.eye(self.dim), ad.shape)]
        for _ in range(order):
            powers.append(powers[-1] @ ad)
        total = 0 * ad_d
        for j in range(1, order + 1):
            if _BERNOULLI[j] == 0:
                continue
            term = sum(powers[i] @ ad_d @ powers[j - 1 - i] for i in range(j))
            total = total + float(_BERNOULLI[j] / factorial(j)) * term
        return total

    def tau(self, name: str) -> TauMap:
        """The map τ named "cay" or "exp" with its tangents, as a `TauMap`."""
        return TauMap(self, name)

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _order(order):
        if not isinstance(order, (int, np.integer)) or isinstance(order, bool) or not 0 <= order < 39:
            raise ValueError(f"order must be an integer in [0, 38], got {order!r}")
        return int(order)

    def _ad_series(self, ad, coefficients):
        total = np.broadcast_to(np.eye(self.dim), ad.shape) * float(coefficients[0])
        power = None
        for c in coefficients[1:]:
            power = ad if power is None else power @ ad
            if c:
                total = total + float(c) * power
        return total

    def _columns(self, matrices):
        """vee of a stack (..., k, n, n) of algebra matrices, as the columns of (..., k, k)."""
        return np.swapaxes(self._vee(matrices), -1, -2)

    def _sandwich(self, a, b):
        """[y ↦ vee(hat(a) hat(y) hat(b))]."""
        A, B = self._hat(a)[..., None, :, :], self._hat(b)[..., None, :, :]
        return self._columns(A @ self.basis @ B)

    # ------------------------------------------------------------------ generic implementations
    def _left_derivative(self, g, gradient):
        """[∂f/∂δ] of a function of g's entries along g·exp(δ), from its gradient ∂f/∂g (..., m, n, n):
        column j is ⟨∂f/∂g, g E_j⟩ (the derivative of g·exp(tE_j) at t = 0 is g E_j)."""
        return np.einsum("...kab,...jab->...kj", gradient, g[..., None, :, :] @ self.basis)

    def _hat(self, x):
        return np.einsum("...a,aij->...ij", x, self.basis)

    def _vee(self, X):
        return np.einsum("aij,...ij->...a", self._dual, X)

    def _inverse(self, g):
        checks.float_only(g, "g", f"{self.name}.inverse")
        return np.linalg.inv(g)

    def _exp(self, x):
        checks.float_only(x, "x", f"{self.name}.exp")
        return scipy.linalg.expm(self._hat(x))

    def _log(self, g):
        flat = g.reshape((-1, self.n, self.n))
        with np.errstate(all="ignore"):  # scipy's norm estimator overflows harmlessly near I
            logs = [scipy.linalg.logm(m) for m in flat]
        x = self._vee(np.real(np.array(logs)))
        # logm's principal logarithm must be real and lie in the algebra: it is not at rotations by
        # π (negative eigenvalues) nor for matrices outside the group, which a basis cannot detect.
        error = np.max(np.abs(np.array(logs) - self._hat(x)), initial=0.0)
        if error > 1e-8 * max(1.0, np.max(np.abs(x), initial=0.0)):
            raise ValueError(
                f"g with shape {g.shape} has no real logarithm in the algebra of {self.name} "
                f"(off by {error:.3g}): it is on the cut locus (e.g. a rotation by π) or not in the group"
            )
        return x.reshape(g.shape[:-2] + (self.dim,))

    def _cay(self, x):
        checks.float_only(x, "x", f"{self.name}.cay")
        X = self._hat(x) / 2
        eye = np.eye(self.n)
        return np.linalg.solve(eye - X, eye + X)

    def _cay_inv(self, g):
        checks.float_only(g, "g", f"{self.name}.cay_inv")
        eye = np.eye(self.n)
        if np.any(np.linalg.cond(eye + g) > 1e14):  # numerically singular: solve would not say so
            raise np.linalg.LinAlgError("I + g is singular")
        return self._vee(-2 * np.linalg.solve(eye + g, eye - g))

    def _ad(self, x):
        X = self._hat(x)[..., None, :, :]
        return self._columns(X @ self.basis - self.basis @ X)

    def _Ad(self, g):
        g_inv = self._inverse(g)
        return self._columns(g[..., None, :, :] @ self.basis @ g_inv[..., None, :, :])

    def _dcay_inv(self, x):
        return np.eye(self.dim) - self._ad(x) / 2 - self._sandwich(x, x) / 4

    def _dcay(self, x):
        checks.float_only(x, "x", f"{self.name}.dcay")
        return np.linalg.inv(self._dcay_inv(x))

    def _D_dcay_inv(self, x, d):
        return -self._ad(d) / 2 - (self._sandwich(d, x) + self._sandwich(x, d)) / 4

    def _van_loan(self, ad):
        k = self.dim
        block = np.zeros(ad.shape[:-2] + (2 * k, 2 * k))
        block[..., :k, :k] = ad
        block[..., :k, k:] = np.eye(k)
        return block

    def _dexp(self, x):
        checks.float_only(x, "x", f"{self.name}.dexp")
        return scipy.linalg.expm(self._van_loan(self._ad(x)))[..., : self.dim, self.dim :]

    def _dexp_inv(self, x):
        return np.linalg.inv(self._dexp(x))

    def _D_dexp_inv(self, x, d):
        checks.float_only(x, "x", f"{self.name}.D_dexp_inv")
        x, d = np.broadcast_arrays(x, d)
        k = self.dim
        out = np.empty(x.shape[:-1] + (k, k))
        for index in np.ndindex(x.shape[:-1]):
            direction = np.zeros((2 * k, 2 * k))
            direction[:k, :k] = self._ad(d[index])
            _, frechet = scipy.linalg.expm_frechet(self._van_loan(self._ad(x[index])), direction)
            inverse = self._dexp_inv(x[index])
            out[index] = -inverse @ frechet[:k, k:] @ inverse
        return out
