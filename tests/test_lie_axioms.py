"""Group axioms and the defining identities of exp, log and cay, on SO(3), SE(2), SE(3) and on the
generic matrix groups built from the same bases. Independent references: scipy.linalg.expm and logm."""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given
from hypothesis import strategies as st
from lie_strategies import GENERIC, SPECIALISED, algebra, elements

GROUPS = list(SPECIALISED) + list(GENERIC.values())
ATOL = 1e-10


def close(a, b, atol=ATOL):
    np.testing.assert_allclose(a, b, atol=atol, rtol=0)


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_group_axioms(group, data):
    a, b, c = (data.draw(elements(group)) for _ in range(3))
    eye = group.identity()
    close(group.compose(a, eye), a)
    close(group.compose(eye, a), a)
    close(group.compose(a, group.inverse(a)), eye)
    close(group.compose(group.inverse(a), a), eye)
    close(group.compose(group.compose(a, b), c), group.compose(a, group.compose(b, c)))
    assert group.is_element(group.compose(a, b), tolerance=1e-9)


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_exp_matches_expm(group, data):
    x = data.draw(algebra(group))
    close(group.exp(x), scipy.linalg.expm(group.hat(x)), atol=1e-12 * max(1.0, np.abs(x).max() ** 2))


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_log_inverts_exp_away_from_cut_locus(group, data):
    x = data.draw(algebra(group, max_angle=np.pi - 1e-3))
    close(group.log(group.exp(x)), x, atol=1e-9)
    g = group.exp(x)
    close(group.exp(group.log(g)), g)
    close(group.log(g), group.vee(np.real(scipy.linalg.logm(g))), atol=1e-8)


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
@given(data=st.data())
def test_cayley_identities(group, data):
    x = data.draw(algebra(group)) * data.draw(st.sampled_from([1.0, 3.0]))
    close(group.cay(x) @ group.cay(-x), group.identity())
    assert group.is_element(group.cay(x), tolerance=1e-9)
    close(group.cay_inv(group.cay(x)), x, atol=1e-9 * max(1.0, np.abs(x).max() ** 2))
    if group in SPECIALISED:  # the generic groups compute cay by this very formula
        eye = np.eye(group.n)
        close(group.cay(x), np.linalg.solve(eye - group.hat(x) / 2, eye + group.hat(x) / 2))


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_log_at_the_cut_locus_and_identity(group):
    # A rotation by exactly π and the identity, where naive log formulas divide by zero.
    x = np.zeros(group.dim)
    x[0] = np.pi
    g = group.exp(x)
    close(group.exp(group.log(g)), g)
    assert abs(abs(group.log(g)[0]) - np.pi) < 1e-12
    close(group.log(group.identity()), np.zeros(group.dim))


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_batch_axes_broadcast(group):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4, 3, group.dim))
    d = rng.normal(size=(group.dim,))
    for name in ("exp", "cay", "dexp", "dexp_inv", "dcay", "dcay_inv", "ad", "ad_star", "hat"):
        batched = getattr(group, name)(x)
        assert batched.shape[:2] == (4, 3)
        close(batched[2, 1], getattr(group, name)(x[2, 1]), atol=0)
    for name in ("D_dexp_inv", "D_dcay_inv"):
        batched = getattr(group, name)(x, d)
        close(batched[3, 2], getattr(group, name)(x[3, 2], d), atol=0)
    g = group.exp(x)
    close(group.log(g)[1, 1], group.log(g[1, 1]), atol=0)
    close(group.Ad(g)[0, 2], group.Ad(g[0, 2]), atol=0)
