"""The transcription core and its force rules: every derivative against central differences, the declared
sparsity against the Jacobian, and a program re-solved for new boundary states against a fresh build.

Central differences with step ε = 1e-6 have truncation error O(ε² f''') and rounding error O(u f/ε), u the
unit round-off: about 1e-10 relative for these smooth maps of order-one arguments, so 1e-7 relative leaves
a margin of three orders of magnitude."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from dgmc_drake.lie import SE2, SE3, SO3
from dgmc_drake.mechanics.euler_poincare import force_along_segment, legendre, midpoint, midpoint_momenta
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.optimization.galerkin import GalerkinProblem
from dgmc_drake.optimization.midpoint import MidpointProblem, NodalProblem
from dgmc_drake.vehicles import Boat, Helicopter, PointMass, RigidBody

STEP = 1e-6
TOLERANCE = 1e-7


def central(function, x, step=STEP):
    """Central differences of a vector function at x, as columns (rows, len(x))."""
    x = np.asarray(x, float)
    columns = []
    for e in np.eye(len(x)):
        columns.append((np.asarray(function(x + step * e)) - np.asarray(function(x - step * e))) / (2 * step))
    return np.array(columns).T


def close(analytic, numeric):
    scale = max(1.0, float(np.abs(numeric).max()))
    return float(np.abs(np.asarray(analytic) - numeric).max()) <= TOLERANCE * scale


VEHICLES = {
    "rigid_body": lambda: RigidBody(),
    "boat": lambda: Boat(wind=(0.5, -0.3)),
    "helicopter": lambda: Helicopter(),
    "helicopter_wind": lambda: Helicopter(wind=(0.4, -0.7, 0.2)),
    "point_mass_2": lambda: PointMass(2),
    "point_mass_3": lambda: PointMass(3),
}


def random_state(vehicle, rng):
    group = vehicle.group
    return (
        group.exp(rng.normal(size=group.dim)),
        rng.normal(size=group.dim),
        rng.normal(size=len(vehicle.control_names)),
    )


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_force_terms_are_the_derivatives_of_the_force(name):
    vehicle = VEHICLES[name]()
    rng = np.random.default_rng(1)
    g, xi, c = random_state(vehicle, rng)
    F, dF_dg, dF_dxi, dF_dc = vehicle.force_terms(g, xi, c)
    n = g.shape[0]
    force = lambda *args: vehicle.force_terms(*args)[0]  # noqa: E731
    assert close(dF_dg.reshape(len(F), -1), central(lambda e: force(e.reshape(n, n), xi, c), g.ravel()))
    assert close(dF_dxi, central(lambda v: force(g, v, c), xi))
    assert close(dF_dc, central(lambda u: force(g, xi, u), c))
    # the integrator's force model: the derivative along g·exp(δ)
    _, dF_ddelta, _ = vehicle.body_force(g, xi, c)
    assert close(dF_ddelta, central(lambda d: force(g @ vehicle.group.exp(d), xi, c), np.zeros(vehicle.group.dim)))


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_force_terms_batch_and_take_complex_and_autodiff_entries(name):
    vehicle = VEHICLES[name]()
    rng = np.random.default_rng(2)
    states = [random_state(vehicle, rng) for _ in range(4)]
    g, xi, c = (np.array([s[i] for s in states]) for i in range(3))
    batched = vehicle.force_terms(g, xi, c)
    for i, state in enumerate(states):
        for part, single in zip(batched, vehicle.force_terms(*state)):
            np.testing.assert_allclose(part[i], single, rtol=0, atol=1e-14)
    complex_force = vehicle.force_terms(g.astype(complex), xi.astype(complex), c.astype(complex))[0]
    np.testing.assert_allclose(complex_force, batched[0], rtol=0, atol=1e-14)
    seeded = InitializeAutoDiff(c[0]).reshape(-1)
    autodiff = vehicle.force_terms(g[0], xi[0], seeded)[0]
    np.testing.assert_allclose(ExtractGradient(autodiff), batched[3][0], rtol=0, atol=1e-14)


@pytest.mark.parametrize("group", [SO3, SE2, SE3], ids=lambda g: g.name)
@pytest.mark.parametrize("tau", ["cay", "exp"])
def test_legendre_and_midpoint_momenta_derivatives(group, tau):
    rng = np.random.default_rng(3)
    maps = group.unchecked.tau(tau)
    A = rng.normal(size=(group.dim, group.dim))
    M = A @ A.T + group.dim * np.eye(group.dim)
    xi, h = rng.normal(size=group.dim), 0.3
    terms = legendre(maps, M, h, xi, derivatives=True)
    assert close(terms.leaving_xi, central(lambda v: legendre(maps, M, h, v).leaving, xi))
    assert close(terms.arriving_xi, central(lambda v: legendre(maps, M, h, v).arriving, xi))
    assert close(terms.leaving_h, central(lambda s: legendre(maps, M, s[0], xi).leaving, [h])[:, 0])
    assert close(terms.arriving_h, central(lambda s: legendre(maps, M, s[0], xi).arriving, [h])[:, 0])
    # a configuration-dependent force through the midpoint g τ(hξ/2): F = Rᵀa-like, linear in g's entries
    g = group.exp(rng.normal(size=group.dim))
    W = rng.normal(size=(group.dim, group.n, group.n))

    def force(g_mid):
        return np.einsum("kab,...ab->...k", W, g_mid)

    def momenta(v, s):
        return midpoint_momenta(maps, M, s, v, force(midpoint(maps, g, s, v).configuration))

    mid = midpoint(maps, g, h, xi)
    dF_dmid = group.unchecked.left_derivative(mid.configuration, np.broadcast_to(W, (group.dim,) + W.shape[1:]))
    force_xi, force_h = force_along_segment(mid.tangent, h, xi, dF_dmid, np.zeros((group.dim, group.dim)))
    terms = midpoint_momenta(maps, M, h, xi, force(mid.configuration), force_xi, force_h)
    assert close(terms.leaving_xi, central(lambda v: momenta(v, h).leaving, xi))
    assert close(terms.arriving_xi, central(lambda v: momenta(v, h).arriving, xi))
    assert close(terms.leaving_h, central(lambda s: momenta(xi, s[0]).leaving, [h])[:, 0])
    assert close(terms.arriving_h, central(lambda s: momenta(xi, s[0]).arriving, [h])[:, 0])


def boat_goal():
    return np.array([[0.0, -1.0, 6.0], [1.0, 0.0, 8.0], [0.0, 0.0, 1.0]])


PROBLEMS = {
    "midpoint-boat": lambda t: DmocProblem(
        Boat(wind=(0.5, -0.3), h=0.5), 10, (np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3)), **t
    ),
    "midpoint-helicopter": lambda t: DmocProblem(
        Helicopter(), 9, (np.eye(4), np.zeros(6)), (SE3.exp([0, 0, 0.5, 3, 1, 2]), np.zeros(6)), **t
    ),
    "midpoint-boat-keel": lambda t: DmocProblem(
        Boat(h=0.5),
        10,
        (np.eye(3), np.zeros(3)),
        (boat_goal(), np.zeros(3)),
        velocity_subspace=np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]),
        **t,
    ),
    "nodal-calm-boat": lambda t: DmocProblem(
        Boat(damping=np.zeros((3, 3)), wind=(0.5, -0.3), h=0.5),
        10,
        (np.eye(3), np.zeros(3)),
        (boat_goal(), np.zeros(3)),
        force_rule="nodal",
        **t,
    ),
    "nodal-helicopter": lambda t: DmocProblem(
        Helicopter(), 9, (np.eye(4), np.zeros(6)), (SE3.exp([0, 0, 0.5, 3, 1, 2]), None), force_rule="nodal", **t
    ),
    "galerkin-boat": lambda t: DmocProblem(
        Boat(wind=(0.5, -0.3), h=0.5),
        10,
        (np.eye(3), np.zeros(3)),
        (boat_goal(), np.zeros(3)),
        force_rule="galerkin",
        **t,
    ),
    "galerkin-rigid-body-exp": lambda t: DmocProblem(
        RigidBody(map="exp"),
        10,
        (np.eye(3), np.zeros(3)),
        (SO3.exp([1.0, -0.5, 2.0]), np.zeros(3)),
        force_rule="galerkin",
        stages=2,
        **t,
    ),
}


@pytest.mark.parametrize("free_time", [False, True], ids=["fixed-h", "free-h"])
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_block_constraints_jacobians_and_sparsity(name, free_time):
    """Every dynamics block of every rule: its Jacobian on AutoDiffXd against central differences of its
    float values, at a generic point (configurations near the group, h inside its bounds), and every
    nonzero of it inside the sparsity declared to the solver."""
    problem = PROBLEMS[name]({"duration": (3.0, 8.0)} if free_time else {})
    rng = np.random.default_rng(4)
    guess = problem.initial_guess()
    problem.set_initial_guess(guess)
    x0 = problem.prog.initial_guess()
    x0 = x0 + 0.05 * rng.normal(size=len(x0))
    for binding in problem.dynamics_bindings + [problem.goal_binding]:
        indices = problem.prog.FindDecisionVariableIndices(binding.variables())
        x = x0[indices]
        evaluator = binding.evaluator()
        analytic = ExtractGradient(evaluator.Eval(InitializeAutoDiff(x)))
        assert close(analytic, central(evaluator.Eval, x)), evaluator.get_description()
        pattern = np.zeros(analytic.shape, dtype=bool)
        declared = evaluator.gradient_sparsity_pattern()
        if declared is None:
            continue
        for row, column in declared:
            pattern[row, column] = True
        assert not np.any(analytic[~pattern]), evaluator.get_description()


def test_the_rule_classes_are_dmoc_problems():
    body, ends = RigidBody(h=0.1), ((np.eye(3), np.zeros(3)), (SO3.exp([0.3, 0.2, 0.1]), np.zeros(3)))
    for rule, cls in (("midpoint", MidpointProblem), ("nodal", NodalProblem), ("galerkin", GalerkinProblem)):
        problem = DmocProblem(body, 4, *ends, force_rule=rule)
        assert type(problem) is cls and isinstance(problem, DmocProblem) and problem.force_rule == rule
    assert type(NodalProblem(body, 4, *ends)) is NodalProblem
    with pytest.raises(ValueError, match="force_rule must be one of"):
        DmocProblem(body, 4, *ends, force_rule="trapezoid")
    with pytest.raises(ValueError, match="poses force_rule='nodal'"):
        NodalProblem(body, 4, *ends, force_rule="midpoint")


@pytest.mark.parametrize("rule", ["midpoint", "nodal", "galerkin"])
def test_a_program_re_solved_for_new_boundaries_matches_a_fresh_build(rule):
    """Build once, solve many: new start and goal states and bounds on the program as built give the
    optimum of a program built for them (cost to 1e-9 relative, velocities to 1e-6)."""
    body = RigidBody(h=1 / 16)
    start, goal = (SO3.exp([0.1, 0.0, -0.2]), np.array([0.1, 0.0, 0.0])), (SO3.exp([1.0, -0.5, 0.7]), np.zeros(3))
    reused = DmocProblem(body, 16, (np.eye(3), np.zeros(3)), (SO3.exp([0.3, 0.2, 0.1]), np.zeros(3)), force_rule=rule)
    first = reused.solve("snopt")
    assert first.success, first.status
    reused.set_start(start)
    reused.set_goal(goal)
    reused.set_control_bounds((-11.0, 11.0))  # active: the unbounded optima need 12.2–14.4 N·m
    again = reused.solve("snopt", initial_guess="quadratic")
    fresh = DmocProblem(body, 16, start, goal, force_rule=rule, control_bounds=(-11.0, 11.0)).solve("snopt")
    assert again.success and fresh.success, (again.status, fresh.status)
    assert again.cost == pytest.approx(fresh.cost, rel=1e-9)
    assert np.abs(again.trajectory.xi - fresh.trajectory.xi).max() < 1e-6
    assert np.abs(again.trajectory.controls).max() <= 11.0 + 1e-9
    g, _ = again.trajectory.resimulate(body, start[1])
    assert np.abs(g[-1] - goal[0]).max() < 1e-6
    with pytest.raises(ValueError, match="built with a fixed goal velocity"):
        reused.set_goal((goal[0], None))


def test_a_boat_program_follows_a_new_wind():
    """The force model is read at every evaluation: `Boat.set_wind` changes the program as built."""
    ends = ((np.eye(3), np.zeros(3)), (boat_goal(), np.zeros(3)))
    boat = Boat(wind=(0.0, 0.0), h=0.5)
    problem = DmocProblem(boat, 12, *ends)
    boat.set_wind((0.6, -0.4))
    again = problem.solve("snopt")
    fresh = DmocProblem(Boat(wind=(0.6, -0.4), h=0.5), 12, *ends).solve("snopt")
    assert again.success and again.cost == pytest.approx(fresh.cost, rel=1e-9)
    with pytest.raises(ValueError, match="wind must be a finite"):
        boat.set_wind((np.nan, 0.0))
