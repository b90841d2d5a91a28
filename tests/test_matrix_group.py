"""General matrix subgroups (Sec. 2.6.4): the generic maps reproduce the specialised closed forms,
the trace pairing and kinetic metric match the thesis' examples, and a group that is not a rigid
motion group (the affine group of the line, and SL(2)) satisfies the same identities."""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from lie_strategies import GENERIC, SPECIALISED, algebra

from dgmc_drake.lie import SE3, SO3, MatrixGroup

MAPS_OF_X = ("hat", "exp", "cay", "dexp", "dexp_inv", "dcay", "dcay_inv", "ad", "ad_star")


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
@given(data=st.data())
def test_generic_maps_reproduce_the_closed_forms(group, data):
    generic = GENERIC[group.name]
    x, d = data.draw(algebra(group, max_angle=np.pi - 1e-3)), data.draw(algebra(group))
    for name in MAPS_OF_X:
        np.testing.assert_allclose(getattr(generic, name)(x), getattr(group, name)(x), atol=1e-10, err_msg=name)
    for name in ("D_dexp_inv", "D_dcay_inv"):
        np.testing.assert_allclose(getattr(generic, name)(x, d), getattr(group, name)(x, d), atol=1e-9, err_msg=name)
    g = group.exp(x)
    for name in ("log", "Ad", "inverse"):
        np.testing.assert_allclose(getattr(generic, name)(g), getattr(group, name)(g), atol=1e-9, err_msg=name)
    np.testing.assert_allclose(generic.cay_inv(group.cay(x)), group.cay_inv(group.cay(x)), atol=1e-9)


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_trace_pairing_is_found_and_equals_the_coordinate_pairing(group):
    generic = MatrixGroup(group.basis)
    np.testing.assert_allclose(generic.trace_pairing, group.trace_pairing)
    rng = np.random.default_rng(2)
    mu, x = rng.normal(size=(2, group.dim))
    assert np.isclose(generic.pairing(mu, x), mu @ x)


def test_kinetic_metric_examples_of_section_2_6_4():
    I1, I2, I3, m = 2.0, 3.0, 4.5, 7.0
    I_d = np.diag([-I1 + I2 + I3, -I2 + I1 + I3, -I3 + I1 + I2])
    np.testing.assert_allclose(MatrixGroup(SO3.basis).inertia(I_d), np.diag([I1, I2, I3]), atol=1e-12)
    I_d4 = np.diag([-I1 + I2 + I3, -I2 + I1 + I3, -I3 + I1 + I2, m])
    # The thesis' SE(3) example: with K = diag(1/2, 1/2, 1/2, 1) the translational entries are m.
    np.testing.assert_allclose(MatrixGroup(SE3.basis).inertia(I_d4), np.diag([I1, I2, I3, m, m, m]), atol=1e-12)


AFFINE_LINE = MatrixGroup(np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 1.0], [0.0, 0.0]]]), name="Aff(1)")
# sl(2) with basis H, √2·E, √2·F: K = I/2 makes it orthonormal under tr(K ξᵀη).
SL2 = MatrixGroup(
    np.array([[[1.0, 0.0], [0.0, -1.0]], [[0.0, 2**0.5], [0.0, 0.0]], [[0.0, 0.0], [2**0.5, 0.0]]]), name="SL(2)"
)


@pytest.mark.parametrize("group", [AFFINE_LINE, SL2], ids=lambda g: g.name)
@given(
    x=arrays(np.float64, (3,), elements=st.floats(-0.8, 0.8, allow_subnormal=False)),
    d=arrays(np.float64, (3,), elements=st.floats(-1, 1, allow_subnormal=False)),
)
def test_non_rigid_groups_satisfy_the_tangent_identities(group, x, d):
    x, d = x[: group.dim], d[: group.dim]
    eps = 1e-6
    np.testing.assert_allclose(group.exp(x), scipy.linalg.expm(group.hat(x)), atol=1e-12)
    np.testing.assert_allclose(group.log(group.exp(x)), x, atol=1e-9)
    np.testing.assert_allclose(group.cay(x) @ group.cay(-x), np.eye(2), atol=1e-12)
    for name in ("cay", "exp"):
        tau = group.tau(name)
        numeric = (tau(x + eps * d) - tau(x - eps * d)) / (2 * eps)
        np.testing.assert_allclose(numeric, group.hat(tau.d(x) @ d) @ tau(x), atol=1e-7)
        numeric = (tau.d_inv(x + eps * d) - tau.d_inv(x - eps * d)) / (2 * eps)
        np.testing.assert_allclose(numeric, tau.D_d_inv(x, d), atol=1e-7)
    g = group.exp(x)
    np.testing.assert_allclose(g @ group.exp(d) @ np.linalg.inv(g), group.exp(group.Ad(g) @ d), atol=1e-9)


def test_bad_bases_are_refused():
    with pytest.raises(ValueError, match="not linearly independent"):
        MatrixGroup(np.array([SO3.basis[0], 2 * SO3.basis[0]]))
    with pytest.raises(ValueError, match="not closed under the commutator"):
        MatrixGroup(SO3.basis[:2])
    with pytest.raises(ValueError, match=r"shape \(k, n, n\)"):
        MatrixGroup(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="does not make the basis orthonormal"):
        MatrixGroup(SO3.basis, trace_pairing=np.eye(3))
    with pytest.raises(ValueError, match="no diagonal trace_pairing"):
        MatrixGroup(np.array([[[1.0, 1.0], [0.0, 0.0]], [[0.0, 1.0], [0.0, 0.0]]]))


@pytest.mark.parametrize("d", [1, 2, 3])
def test_translations_match_the_generic_group(d):
    from dgmc_drake.lie import Translations

    group, rng = Translations(d), np.random.default_rng(d)
    generic = MatrixGroup(group.basis)
    x, y = rng.normal(size=(2, 4, d))
    for name in MAPS_OF_X:
        np.testing.assert_allclose(getattr(group, name)(x), getattr(generic, name)(x), atol=1e-12, err_msg=name)
    for name in ("D_dexp_inv", "D_dcay_inv"):
        np.testing.assert_allclose(getattr(group, name)(x, y), getattr(generic, name)(x, y), atol=1e-12)
    g = group.exp(x)
    for name in ("log", "cay_inv", "Ad", "inverse"):
        np.testing.assert_allclose(getattr(group, name)(g), getattr(generic, name)(g), atol=1e-12, err_msg=name)
    np.testing.assert_allclose(group.exp(x) @ group.exp(y), group.exp(x + y), atol=1e-12)
    np.testing.assert_allclose(generic.trace_pairing, group.trace_pairing)
    with pytest.raises(ValueError, match=f"is not an element of R{d}"):
        group.log(2 * np.eye(d + 1))
