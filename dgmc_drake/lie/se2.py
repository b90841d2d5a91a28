"""SE(2), planar rigid motions, with body velocity ξ = (ω, v_x, v_y) (thesis Sec. 2.6.2).

g = [[cos θ, −sin θ, x], [sin θ, cos θ, y], [0, 0, 1]] (2.35) and
hat(ω, v_x, v_y) = [[0, −ω, v_x], [ω, 0, v_y], [0, 0, 0]].
"""

from __future__ import annotations

import numpy as np

from dgmc_drake.lie import _coefficients as co
from dgmc_drake.lie.group import LieGroup
from dgmc_drake.lie.so3 import rotation_residual


def _matrix(rows):
    """The (..., r, c) matrices whose entries are the equal-shaped arrays ``rows`` (r lists of c), in one stack."""
    flat = np.stack([entry for row in rows for entry in row], -1)
    return flat.reshape(flat.shape[:-1] + (len(rows), len(rows[0])))


def _scale(c):
    return np.asarray(c)[..., None, None]


class SpecialEuclidean2(LieGroup):
    """SE(2) with closed forms; ad_ξ = [[0, 0, 0], [v_y, 0, −ω], [−v_x, ω, 0]] and ad³ = −ω² ad."""

    name = "SE2"
    trace_pairing = np.diag([0.5, 0.5, 1.0])
    """K with tr(K E_αᵀ E_β) = δ_αβ (Sec. 2.6.4)."""

    def __init__(self) -> None:
        basis = np.zeros((3, 3, 3))
        basis[0, 0, 1], basis[0, 1, 0] = -1.0, 1.0
        basis[1, 0, 2] = 1.0
        basis[2, 1, 2] = 1.0
        super().__init__(basis)

    _membership_description = "orthogonality of the rotation block or the bottom row (0, 0, 1)"

    def _membership_residual(self, g):
        bottom = float(np.max(np.abs(g[..., 2, :] - np.array([0.0, 0.0, 1.0])), initial=0.0))
        return max(rotation_residual(g[..., :2, :2]), bottom)

    def _hat(self, x):
        w, vx, vy = x[..., 0], x[..., 1], x[..., 2]
        z = np.zeros_like(w)
        return _matrix([[z, -w, vx], [w, z, vy], [z, z, z]])

    def _vee(self, X):
        return np.stack([(X[..., 1, 0] - X[..., 0, 1]) / 2, X[..., 0, 2], X[..., 1, 2]], -1)

    def _inverse(self, g):
        R = g[..., :2, :2]
        Rt = np.swapaxes(R, -1, -2)
        p = -(Rt @ g[..., :2, 2:])
        return self._assemble(Rt, p[..., 0])

    @staticmethod
    def _assemble(R, p):
        """[[R, p], [0, 1]] from (..., 2, 2) and (..., 2)."""
        z = np.zeros_like(p[..., 0])
        return _matrix(
            [[R[..., 0, 0], R[..., 0, 1], p[..., 0]], [R[..., 1, 0], R[..., 1, 1], p[..., 1]], [z, z, z + 1]]
        )

    def _exp(self, x):
        # Closed form of Sec. 2.6.2: p = (sin θ/θ) v + ((1 − cos θ)/θ) J v, J the rotation by π/2.
        w, vx, vy = x[..., 0], x[..., 1], x[..., 2]
        s = w * w
        a, b = co.sinc(s), co.one_minus_cos(s) * w
        c, sn = np.cos(w), np.sin(w)
        return self._assemble(_matrix([[c, -sn], [sn, c]]), np.stack([a * vx - b * vy, b * vx + a * vy], -1))

    def _log(self, g):
        w = np.arctan2(g[..., 1, 0], g[..., 0, 0])
        # v = V⁻¹ p with V⁻¹ = [[(w/2) cot(w/2), w/2], [−w/2, (w/2) cot(w/2)]] and (w/2)cot(w/2) = 1 − w² D.
        a = 1 - w * w * co.dexp_inv_coefficient(w * w)
        px, py = g[..., 0, 2], g[..., 1, 2]
        return np.stack([w, a * px + w / 2 * py, -w / 2 * px + a * py], -1)

    def _cay(self, x):
        # Sec. 2.6.2 (its diagonal entries read (v¹)² − 4; the correct sign is 4 − (v¹)²).
        w, vx, vy = x[..., 0], x[..., 1], x[..., 2]
        r = 1 / (4 + w * w)
        return self._assemble(
            _matrix([[(4 - w * w) * r, -4 * w * r], [4 * w * r, (4 - w * w) * r]]),
            np.stack([2 * (2 * vx - vy * w) * r, 2 * (vx * w + 2 * vy) * r], -1),
        )

    def _cay_inv(self, g):
        # ω = 2 tan(θ/2) = 2 sin θ/(1 + cos θ) = 2(1 − cos θ)/sin θ. On floats the second form is
        # used where cos θ < 0, so neither cancels (it is exactly singular only at an exact half
        # turn); Drake scalars take the first, rational form.
        c, sn = g[..., 0, 0], g[..., 1, 0]
        if g.dtype != object:
            near_pi = c < 0
            w = np.where(near_pi, 2 * (1 - c) / np.where(near_pi, sn, 1.0), 2 * sn / np.where(near_pi, 1.0, 1 + c))
        else:
            w = 2 * sn / (1 + c)
        # v = ½ [[2, ω], [−ω, 2]] p inverts the translation of `_cay`.
        px, py = g[..., 0, 2], g[..., 1, 2]
        return np.stack([w, px + w * py / 2, -w * px / 2 + py], -1)

    def _ad(self, x):
        w, vx, vy = x[..., 0], x[..., 1], x[..., 2]
        z = np.zeros_like(w)
        return _matrix([[z, z, z], [vy, z, -w], [-vx, w, z]])

    def _Ad(self, g):
        c, sn, px, py = g[..., 0, 0], g[..., 1, 0], g[..., 0, 2], g[..., 1, 2]
        z = np.zeros_like(c)
        return _matrix([[z + 1, z, z], [py, c, -sn], [-px, sn, c]])

    def _dcay(self, x):
        # Inverse of (2.37): (2/(4 + ω²)) (2I + ad_ξ), derived symbolically.
        return _scale(2 / (4 + x[..., 0] ** 2)) * (2 * np.eye(3) + self._ad(x))

    def _dcay_inv(self, x):
        # (2.37): I − ad_ξ/2 + ¼ [ω ξ, 0, 0].
        e1 = np.array([1.0, 0.0, 0.0])
        return np.eye(3) - self._ad(x) / 2 + (x[..., :1] * x)[..., :, None] * e1 / 4

    def _D_dcay_inv(self, x, d):
        e1 = np.array([1.0, 0.0, 0.0])
        column = x[..., :1] * d + d[..., :1] * x
        return -self._ad(d) / 2 + column[..., :, None] * e1 / 4

    def _dexp(self, x):
        return co.three_term_dexp(self._ad(x), x[..., 0] ** 2)

    def _dexp_inv(self, x):
        return co.three_term_dexp_inv(self._ad(x), x[..., 0] ** 2)

    def _D_dexp_inv(self, x, d):
        return co.three_term_D_dexp_inv(self._ad(x), self._ad(d), x[..., 0] ** 2, 2 * x[..., 0] * d[..., 0])


SE2 = SpecialEuclidean2()
