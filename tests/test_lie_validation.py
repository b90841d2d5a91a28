"""Bad input to the public Lie-group entry points raises one ValueError naming the argument and its shape."""

import numpy as np
import pytest

from dgmc_drake.lie import SE2, SE3, SO3, geodesic, quadratic
from lie_strategies import GENERIC, SPECIALISED

ALGEBRA_MAPS = ("hat", "exp", "cay", "dexp", "dexp_inv", "dcay", "dcay_inv", "ad", "ad_star")
GROUP_MAPS = ("log", "cay_inv", "Ad", "inverse")


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_wrong_shape(group):
    bad = np.zeros(group.dim + 1)
    for name in ALGEBRA_MAPS:
        with pytest.raises(ValueError, match=rf"x must have shape \(\.\.\., {group.dim}\), got shape \({group.dim + 1},\)"):
            getattr(group, name)(bad)
    for name in GROUP_MAPS:
        with pytest.raises(ValueError, match=rf"g must have shape \(\.\.\., {group.n}, {group.n}\), got shape \(2, 2\)"):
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


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_singular_points_are_refused(group):
    x = np.zeros(group.dim)
    x[0] = np.pi
    with pytest.raises(ValueError, match="cay⁻¹ is undefined at rotations by π"):
        group.cay_inv(group.exp(x))
    with pytest.raises(ValueError, match="cay⁻¹ is undefined at rotations by π"):
        GENERIC[group.name].cay_inv(group.exp(x))
    flip = group.identity()
    flip[1, 1] = flip[0, 0] = -1.0  # a rotation by exactly π about z, as a user would type it
    with pytest.raises(ValueError, match=rf"g with shape \({group.n}, {group.n}\) is where this map is singular"):
        group.cay_inv(flip)
