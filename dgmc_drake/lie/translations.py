"""The translation group Rᵈ as (d+1)×(d+1) matrices [[I, x], [0, 1]]: the abelian case of Sec. 2.6.4.

Every map is exact and trivial: exp = cay = I + hat, dτ = dτ⁻¹ = I, ad = 0, Ad = I. It carries the
point-mass vehicles of Ch. 4 through the same integrator and systems as the rigid groups.
"""

from __future__ import annotations

import numpy as np

from dgmc_drake.lie.group import LieGroup


class Translations(LieGroup):
    """Rᵈ under addition, in homogeneous coordinates."""

    def __init__(self, d: int) -> None:
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 1:
            raise ValueError(f"d must be a positive integer, got {d!r}")
        basis = np.zeros((d, d + 1, d + 1))
        for i in range(d):
            basis[i, i, d] = 1.0
        self.name = f"R{d}"
        super().__init__(basis)
        self.trace_pairing = np.diag([0.0] * d + [1.0])
        """K with tr(K E_αᵀ E_β) = δ_αβ (Sec. 2.6.4)."""

    _membership_description = "the identity block or the bottom row"

    def _membership_residual(self, g):
        d = self.dim
        expected = np.eye(d + 1)
        residual = np.abs(g - expected)
        residual[..., :d, d] = 0.0
        return float(np.max(residual, initial=0.0))

    def _hat(self, x):
        X = np.zeros(x.shape[:-1] + (self.n, self.n), dtype=x.dtype)
        X[..., : self.dim, self.dim] = x
        return X

    def _vee(self, X):
        return X[..., : self.dim, self.dim]

    def _exp(self, x):
        return np.eye(self.n) + self._hat(x)

    def _log(self, g):
        return self._vee(g)

    def _inverse(self, g):
        return np.eye(self.n) - (g - np.eye(self.n))

    def _identity_map(self, x):
        return np.broadcast_to(np.eye(self.dim), x.shape[:-1] + (self.dim, self.dim)).copy()

    def _zero_map(self, x):
        return np.zeros(x.shape[:-1] + (self.dim, self.dim))

    _cay = _exp
    _cay_inv = _log
    _dexp = _dexp_inv = _dcay = _dcay_inv = _identity_map
    _ad = _zero_map

    def _Ad(self, g):
        return self._identity_map(g[..., 0, : self.dim])

    def _D_dexp_inv(self, x, d):
        return self._zero_map(np.broadcast_arrays(x, d)[0])

    _D_dcay_inv = _D_dexp_inv
