"""The maps on pydrake AutoDiffXd and symbolic.Expression object arrays, as the DMOC programs use them.

AutoDiffXd: values equal the float results, and derivatives equal the analytic tangents
(Dτ(ξ)·δ = hat(dτ_ξ δ) τ(ξ), and D dτ⁻¹·δ). Symbolic: the Cayley family builds Expressions that
evaluate to the float results; the exponential family refuses symbolic input with a TypeError.
"""

import numpy as np
import pytest
from lie_strategies import ANGULAR, GENERIC, SPECIALISED
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.symbolic import Evaluate, Expression, Variable

RNG = np.random.default_rng(7)


def seeded(x, d):
    """ξ + tδ as AutoDiffXd with derivative δ (one derivative, t)."""
    return np.array([AutoDiffXd(v, [w]) for v, w in zip(x, d)], dtype=object)


def value_and_derivative(array):
    return ExtractValue(array).reshape(array.shape), ExtractGradient(array.reshape(-1)).reshape(array.shape)


@pytest.mark.parametrize("map_name", ["cay", "exp"])
@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.5, 1 - 1e-9, 1.0, 1 + 1e-9, 2.5])
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_autodiff_through_every_map(group, map_name, angle):
    # Angles at the identity, near it, at the series/closed-form switch (θ = 1) and large.
    tau = group.tau(map_name)
    x = RNG.normal(size=group.dim)
    angular = ANGULAR[group.name]
    x[angular] *= angle / np.linalg.norm(x[angular])
    d = RNG.normal(size=group.dim)
    ax = seeded(x, d)
    value, derivative = value_and_derivative(tau(ax))
    np.testing.assert_allclose(value, tau(x), atol=1e-14)
    np.testing.assert_allclose(derivative, group.hat(tau.d(x) @ d) @ tau(x), atol=1e-11)
    value, derivative = value_and_derivative(tau.d_inv(ax))
    np.testing.assert_allclose(value, tau.d_inv(x), atol=1e-14)
    np.testing.assert_allclose(derivative, tau.D_d_inv(x, d), atol=1e-10)
    for name in ("d", "d_inv"):
        np.testing.assert_allclose(value_and_derivative(getattr(tau, name)(ax))[0], getattr(tau, name)(x), atol=1e-14)
    np.testing.assert_allclose(value_and_derivative(tau.D_d_inv(ax, d))[0], tau.D_d_inv(x, d), atol=1e-13)
    g = group.cay(x)
    ag = np.array([[AutoDiffXd(v, [0.0]) for v in row] for row in g], dtype=object)
    np.testing.assert_allclose(value_and_derivative(group.cay_inv(ag))[0], group.cay_inv(g), atol=1e-12)
    np.testing.assert_allclose(value_and_derivative(group.Ad(ag))[0], group.Ad(g), atol=1e-14)
    np.testing.assert_allclose(value_and_derivative(group.inverse(ag))[0], group.inverse(g), atol=1e-14)


# Drake's symbolic Expressions raise the floating-point "invalid" flag inside numpy's object loops
# (NaN-boxed constants); under pytest numpy reports it. The values are checked below.
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_cayley_family_is_symbolic(group):
    variables = [Variable(f"x{i}") for i in range(group.dim)]
    directions = [Variable(f"d{i}") for i in range(group.dim)]
    x_sym, d_sym = np.array(variables, dtype=object), np.array(directions, dtype=object)
    x, d = RNG.normal(size=group.dim), RNG.normal(size=group.dim)
    env = {**dict(zip(variables, x)), **dict(zip(directions, d))}

    def evaluate(expressions):
        as_expression = np.vectorize(lambda e: e if isinstance(e, Expression) else Expression(e), otypes=[object])
        return Evaluate(as_expression(expressions), env).reshape(np.shape(expressions))

    for name in ("hat", "cay", "dcay", "dcay_inv", "ad", "ad_star"):
        np.testing.assert_allclose(
            evaluate(getattr(group, name)(x_sym)), getattr(group, name)(x), atol=1e-12, err_msg=name
        )
    np.testing.assert_allclose(evaluate(group.D_dcay_inv(x_sym, d_sym)), group.D_dcay_inv(x, d), atol=1e-12)
    np.testing.assert_allclose(evaluate(group.dexp_inv_series(x_sym, 4)), group.dexp_inv_series(x, 4), atol=1e-12)
    np.testing.assert_allclose(
        evaluate(group.D_dexp_inv_series(x_sym, d_sym, 4)), group.D_dexp_inv_series(x, d, 4), atol=1e-12
    )
    cay_sym = group.cay(x_sym)
    np.testing.assert_allclose(evaluate(group.cay_inv(cay_sym)), x, atol=1e-12)
    np.testing.assert_allclose(evaluate(group.Ad(cay_sym)), group.Ad(group.cay(x)), atol=1e-12)
    np.testing.assert_allclose(evaluate(group.vee(group.hat(x_sym))), x, atol=1e-12)


@pytest.mark.parametrize("name", ["exp", "dexp", "dexp_inv"])
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_exponential_family_refuses_symbolic_input(group, name):
    x_sym = np.array([Variable(f"x{i}") for i in range(group.dim)], dtype=object)
    with pytest.raises(TypeError, match=f"{group.name}.{name}: x holds symbolic.Expression entries"):
        getattr(group, name)(x_sym)
    with pytest.raises(TypeError, match="D_dexp_inv"):
        group.D_dexp_inv(x_sym, np.ones(group.dim))


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_log_takes_floats_only(group):
    g = np.vectorize(lambda v: AutoDiffXd(v, [0.0]), otypes=[object])(group.identity())
    with pytest.raises(TypeError, match=f"{group.name}.log: g holds Drake scalar objects"):
        group.log(g)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("group", list(GENERIC.values()), ids=lambda g: g.name)
def test_generic_group_polynomial_maps_are_symbolic(group):
    variables = [Variable(f"x{i}") for i in range(group.dim)]
    x_sym, x = np.array(variables, dtype=object), RNG.normal(size=group.dim)
    d = RNG.normal(size=group.dim)
    env = dict(zip(variables, x))
    as_expression = np.vectorize(lambda e: e if isinstance(e, Expression) else Expression(e), otypes=[object])
    for name in ("hat", "ad", "ad_star", "dcay_inv"):
        value = Evaluate(as_expression(getattr(group, name)(x_sym)), env)
        np.testing.assert_allclose(value, getattr(group, name)(x), atol=1e-12, err_msg=name)
    value = Evaluate(as_expression(group.D_dcay_inv(x_sym, d)), env)
    np.testing.assert_allclose(value, group.D_dcay_inv(x, d), atol=1e-12)
    value = Evaluate(as_expression(group.dexp_inv_series(x_sym, 3)), env)
    np.testing.assert_allclose(value, group.dexp_inv_series(x, 3), atol=1e-12)
    with pytest.raises(TypeError, match=rf"{group.name}.cay: x holds Drake scalar objects"):
        group.cay(x_sym)
