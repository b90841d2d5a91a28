"""Bad input to the public Lie-group entry points raises one ValueError naming the argument and its shape."""

import numpy as np
import pytest
from lie_strategies import ANGULAR, GENERIC, SPECIALISED
from pydrake.autodiffutils import AutoDiffXd

from dgmc_drake.lie import SE2, SE3, SO3, geodesic, quadratic, quadratic_curve

ALGEBRA_MAPS = ("hat", "exp", "cay", "dexp", "dexp_inv", "dcay", "dcay_inv", "ad", "ad_star")
GROUP_MAPS = ("log", "cay_inv", "Ad", "inverse")


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_wrong_shape(group):
    bad = np.zeros(group.dim + 1)
    for name in ALGEBRA_MAPS:
        with pytest.raises(
            ValueError, match=rf"x must have shape \(\.\.\., {group.dim}\), got shape \({group.dim + 1},\)"
        ):
            getattr(group, name)(bad)
    for name in GROUP_MAPS:
        with pytest.raises(
            ValueError, match=rf"g must have shape \(\.\.\., {group.n}, {group.n}\), got shape \(2, 2\)"
        ):
            getattr(group, name)(np.eye(2))
    with pytest.raises(ValueError, match=r"d must have shape"):
        group.D_dcay_inv(np.zeros(group.dim), np.zeros(2))
    with pytest.raises(ValueError, match=r"incompatible batch shapes"):
        group.D_dexp_inv(np.zeros((2, group.dim)), np.zeros((3, group.dim)))


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_nan_and_non_numbers(group):
    x = np.zeros(group.dim)
    x[1] = np.nan
    with pytest.raises(ValueError, match=rf"x with shape \({group.dim},\) holds NaN"):
        group.exp(x)
    g = group.identity()
    g[0, 0] = np.inf
    with pytest.raises(ValueError, match=rf"g with shape \({group.n}, {group.n}\) holds NaN or infinite"):
        group.log(g)
    with pytest.raises(ValueError, match="expected real numbers"):
        group.cay(np.array(["a"] * group.dim))
    with pytest.raises(ValueError, match="cannot be read as an array"):
        group.exp([[0.0], [0.0, 1.0]])


def test_non_orthogonal_rotation_is_refused():
    R = np.eye(3)
    R[0, 1] = 0.1
    with pytest.raises(ValueError, match=r"g with shape \(3, 3\) is not an element of SO3: orthogonality"):
        SO3.log(R)
    with pytest.raises(ValueError, match=r"not an element of SO3"):
        SO3.Ad(np.diag([1.0, 1.0, -1.0]))  # a reflection
    g = np.eye(4)
    g[3, 0] = 1.0
    with pytest.raises(ValueError, match=r"g with shape \(4, 4\) is not an element of SE3: .*bottom row"):
        SE3.inverse(g)
    g = np.eye(3)
    g[:2, :2] *= 2
    with pytest.raises(ValueError, match=r"not an element of SE2"):
        SE2.cay_inv(g)
    assert not SO3.is_element(R) and SO3.is_element(np.eye(3))


def test_bad_map_names_and_orders():
    with pytest.raises(ValueError, match=r"tau: map name must be one of \('cay', 'exp'\), got 'rk4'"):
        SO3.tau("rk4")
    with pytest.raises(ValueError, match=r"order must be an integer in \[0, 38\], got -1"):
        SO3.dexp_inv_series(np.zeros(3), -1)


def test_interpolation_arguments():
    eye, rest = SE3.identity(), np.zeros(6)
    with pytest.raises(ValueError, match="N must be an integer >= 3"):
        geodesic(SE3, eye, rest, eye, rest, 2, 0.1)
    with pytest.raises(ValueError, match="h must be a positive finite number, got -0.1"):
        quadratic(SE3, eye, rest, eye, rest, 10, -0.1)
    with pytest.raises(ValueError, match=r"xi_final must have shape \(\.\.\., 6\)"):
        quadratic(SE3, eye, rest, eye, np.zeros(3), 10, 0.1)
    with pytest.raises(ValueError, match=r"g_initial must be a single state \(no batch axes\), got shape \(2, 4, 4\)"):
        quadratic(SE3, SE3.identity((2,)), rest, eye, rest, 10, 0.1)
    for h in ("abc", True, None, float("nan"), 0.0):
        with pytest.raises(ValueError, match=r"h must be a positive finite number"):
            geodesic(SE3, eye, rest, eye, rest, 10, h)
    for T in ("abc", [1, 2], None, -1.0):
        with pytest.raises(ValueError, match=r"T must be a positive finite number"):
            quadratic_curve(SE3, eye, rest, eye, rest, T)
    with pytest.raises(ValueError, match=r"xi_initial must be a single state"):
        quadratic_curve(SE3, eye, np.zeros((2, 6)), eye, rest, 1.0)
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"the displacement g_initial⁻¹ g_final cannot be expressed with cay⁻¹"):
        quadratic_curve(SE3, eye, rest, flip, rest, 1.0, tau="cay")


@pytest.mark.parametrize("group", list(SPECIALISED) + list(GENERIC.values()), ids=lambda g: g.name)
def test_cay_inv_refuses_an_exact_half_turn(group):
    # Exactly singular (1 + cos θ = 0, as for a half turn typed by hand).
    flip = np.eye(group.n)
    flip[1, 1] = flip[0, 0] = -1.0
    with pytest.raises(
        ValueError, match=rf"g with shape \({group.n}, {group.n}\): cay⁻¹ is undefined at rotations by π"
    ):
        group.cay_inv(flip)


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_cay_inv_is_accurate_near_half_turns(group):
    # A half turn about a generic axis (not exactly singular in floating point), and angles just
    # short of π: cay⁻¹ is huge but accurate, cay(cay⁻¹(g)) = g. Checked against 2 tan(θ/2).
    x = np.zeros(group.dim)
    angular = ANGULAR[group.name]
    axis = np.array([0.48, 0.6, 0.64])[angular]
    axis /= np.linalg.norm(axis)
    for angle in (np.pi, np.pi - 1e-4, np.pi - 1e-6):
        x[angular] = angle * axis
        g = group.exp(x)
        y = group.cay_inv(g)
        np.testing.assert_allclose(group.cay(y), g, atol=1e-9)
        if angle < np.pi:
            assert abs(np.linalg.norm(y[angular]) / (2 * np.tan(angle / 2)) - 1) < 1e-6


def test_exp_family_singularities_are_refused():
    with pytest.raises(ValueError, match=r"x with shape \(6,\): dexp⁻¹ is singular here"):
        SE3.dexp_inv([2 * np.pi, 0, 0, 1, 0, 0])
    with pytest.raises(ValueError, match="dexp⁻¹ is singular here"):
        SE3.D_dexp_inv([2 * np.pi, 0, 0, 1, 0, 0], np.ones(6))
    with pytest.raises(ValueError, match=r"x with shape \(3,\): the angle is too large to evaluate"):
        SO3.exp([1e200, 0.0, 0.0])
    with pytest.raises(ValueError, match="has no real logarithm in the algebra"):
        GENERIC["SE3"].log(np.diag([1.0, -1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="has no real logarithm in the algebra"):
        GENERIC["SO3"].log(np.diag([2.0, 1.0, 1.0]))


def test_object_arrays_are_checked():
    with pytest.raises(ValueError, match=r"x with shape \(3,\) holds an entry of type NoneType"):
        SO3.exp([1.0, None, 2.0])
    autodiff = np.vectorize(lambda v: AutoDiffXd(v, [1.0]), otypes=[object])(2 * np.eye(3))
    with pytest.raises(ValueError, match="is not an element of SO3"):
        SO3.Ad(autodiff)
