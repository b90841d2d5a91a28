"""The coefficient functions of the closed forms against 100-digit mpmath, across both branches.

Each is compared at 600 angles in [0, 6] (dense around the switch θ = 1 and near 0) with its
definition evaluated in high precision, and its s-derivative (s = θ²) with mpmath's numerical
derivative of that definition. Tolerances are the measured worst cases with a margin of ~4×:
values 1e-12 relative (worst measured 2.6e-13, c₄ just above the switch θ = 1, where its closed
form loses three digits to cancellation), derivatives 1e-12 absolute.
"""

import mpmath
import numpy as np
import pytest

from dgmc_drake.lie import _coefficients as co

mpmath.mp.dps = 100  # the definitions cancel ~θ⁻⁶ near 0: 40 digits are not enough at θ = 1e-8


def _cot_half(t):
    return mpmath.cos(t / 2) / mpmath.sin(t / 2)


def _c4(t):
    H, K = t / 2 * _cot_half(t) - 1, t / (4 * mpmath.sin(t / 2) ** 2) - _cot_half(t) / 2
    return -(K + 2 * H / t) / (2 * t**3)


def _c2(t):
    return t**2 * _c4(t) - (t / 2 * _cot_half(t) - 1) / t**2


REFERENCES = {
    "sinc": (co.sinc, lambda t: mpmath.sin(t) / t),
    "one_minus_cos": (co.one_minus_cos, lambda t: (1 - mpmath.cos(t)) / t**2),
    "theta_minus_sin": (co.theta_minus_sin, lambda t: (t - mpmath.sin(t)) / t**3),
    "D": (co.dexp_inv_coefficient, lambda t: (1 - t / 2 * _cot_half(t)) / t**2),
    "a1": (
        lambda s: co.se3_dexp_coefficients(s)[0],
        lambda t: (4 - t * mpmath.sin(t) - 4 * mpmath.cos(t)) / (2 * t**2),
    ),
    "a2": (
        lambda s: co.se3_dexp_coefficients(s)[1],
        lambda t: (t * (mpmath.cos(t) + 4) - 5 * mpmath.sin(t)) / (2 * t**3),
    ),
    "a3": (lambda s: co.se3_dexp_coefficients(s)[2], lambda t: (1 - t * mpmath.sin(t) / 2 - mpmath.cos(t)) / t**4),
    "a4": (
        lambda s: co.se3_dexp_coefficients(s)[3],
        lambda t: (t * (mpmath.cos(t) + 2) - 3 * mpmath.sin(t)) / (2 * t**5),
    ),
    "c2": (lambda s: co.se3_dexp_inv_coefficients(s)[0], _c2),
    "c4": (lambda s: co.se3_dexp_inv_coefficients(s)[1], _c4),
}
DERIVATIVES = {
    "D": (co.dexp_inv_coefficient_ds, REFERENCES["D"][1]),
    "c2": (lambda s: co.se3_dexp_inv_coefficients_ds(s)[0], _c2),
    "c4": (lambda s: co.se3_dexp_inv_coefficients_ds(s)[1], _c4),
}
ANGLES = np.unique(
    np.concatenate(
        [
            np.linspace(1e-4, 6.0, 300),
            1 + np.linspace(-0.05, 0.05, 201),
            np.geomspace(1e-8, 1e-1, 60),
            [1.0, 1 - 1e-12, 1 + 1e-12],
        ]
    )
)


def _reference(function, theta):
    # The definitions are analytic in s = θ²; evaluate at s through θ = √s in high precision, and
    # at θ = 0 by the limit.
    t = mpmath.mpf(theta)
    return function(t) if t > 0 else mpmath.limit(function, 0)


@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_values(name):
    ours, reference = REFERENCES[name]
    values = ours(ANGLES**2)
    expected = np.array([float(_reference(reference, t)) for t in ANGLES])
    np.testing.assert_allclose(values, expected, rtol=1e-12, atol=0)


@pytest.mark.parametrize("name", sorted(DERIVATIVES))
def test_derivatives_in_s(name):
    ours, reference = DERIVATIVES[name]
    values = ours(ANGLES**2)
    expected = np.array([float(mpmath.diff(lambda s: reference(mpmath.sqrt(s)), mpmath.mpf(t) ** 2)) for t in ANGLES])
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12)
