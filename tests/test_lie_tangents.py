"""Every tangent map against central finite differences of its definition.

Finite differences: central, step EPS = 1e-6 along unit-scale directions. The truncation error is
EPS²/6 · |f'''| ≲ 1e-11 for the smooth maps here (angles ≤ 3 rad, far from dexp⁻¹'s poles at 2π),
and the rounding error is about 2.2e-16 · |f| / EPS ≈ 2e-10 · |f|; so FD_TOL = 1e-7 · (1 + |f|)
leaves a margin of ~500× and still fails on any wrong term (a wrong coefficient is an O(1) error).
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from lie_strategies import GENERIC, SPECIALISED, algebra, elements

EPS = 1e-6
GROUPS = list(SPECIALISED) + list(GENERIC.values())
MAPS = ("cay", "exp")


def fd_close(numeric, analytic):
    scale = 1.0 + np.abs(analytic).max()
    np.testing.assert_allclose(numeric, analytic, atol=1e-7 * scale, rtol=0)


def central(function, x, d):
    return (function(x + EPS * d) - function(x - EPS * d)) / (2 * EPS)


def directions(group, data):
    return np.eye(group.dim)[data.draw(st.integers(0, group.dim - 1))] + 0.3 * data.draw(algebra(group)) / 3


@pytest.mark.parametrize("name", MAPS)
@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_dtau_is_the_right_trivialised_tangent(group, name, data):
    # (2.10): Dτ(ξ)·δ = hat(dτ_ξ δ) τ(ξ).
    tau = group.tau(name)
    x, d = data.draw(algebra(group)), directions(group, data)
    fd_close(central(tau, x, d), group.hat(tau.d(x) @ d) @ tau(x))


@pytest.mark.parametrize("name", MAPS)
@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_dtau_inv_inverts_dtau_and_differentiates_tau_inv(group, name, data):
    tau = group.tau(name)
    x, d = data.draw(algebra(group, max_angle=2.8)), directions(group, data)
    np.testing.assert_allclose(tau.d_inv(x) @ tau.d(x), np.eye(group.dim), atol=1e-10)
    # D τ⁻¹(g)·(hat(η) g) = dτ⁻¹_{τ⁻¹(g)} η: differentiate τ⁻¹ along the right-translated curve.
    g = tau(x)
    curve = lambda t: tau.inv(group.exp(t * d) @ g)  # noqa: E731
    fd_close((curve(EPS) - curve(-EPS)) / (2 * EPS), tau.d_inv(x) @ d)


@pytest.mark.parametrize("name", MAPS)
@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_D_dtau_inv_is_the_derivative_of_dtau_inv(group, name, data):
    tau = group.tau(name)
    x, d = data.draw(algebra(group)), directions(group, data)
    fd_close(central(tau.d_inv, x, d), tau.D_d_inv(x, d))


@pytest.mark.parametrize("name", MAPS)
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
@given(data=st.data())
def test_dtau_of_minus_xi_is_Ad_of_dtau(group, name, data):
    # dτ_{−ξ} = Ad_{τ(−ξ)} dτ_ξ (used in Lemma 1 and Prop. 2).
    tau = group.tau(name)
    x = data.draw(algebra(group))
    np.testing.assert_allclose(tau.d(-x), group.Ad(tau(-x)) @ tau.d(x), atol=1e-10)


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_Ad_conjugates_exp(group, data):
    # g exp(ξ) g⁻¹ = exp(Ad_g ξ).
    g, x = data.draw(elements(group)), data.draw(algebra(group, max_translation=1.0))
    np.testing.assert_allclose(g @ group.exp(x) @ group.inverse(g), group.exp(group.Ad(g) @ x), atol=1e-9)
    np.testing.assert_allclose(group.Ad(group.inverse(g)), np.linalg.inv(group.Ad(g)), atol=1e-9)


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_ad_is_the_derivative_of_Ad(group, data):
    # d/dt Ad_{exp(tη)} ξ at t = 0 is ad_η ξ = [η, ξ]; ad* is its transpose under the pairing.
    eta, x = directions(group, data), data.draw(algebra(group))
    numeric = (group.Ad(group.exp(EPS * eta)) - group.Ad(group.exp(-EPS * eta))) / (2 * EPS)
    fd_close(numeric, group.ad(eta))
    bracket = group.hat(eta) @ group.hat(x) - group.hat(x) @ group.hat(eta)
    np.testing.assert_allclose(group.hat(group.ad(eta) @ x), bracket, atol=1e-12 * (1 + np.abs(bracket).max()))
    mu = data.draw(algebra(group))
    assert np.isclose(
        (group.ad_star(eta) @ mu) @ x,
        mu @ (group.ad(eta) @ x),
        atol=1e-12 * (1 + abs(mu @ x) + np.abs(x).max() * np.abs(mu).max()),
    )


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
@given(data=st.data())
def test_series_converge_to_closed_forms(group, data):
    # (2.13) to order 30 agrees with the closed forms at angles ≤ 2 (terms fall like (θ/2π)^j);
    # order 2 — the thesis' (2.36) — is off by its tail, bounded below.
    x, d = data.draw(algebra(group, max_angle=2.0)), directions(group, data)
    np.testing.assert_allclose(group.dexp_series(x, 30), group.dexp(x), atol=1e-10)
    np.testing.assert_allclose(group.dexp_inv_series(x, 30), group.dexp_inv(x), atol=1e-10)
    np.testing.assert_allclose(group.D_dexp_inv_series(x, d, 30), group.D_dexp_inv(x, d), atol=1e-9)
    # Tail bound: |B_2m|/(2m)! = 2ζ(2m)/(2π)^2m and |ad^j| ≤ |ad|^j, so the order-2 error is at most
    # 2ζ(4) r⁴/(1 − r²) with r = |ad|₂/2π.
    r = np.linalg.norm(group.ad(x), 2) / (2 * np.pi)
    if r < 0.9:
        bound = 2 * (np.pi**4 / 90) * r**4 / (1 - r**2)
        assert np.abs(group.dexp_inv_series(x, 2) - group.dexp_inv(x)).max() <= bound + 1e-15


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_closed_form_branches_agree_at_the_switch(group):
    # The coefficient functions switch from series to closed form at θ² = 1: the assembled maps on
    # either side (θ = 1 ± 1e-9) must agree to their own variation over 2e-9 (|f'| ≲ 1, so ≲ 1e-8).
    # Each branch's accuracy against 100-digit references is test_coefficients.py's job.
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.normal(size=group.dim)
        angular = {"SO3": slice(0, 3), "SE2": slice(0, 1), "SE3": slice(0, 3)}[group.name]
        x[angular] /= np.linalg.norm(x[angular])
        below, above = x.copy(), x.copy()
        below[angular] *= 1 - 1e-9
        above[angular] *= 1 + 1e-9
        d = rng.normal(size=group.dim)
        for name in ("exp", "dexp", "dexp_inv"):
            np.testing.assert_allclose(getattr(group, name)(below), getattr(group, name)(above), atol=1e-8)
        np.testing.assert_allclose(group.D_dexp_inv(below, d), group.D_dexp_inv(above, d), atol=1e-8)


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@pytest.mark.parametrize("name", ["cay", "exp"])
def test_the_paired_maps_at_minus_xi(group, name):
    """`UncheckedTau.d_inv_both` and `D_d_inv_both` (the Cayley identities of (2.14)) against the maps at −ξ."""
    rng = np.random.default_rng(8)
    tau = group.unchecked.tau(name)
    x, d = 0.7 * rng.normal(size=(5, group.dim)), rng.normal(size=(5, group.dim))
    A, Am = tau.d_inv_both(x)
    np.testing.assert_allclose(A, tau.d_inv(x), rtol=0, atol=1e-13)
    np.testing.assert_allclose(Am, tau.d_inv(-x), rtol=0, atol=1e-13)
    D, Dm = tau.D_d_inv_both(x, d)
    np.testing.assert_allclose(D, tau.D_d_inv(x, d), rtol=0, atol=1e-13)
    np.testing.assert_allclose(Dm, tau.D_d_inv(-x, d), rtol=0, atol=1e-13)
