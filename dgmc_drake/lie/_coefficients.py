"""Scalar coefficient functions of the closed-form maps, in the squared angle s = θ².

Each closed form below is a polynomial in ad_ξ whose coefficients are analytic functions of s:

- three-term groups (SO(3), SE(2)), where ad³ = −s·ad:
  f(ad) = f(0)·I + c₁(s)·ad + c₂(s)·ad² interpolates f at the eigenvalues 0, ±iθ;
- SE(3), where ad(ad² + s)² = 0: f(ad) = f(0)·I + Σⱼ₌₁⁴ aⱼ(s)·adʲ interpolates f and f′ at ±iθ
  (Hermite interpolation; the coefficients were derived symbolically and are checked in the tests
  against `scipy.linalg.expm` and finite differences).

Near s = 0 the closed forms cancel catastrophically, so for s < `SMALL` each function is evaluated by
its Taylor series in s, truncated after `TERMS` terms. With SMALL = 1 the first omitted term is below
1e-19 for every function here (the Bernoulli-type series D, c₂, c₄ have radius of convergence 4π² in
s), so both branches agree to rounding. The direct branch is evaluated at a safe s ≥ SMALL, so no
branch divides by zero and the functions stay differentiable under `AutoDiffXd`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

SMALL = 1.0
TERMS = 12


def _series(*fractions):
    return np.array([float(numerator) / float(denominator) for numerator, denominator in fractions])


# Taylor coefficients in s (coefficient j multiplies s**j), from sympy's series of the closed forms.
_A = _series(
    (1, 1),
    (-1, 6),
    (1, 120),
    (-1, 5040),
    (1, 362880),
    (-1, 39916800),
    (1, 6227020800),
    (-1, 1307674368000),
    (1, 355687428096000),
    (-1, 121645100408832000),
    (1, 51090942171709440000),
    (-1, 25852016738884976640000),
)
_B = _series(
    (1, 2),
    (-1, 24),
    (1, 720),
    (-1, 40320),
    (1, 3628800),
    (-1, 479001600),
    (1, 87178291200),
    (-1, 20922789888000),
    (1, 6402373705728000),
    (-1, 2432902008176640000),
    (1, 1124000727777607680000),
    (-1, 620448401733239439360000),
)
_C = _series(
    (1, 6),
    (-1, 120),
    (1, 5040),
    (-1, 362880),
    (1, 39916800),
    (-1, 6227020800),
    (1, 1307674368000),
    (-1, 355687428096000),
    (1, 121645100408832000),
    (-1, 51090942171709440000),
    (1, 25852016738884976640000),
    (-1, 15511210043330985984000000),
)
_D = _series(
    (1, 12),
    (1, 720),
    (1, 30240),
    (1, 1209600),
    (1, 47900160),
    (691, 1307674368000),
    (1, 74724249600),
    (3617, 10670622842880000),
    (43867, 5109094217170944000),
    (174611, 802857662698291200000),
    (77683, 14101100039391805440000),
    (236364091, 1693824136731743669452800000),
)
_A1 = _series(
    (1, 2),
    (0, 1),
    (-1, 720),
    (1, 20160),
    (-1, 1209600),
    (1, 119750400),
    (-1, 17435658240),
    (1, 3487131648000),
    (-1, 914624815104000),
    (1, 304112751022080000),
    (-1, 124888969753067520000),
    (1, 62044840173323943936000),
)
_A2 = _series(
    (1, 6),
    (0, 1),
    (-1, 5040),
    (1, 181440),
    (-1, 13305600),
    (1, 1556755200),
    (-1, 261534873600),
    (1, 59281238016000),
    (-1, 17377871486976000),
    (1, 6386367771463680000),
    (-1, 2872446304320552960000),
    (1, 1551121004333098598400000),
)
_A3 = _series(
    (1, 24),
    (-1, 360),
    (1, 13440),
    (-1, 907200),
    (1, 95800320),
    (-1, 14529715200),
    (1, 2988969984000),
    (-1, 800296713216000),
    (1, 270322445352960000),
    (-1, 112400072777760768000),
    (1, 56404400157567221760000),
    (-1, 33607621760550469632000000),
)
_A4 = _series(
    (1, 120),
    (-1, 2520),
    (1, 120960),
    (-1, 9979200),
    (1, 1245404160),
    (-1, 217945728000),
    (1, 50812489728000),
    (-1, 15205637551104000),
    (1, 5676771352412160000),
    (-1, 2585201673888497664000),
    (1, 1410110003939180544000000),
    (-1, 907405787534862680064000000),
)
_C2 = _series(
    (1, 12),
    (0, 1),
    (-1, 30240),
    (-1, 604800),
    (-1, 15966720),
    (-691, 326918592000),
    (-1, 14944849920),
    (-3617, 1778437140480000),
    (-43867, 729870602452992000),
    (-174611, 100357207837286400000),
    (-77683, 1566788893265756160000),
    (-236364091, 169382413673174366945280000),
)
_C4 = _series(
    (-1, 720),
    (-1, 15120),
    (-1, 403200),
    (-1, 11975040),
    (-691, 261534873600),
    (-1, 12454041600),
    (-3617, 1524374691840000),
    (-43867, 638636777146368000),
    (-174611, 89206406966476800000),
    (-77683, 1410110003939180544000),
    (-236364091, 153984012430158515404800000),
    (-657931, 15511210043330985984000000),
)


def _horner(coefficients, s):
    result = coefficients[-1] + 0 * s
    for c in coefficients[-2::-1]:
        result = result * s + c
    return result


def _derivative(coefficients):
    return coefficients[1:] * np.arange(1, len(coefficients))


def _branch(s, coefficients, direct):
    """Series below SMALL, `direct(θ)` above it (evaluated at a safe angle everywhere)."""
    s = np.asarray(s)
    if s.dtype == object:  # Drake scalars: branch per entry (np.where would mix floats in)
        out = np.empty(s.shape, dtype=object)
        for index, value in np.ndenumerate(s):
            out[index] = _horner(coefficients, value) if value < SMALL else direct(np.sqrt(value))
        return out
    small = s < SMALL
    theta = np.sqrt(np.where(small, SMALL, s))
    return np.where(small, _horner(coefficients, s), direct(theta))


def _cot_half(t):
    return np.cos(t / 2) / np.sin(t / 2)


def sinc(s: ArrayLike) -> np.ndarray:
    """A(s) = sin θ / θ."""
    return _branch(s, _A, lambda t: np.sin(t) / t)


def one_minus_cos(s: ArrayLike) -> np.ndarray:
    """B(s) = (1 − cos θ)/θ², written as 2 sin²(θ/2)/θ² to avoid cancellation."""
    return _branch(s, _B, lambda t: 2 * np.sin(t / 2) ** 2 / t**2)


def theta_minus_sin(s: ArrayLike) -> np.ndarray:
    """C(s) = (θ − sin θ)/θ³."""
    return _branch(s, _C, lambda t: (t - np.sin(t)) / t**3)


def dexp_inv_coefficient(s: ArrayLike) -> np.ndarray:
    """D(s) = (1 − (θ/2) cot(θ/2))/θ², the ad² coefficient of dexp⁻¹ (three-term groups)."""
    return _branch(s, _D, lambda t: (1 - t / 2 * _cot_half(t)) / t**2)


def dexp_inv_coefficient_ds(s: ArrayLike) -> np.ndarray:
    """dD/ds."""
    return _branch(
        s,
        _derivative(_D),
        lambda t: (t**2 / np.sin(t / 2) ** 2 + 2 * t * _cot_half(t) - 8) / (8 * t**4),
    )


def se3_dexp_coefficients(s: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(a₁, a₂, a₃, a₄)(s) of dexp = I + Σ aⱼ adʲ on se(3)."""
    return (
        _branch(s, _A1, lambda t: (4 - t * np.sin(t) - 4 * np.cos(t)) / (2 * t**2)),
        _branch(s, _A2, lambda t: (t * (np.cos(t) + 4) - 5 * np.sin(t)) / (2 * t**3)),
        _branch(s, _A3, lambda t: (1 - t * np.sin(t) / 2 - np.cos(t)) / t**4),
        _branch(s, _A4, lambda t: (t * (np.cos(t) + 2) - 3 * np.sin(t)) / (2 * t**5)),
    )


def _se3_c4(t):
    return (t**2 + t * np.sin(t) + 4 * np.cos(t) - 4) / (4 * t**4 * (np.cos(t) - 1))


def _se3_c2(t):
    return (t**2 + 3 * t * np.sin(t) + 8 * np.cos(t) - 8) / (4 * t**2 * (np.cos(t) - 1))


def _se3_c2_ds(t):
    c, sn, cot = np.cos(t), np.sin(t), _cot_half(t)
    numerator = (
        t**3 * sn
        - 3 * t**2 * c
        + 3 * t**2
        + t * sn
        - t * np.sin(2 * t) / 2
        - 4 * t * c * cot
        + t * np.cos(2 * t) * cot
        + 3 * t * cot
        + 32 * c
        - 8 * np.cos(2 * t)
        - 24
    )
    return numerator / (8 * t**4 * (c - 1) ** 2)


def _se3_c4_ds(t):
    c, sn = np.cos(t), np.sin(t)
    numerator = (
        t**3 * sn - 3 * t**2 * c + 3 * t**2 + 3 * t * sn - 3 * t * np.sin(2 * t) / 2 + 32 * c - 8 * np.cos(2 * t) - 24
    )
    return numerator / (8 * t**6 * (c - 1) ** 2)


def se3_dexp_inv_coefficients(s: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(c₂, c₄)(s) of dexp⁻¹ = I − ad/2 + c₂ ad² + c₄ ad⁴ on se(3)."""
    return _branch(s, _C2, _se3_c2), _branch(s, _C4, _se3_c4)


def se3_dexp_inv_coefficients_ds(s: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(dc₂/ds, dc₄/ds)."""
    return _branch(s, _derivative(_C2), _se3_c2_ds), _branch(s, _derivative(_C4), _se3_c4_ds)


def _coefficient(c):
    """A coefficient array of shape (...) as (..., 1, 1), to scale a batch of matrices."""
    return np.asarray(c)[..., None, None]


def three_term_dexp(ad: np.ndarray, s: ArrayLike) -> np.ndarray:
    """dexp = I + B(s) ad + C(s) ad² for groups with ad³ = −s·ad (SO(3), SE(2)); sums (2.13) exactly."""
    return np.eye(ad.shape[-1]) + _coefficient(one_minus_cos(s)) * ad + _coefficient(theta_minus_sin(s)) * (ad @ ad)


def three_term_dexp_inv(ad: np.ndarray, s: ArrayLike) -> np.ndarray:
    """dexp⁻¹ = I − ad/2 + D(s) ad² for groups with ad³ = −s·ad; sums (2.13) exactly."""
    return np.eye(ad.shape[-1]) - ad / 2 + _coefficient(dexp_inv_coefficient(s)) * (ad @ ad)


def three_term_D_dexp_inv(ad: np.ndarray, ad_d: np.ndarray, s: ArrayLike, ds: ArrayLike) -> np.ndarray:
    """Directional derivative of `three_term_dexp_inv` along δ: ad_d = ad_δ, ds = Ds·δ."""
    return (
        -ad_d / 2
        + _coefficient(dexp_inv_coefficient_ds(s) * ds) * (ad @ ad)
        + _coefficient(dexp_inv_coefficient(s)) * (ad_d @ ad + ad @ ad_d)
    )


def five_term_dexp(ad: np.ndarray, s: ArrayLike) -> np.ndarray:
    """dexp = I + Σⱼ aⱼ(s) adʲ on se(3), where ad(ad² + s)² = 0."""
    a1, a2, a3, a4 = (_coefficient(a) for a in se3_dexp_coefficients(s))
    ad2 = ad @ ad
    return np.eye(ad.shape[-1]) + a1 * ad + a2 * ad2 + a3 * (ad2 @ ad) + a4 * (ad2 @ ad2)


def five_term_dexp_inv(ad: np.ndarray, s: ArrayLike) -> np.ndarray:
    """dexp⁻¹ = I − ad/2 + c₂(s) ad² + c₄(s) ad⁴ on se(3) (z/(eᶻ − 1) + z/2 is even)."""
    c2, c4 = (_coefficient(c) for c in se3_dexp_inv_coefficients(s))
    ad2 = ad @ ad
    return np.eye(ad.shape[-1]) - ad / 2 + c2 * ad2 + c4 * (ad2 @ ad2)


def five_term_D_dexp_inv(ad: np.ndarray, ad_d: np.ndarray, s: ArrayLike, ds: ArrayLike) -> np.ndarray:
    """Directional derivative of `five_term_dexp_inv` along δ: ad_d = ad_δ, ds = Ds·δ."""
    c2, c4 = se3_dexp_inv_coefficients(s)
    c2_ds, c4_ds = se3_dexp_inv_coefficients_ds(s)
    ad2 = ad @ ad
    d_ad2 = ad_d @ ad + ad @ ad_d
    d_ad4 = d_ad2 @ ad2 + ad2 @ d_ad2
    return (
        -ad_d / 2
        + _coefficient(c2_ds * ds) * ad2
        + _coefficient(c4_ds * ds) * (ad2 @ ad2)
        + _coefficient(c2) * d_ad2
        + _coefficient(c4) * d_ad4
    )
