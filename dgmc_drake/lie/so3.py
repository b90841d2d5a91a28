"""SO(3), the rotation group, with body angular velocity ω ∈ R³ (thesis Sec. 2.6.1)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgmc_drake.lie import _coefficients as co
from dgmc_drake.lie.group import LieGroup

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

# Entry (i, j) of ω̂ is _SKEW_SIGN[i, j] · ω[_SKEW_INDEX[i, j]]: one gather instead of nine stacks.
_SKEW_INDEX = np.array([0, 2, 1, 2, 0, 0, 1, 0, 0])
_SKEW_SIGN = np.array([0.0, -1.0, 1.0, 1.0, 0.0, -1.0, -1.0, 1.0, 0.0])


def skew(w: np.ndarray) -> np.ndarray:
    """(2.31) with its typo fixed: [[0, −w₃, w₂], [w₃, 0, −w₁], [−w₂, w₁, 0]], batched."""
    return (w[..., _SKEW_INDEX] * _SKEW_SIGN).reshape(w.shape[:-1] + (3, 3))


def unskew(W: np.ndarray) -> np.ndarray:
    """Coordinates of the skew part of W (the orthogonal projection onto so(3))."""
    flat = W.reshape(W.shape[:-2] + (9,))
    return (flat[..., [7, 2, 3]] - flat[..., [5, 6, 1]]) / 2


def rotation_residual(R: np.ndarray) -> float:
    """max |RᵀR − I|, or 2 + that for a reflection (det R < 0)."""
    residual = float(np.max(np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(R.shape[-1])), initial=0.0))
    if np.any(np.linalg.det(R) <= 0):
        residual += 2.0
    return residual


def _outer(a, b):
    return a[..., :, None] * b[..., None, :]


def _scale(c):
    return np.asarray(c)[..., None, None]


def _squared_norm(w):
    return np.sum(w * w, axis=-1)


class SpecialOrthogonal3(LieGroup):
    """SO(3) with closed forms for every map; basis {ê₁, ê₂, ê₃}, ad_ω = ω̂, Ad_R = R."""

    name = "SO3"
    trace_pairing = np.diag([0.5, 0.5, 0.5])
    """K with tr(K E_αᵀ E_β) = δ_αβ (Sec. 2.6.4)."""

    def __init__(self) -> None:
        super().__init__(skew(np.eye(3)))

    _membership_description = "orthogonality |RᵀR − I| (or det R > 0)"

    def _membership_residual(self, g):
        return rotation_residual(g)

    def _hat(self, x):
        return skew(x)

    def _vee(self, X):
        return unskew(X)

    def _inverse(self, g):
        return np.swapaxes(g, -1, -2)

    def _exp(self, x):
        # Rodrigues: R = I + (sin θ/θ) ω̂ + ((1 − cos θ)/θ²) ω̂².
        s = _squared_norm(x)
        W = skew(x)
        return np.eye(3) + _scale(co.sinc(s)) * W + _scale(co.one_minus_cos(s)) * (W @ W)

    def _log(self, g):
        # Through the unit quaternion (Shepperd's branch choice): accurate at 0 and at π.
        q = rotation_to_quaternion(g)
        w, v = q[..., 0], q[..., 1:]
        n = np.linalg.norm(v, axis=-1)
        small = n < 1e-6  # then w ≈ 1: the series of 2 atan(n/w)/n
        safe_n, safe_w = np.where(small, 1.0, n), np.where(small, w, 1.0)
        factor = np.where(small, 2 / safe_w * (1 - (n / safe_w) ** 2 / 3), 2 * np.arctan2(n, w) / safe_n)
        return factor[..., None] * v

    def _cay(self, x):
        # (2.32).
        W = skew(x)
        return np.eye(3) + _scale(4 / (4 + _squared_norm(x))) * (W + W @ W / 2)

    def _cay_inv(self, g):
        # cay⁻¹(R) is twice the Gibbs vector tan(θ/2)·n = q_v/q_w. On floats it is taken from the
        # quaternion, accurate up to π; on Drake scalars from the rational form
        # 2 vee(R − Rᵀ)/(1 + tr R) (vee(R − Rᵀ) = 2 unskew(R)), which cancels badly near π.
        if g.dtype != object:
            q = rotation_to_quaternion(g)
            return 2 * q[..., 1:] / q[..., :1]
        trace = np.trace(g, axis1=-2, axis2=-1)
        return 4 * unskew(g) / np.asarray(1 + trace)[..., None]

    def _ad(self, x):
        return skew(x)

    def _Ad(self, g):
        return g.copy()

    def _dcay(self, x):
        # (2.33).
        return _scale(2 / (4 + _squared_norm(x))) * (2 * np.eye(3) + skew(x))

    def _dcay_inv(self, x):
        # (2.33).
        return np.eye(3) - skew(x) / 2 + _outer(x, x) / 4

    def _D_dcay_inv(self, x, d):
        # (2.34).
        return -skew(d) / 2 + (_outer(d, x) + _outer(x, d)) / 4

    def _dexp(self, x):
        return co.three_term_dexp(skew(x), _squared_norm(x))

    def _dexp_inv(self, x):
        return co.three_term_dexp_inv(skew(x), _squared_norm(x))

    def _D_dexp_inv(self, x, d):
        return co.three_term_D_dexp_inv(skew(x), skew(d), _squared_norm(x), 2 * np.sum(x * d, axis=-1))


def rotation_to_quaternion(R: ArrayLike) -> np.ndarray:
    """Unit quaternions (w, x, y, z) with w ≥ 0 of rotation matrices (..., 3, 3) (floats)."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    diagonal = np.stack([m00 + m11 + m22, m00, m11, m22], -1)
    case = np.argmax(diagonal, axis=-1)
    # 4·q_i·q_j products from the symmetric and skew parts of R.
    skew_x, skew_y, skew_z = R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]
    sym_xy, sym_xz, sym_yz = R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1]
    candidates = np.stack(
        [
            np.stack([1 + m00 + m11 + m22, skew_x, skew_y, skew_z], -1),
            np.stack([skew_x, 1 + m00 - m11 - m22, sym_xy, sym_xz], -1),
            np.stack([skew_y, sym_xy, 1 - m00 + m11 - m22, sym_yz], -1),
            np.stack([skew_z, sym_xz, sym_yz, 1 - m00 - m11 + m22], -1),
        ],
        -2,
    )
    row = np.take_along_axis(candidates, case[..., None, None], axis=-2)[..., 0, :]
    q = row / np.linalg.norm(row, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


SO3 = SpecialOrthogonal3()
