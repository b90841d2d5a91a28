"""SE(3), spatial rigid motions, with body velocity ξ = (ω, v), angular first (thesis Sec. 2.6.3).

g = [[R, x], [0, 1]], hat(ω, v) = [[ω̂, v], [0, 0]], ad_ξ = [[ω̂, 0], [v̂, ω̂]], Ad_g = [[R, 0], [x̂R, R]].
"""

from __future__ import annotations

import numpy as np

from dgmc_drake.lie import _coefficients as co
from dgmc_drake.lie.group import LieGroup
from dgmc_drake.lie.so3 import SO3, rotation_residual, skew, unskew


def _blocks(top_left, top_right, bottom_left, bottom_right):
    return np.concatenate(
        [np.concatenate([top_left, top_right], -1), np.concatenate([bottom_left, bottom_right], -1)], -2
    )


def _scale(c):
    return np.asarray(c)[..., None, None]


def _outer(a, b):
    return a[..., :, None] * b[..., None, :]


def _half_rotation_inv(w):
    """(I − ω̂/2)⁻¹ = 4/(4 + |ω|²) (I + ω̂/2 + ωωᵀ/4), rational in ω."""
    return _scale(4 / (4 + np.sum(w * w, -1))) * (np.eye(3) + skew(w) / 2 + _outer(w, w) / 4)


class SpecialEuclidean3(LieGroup):
    """SE(3) with closed forms built on SO(3)'s; dexp and dexp⁻¹ as five-term polynomials in ad."""

    name = "SE3"
    trace_pairing = np.diag([0.5, 0.5, 0.5, 1.0])
    """K with tr(K E_αᵀ E_β) = δ_αβ (Sec. 2.6.4)."""

    def __init__(self) -> None:
        basis = np.zeros((6, 4, 4))
        basis[:3, :3, :3] = skew(np.eye(3))
        for i in range(3):
            basis[3 + i, i, 3] = 1.0
        super().__init__(basis)

    _membership_description = "orthogonality of the rotation block or the bottom row (0, 0, 0, 1)"

    def _membership_residual(self, g):
        bottom = float(np.max(np.abs(g[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])), initial=0.0))
        return max(rotation_residual(g[..., :3, :3]), bottom)

    @staticmethod
    def _assemble(R, p):
        """[[R, p], [0, 1]] from (..., 3, 3) and (..., 3)."""
        z = np.zeros_like(p[..., :1])
        bottom = np.concatenate([z, z, z, z + 1], -1)[..., None, :]
        return np.concatenate([np.concatenate([R, p[..., :, None]], -1), bottom], -2)

    def _hat(self, x):
        z = np.zeros_like(x[..., :4])[..., None, :]
        return np.concatenate([np.concatenate([skew(x[..., :3]), x[..., 3:, None]], -1), z], -2)

    def _vee(self, X):
        return np.concatenate([unskew(X[..., :3, :3]), X[..., :3, 3]], -1)

    def _inverse(self, g):
        Rt = np.swapaxes(g[..., :3, :3], -1, -2)
        return self._assemble(Rt, -(Rt @ g[..., :3, 3:])[..., 0])

    def _exp(self, x):
        w, v = x[..., :3], x[..., 3:]
        return self._assemble(SO3._exp(w), (SO3._dexp(w) @ v[..., None])[..., 0])

    def _log(self, g):
        w = SO3._log(g[..., :3, :3])
        return np.concatenate([w, (SO3._dexp_inv(w) @ g[..., :3, 3:])[..., 0]], -1)

    def _cay(self, x):
        # (I − ξ/2)⁻¹(I + ξ/2) = [[cay(ω), (I − ω̂/2)⁻¹ v], [0, 1]]. Sec. 2.6.3 prints dcay_ω v for the
        # translation, which is not the matrix Cayley map (2.14) that (2.38) is the tangent of.
        w, v = x[..., :3], x[..., 3:]
        return self._assemble(SO3._cay(w), (_half_rotation_inv(w) @ v[..., None])[..., 0])

    def _cay_inv(self, g):
        w = SO3._cay_inv(g[..., :3, :3])
        return np.concatenate([w, ((np.eye(3) - skew(w) / 2) @ g[..., :3, 3:])[..., 0]], -1)

    def _ad(self, x):
        W, V = skew(x[..., :3]), skew(x[..., 3:])
        return _blocks(W, np.zeros_like(W), V, W)

    def _Ad(self, g):
        R = g[..., :3, :3]
        return _blocks(R, np.zeros_like(R), skew(g[..., :3, 3]) @ R, R)

    def _dcay_inv(self, x):
        # (2.38): [[I − ω̂/2 + ωωᵀ/4, 0], [−½(I − ω̂/2) v̂, I − ω̂/2]].
        w = x[..., :3]
        B = np.eye(3) - skew(w) / 2
        return _blocks(SO3._dcay_inv(w), np.zeros_like(B), -B @ skew(x[..., 3:]) / 2, B)

    def _D_dcay_inv(self, x, d):
        # The derivative of (2.38) along d = (δω, δv): [[D(I − ω̂/2 + ωωᵀ/4)·δω, 0], [δω̂ v̂/4 − (I − ω̂/2) δv̂/2, −δω̂/2]].
        x, d = np.broadcast_arrays(x, d)
        w, dw = x[..., :3], d[..., :3]
        W_d = skew(dw)
        top = SO3._D_dcay_inv(w, dw)
        bottom = W_d @ skew(x[..., 3:]) / 4 - (np.eye(3) - skew(w) / 2) @ skew(d[..., 3:]) / 2
        return _blocks(top, np.zeros_like(top), bottom, -W_d / 2)

    def _dcay(self, x):
        # Block inverse of (2.38): [[dcay_ω, 0], [½ v̂ dcay_ω, (I − ω̂/2)⁻¹]].
        w = x[..., :3]
        A = SO3._dcay(w)
        return _blocks(A, np.zeros_like(A), skew(x[..., 3:]) @ A / 2, _half_rotation_inv(w))

    def _theta_sq(self, x):
        return np.sum(x[..., :3] * x[..., :3], -1)

    def _dexp(self, x):
        return co.five_term_dexp(self._ad(x), self._theta_sq(x))

    def _dexp_inv(self, x):
        return co.five_term_dexp_inv(self._ad(x), self._theta_sq(x))

    def _D_dexp_inv(self, x, d):
        ds = 2 * np.sum(x[..., :3] * d[..., :3], -1)
        return co.five_term_D_dexp_inv(self._ad(x), self._ad(d), self._theta_sq(x), ds)


SE3 = SpecialEuclidean3()
