"""Initial trajectories (Sec. 2.9.1) meet all four boundary conditions, for both maps.

The reconstruction is re-done independently here with scipy's expm (τ = exp) or the generic Cayley map
of MatrixGroup (τ = cay), not with the code that built the trajectory.
"""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given
from hypothesis import strategies as st
from lie_strategies import GENERIC, SPECIALISED, algebra

from dgmc_drake.lie import geodesic, quadratic, quadratic_curve

EXACT = 1e-9


def reconstruct(group, g0, xi, h, tau):
    generic = GENERIC[group.name]
    g = [g0]
    for x in xi:
        step = scipy.linalg.expm(generic.hat(h * x)) if tau == "exp" else generic.cay(h * x)
        g.append(g[-1] @ step)
    return np.array(g)


@pytest.mark.parametrize("method", [geodesic, quadratic], ids=["geodesic", "quadratic"])
@pytest.mark.parametrize("tau", ["cay", "exp"])
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
@given(data=st.data())
def test_four_boundary_conditions(group, tau, method, data):
    N = data.draw(st.integers(3, 40))
    h = data.draw(st.floats(0.01, 0.5))
    g0 = group.exp(data.draw(algebra(group, max_angle=2.0)))
    gT = group.exp(data.draw(algebra(group, max_angle=2.0)))
    xi0 = data.draw(algebra(group, max_angle=1.0, max_translation=1.0)) * 0.2
    xiT = data.draw(algebra(group, max_angle=1.0, max_translation=1.0)) * 0.2
    g, xi = method(group, g0, xi0, gT, xiT, N, h, tau)
    assert g.shape == (N + 1, group.n, group.n) and xi.shape == (N, group.dim)
    np.testing.assert_allclose(g[0], g0, atol=0)
    np.testing.assert_allclose(xi[0], xi0, atol=0)
    np.testing.assert_allclose(xi[-1], xiT, atol=0)
    independent = reconstruct(group, g0, xi, h, tau)
    np.testing.assert_allclose(independent, g, atol=EXACT)
    np.testing.assert_allclose(independent[-1], gT, atol=EXACT)


@pytest.mark.parametrize("tau", ["cay", "exp"])
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_geodesic_has_constant_middle_velocity(group, tau):
    rng = np.random.default_rng(3)
    g, xi = geodesic(
        group,
        group.identity(),
        rng.normal(size=group.dim) * 0.1,
        group.exp(rng.normal(size=group.dim)),
        rng.normal(size=group.dim) * 0.1,
        12,
        0.2,
        tau,
    )
    np.testing.assert_allclose(xi[1:-1], np.repeat(xi[1:2], 10, axis=0), atol=1e-14)


@pytest.mark.parametrize("tau", ["cay", "exp"])
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
@given(data=st.data())
def test_continuous_quadratic_curve_meets_prop_5(group, tau, data):
    T = data.draw(st.floats(0.5, 5.0))
    g0 = group.exp(data.draw(algebra(group, max_angle=2.0)))
    gT = group.exp(data.draw(algebra(group, max_angle=2.0)))
    xi0, xiT = data.draw(algebra(group, max_angle=1.0)), data.draw(algebra(group, max_angle=1.0))
    curve = quadratic_curve(group, g0, xi0, gT, xiT, T, tau)
    (g_start, g_end), (v_start, v_end) = curve(np.array([0.0, T]))
    np.testing.assert_allclose(g_start, g0, atol=1e-12)
    np.testing.assert_allclose(v_start, xi0, atol=1e-12)
    np.testing.assert_allclose(g_end, gT, atol=1e-9)
    np.testing.assert_allclose(v_end, xiT, atol=1e-9)
    # ξ(t) = g⁻¹ ġ, checked by a central difference of the curve itself.
    t, eps = 0.37 * T, 1e-6
    (g_minus, g_plus), _ = curve(np.array([t - eps, t + eps]))
    (g_t,), (v_t,) = curve(np.array([t]))
    np.testing.assert_allclose(group.vee(group.inverse(g_t) @ (g_plus - g_minus) / (2 * eps)), v_t, atol=1e-6)


@pytest.mark.parametrize("tau", ["cay", "exp"])
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_corollary_1_rest_to_rest(group, tau):
    rng = np.random.default_rng(5)
    g0, gT, T = group.exp(rng.normal(size=group.dim)), group.exp(rng.normal(size=group.dim)), 3.0
    rest = np.zeros(group.dim)
    curve = quadratic_curve(group, g0, rest, gT, rest, T, tau)
    t = np.linspace(0, T, 7)
    tau_map = group.tau(tau)
    delta = tau_map.inv(group.inverse(g0) @ gT)
    expected = g0 @ tau_map((3 * t**2 / T**2 - 2 * t**3 / T**3)[:, None] * delta)
    np.testing.assert_allclose(curve(t)[0], expected, atol=1e-12)


@pytest.mark.parametrize("method", [geodesic, quadratic], ids=["geodesic", "quadratic"])
@pytest.mark.parametrize("tau", ["cay", "exp"])
@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_boundary_conditions_across_a_half_turn(group, tau, method):
    # Ends a rotation by (almost) π apart about a generic axis, with the fewest segments that keep
    # every cay step below a half turn (N = 4 for cay; N = 3 for exp, whose single step may be π).
    angular = {"SO3": slice(0, 3), "SE2": slice(0, 1), "SE3": slice(0, 3)}[group.name]
    axis = np.array([0.48, 0.6, 0.64])[angular]
    for angle in (np.pi, np.pi - 1e-6):
        x = np.zeros(group.dim)
        x[angular] = angle * axis / np.linalg.norm(axis)
        x[angular.stop :] = 2.0
        goal = group.exp(x)
        rest = np.zeros(group.dim)
        for N in (3 if tau == "exp" else 4, 10):
            g, xi = method(group, group.identity(), rest, goal, rest, N, 0.1, tau)
            np.testing.assert_allclose(reconstruct(group, group.identity(), xi, 0.1, tau)[-1], goal, atol=EXACT)


@pytest.mark.parametrize("group", SPECIALISED, ids=lambda g: g.name)
def test_thesis_cayley_curve_is_available_and_exact(group):
    rng = np.random.default_rng(11)
    goal = group.exp(rng.normal(size=group.dim))
    rest = np.zeros(group.dim)
    g, xi = quadratic(group, group.identity(), rest, goal, rest, 12, 0.1, tau="cay", curve_map="cay")
    np.testing.assert_allclose(reconstruct(group, group.identity(), xi, 0.1, "cay")[-1], goal, atol=EXACT)
