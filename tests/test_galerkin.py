"""The Galerkin variational integrators of order 2s and DMOC under the Galerkin rule.

Independent references: the action and its derivatives by finite differences of a curve built with
numpy's own polynomial fit; the continuous rigid body by `solve_ivp` (DOP853, tolerance 1e-12) under the
same first-order-hold torque; the effort by a dense quadrature of that torque.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dgmc_drake.lie import SE2, SO3
from dgmc_drake.mechanics.galerkin import GalerkinIntegrator, GalerkinScheme, hold_force, segment_terms
from dgmc_drake.optimization import DmocProblem, solve_with_refinement
from dgmc_drake.vehicles import Boat, RigidBody

J = np.diag([1.0, 2.0, 3.0])
GOAL = SO3.exp(np.array([1.0, -0.5, 2.0]))


def torque(t):
    """A smooth torque (N·m) with large excursions, so the discretisation error is well above rounding."""
    return np.array([3.0 * (1 - 2 * t) + np.sin(np.pi * t), -2.0 * np.cos(3 * t) + t**2, 1.5 * np.sin(2 * t) - 2 * t])


def continuous_body(controls, duration):
    """(R(T), ω(T)) from rest under the linear interpolation of node torques, by solve_ivp per segment."""
    N = len(controls) - 1
    h = duration / N

    def rhs(t, y, k):
        R, w = y[:9].reshape(3, 3), y[9:]
        s = (t - k * h) / h
        u = (1 - s) * controls[k] + s * controls[k + 1]
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.concatenate([(R @ W).ravel(), np.linalg.solve(J, np.cross(J @ w, w) + u)])

    y = np.concatenate([np.eye(3).ravel(), np.zeros(3)])
    for k in range(N):
        y = solve_ivp(rhs, (k * h, (k + 1) * h), y, method="DOP853", rtol=1e-12, atol=1e-12, args=(k,)).y[:, -1]
    return y[:9].reshape(3, 3), y[9:]


def angle(R):
    """The rotation angle, by atan2 (arccos of the trace loses everything below ~1e-8 rad)."""
    S = (R - R.T) / 2
    return float(np.arctan2(np.linalg.norm([S[2, 1], S[0, 2], S[1, 0]]), (np.trace(R) - 1) / 2))


def test_scheme_tableau():
    for s in (1, 2, 3, 4):
        scheme = GalerkinScheme(s)
        assert scheme.order == 2 * s and scheme.internal_count == s - 1
        assert scheme.weights.sum() == pytest.approx(1.0, abs=1e-15)
        for p in range(2 * s):  # Gauss–Legendre integrates t^p exactly for p < 2s
            assert scheme.weights @ scheme.times**p == pytest.approx(1 / (p + 1), abs=1e-14)
        # The Lagrange basis reproduces polynomials of degree ≤ s and their derivatives.
        for p in range(s + 1):
            assert np.allclose(scheme.basis @ scheme.nodes**p, scheme.times**p, atol=1e-13)
            assert np.allclose(
                scheme.basis_rate @ scheme.nodes**p, p * scheme.times ** max(p - 1, 0) * (p > 0), atol=1e-12
            )
    with pytest.raises(ValueError, match="stages"):
        GalerkinScheme(0)


def _action(group, tau, inertia, theta_nodes, h, scheme):
    """S = h Σ w_i ℓ(ξ_i), ξ_i = vee(g⁻¹ġ) by central differences of g(t) = τ(θ(t)), θ from numpy's polyfit."""
    times = scheme.nodes * h
    coefficients = [np.polyfit(times, theta_nodes[:, m], len(times) - 1) for m in range(group.dim)]
    theta = lambda t: np.array([np.polyval(c, t) for c in coefficients])
    curve = lambda t: group.tau(tau)(theta(t))
    total, step = 0.0, 1e-3 * h
    for c, w in zip(scheme.times, scheme.weights):
        t = c * h  # ġ by the five-point stencil: truncation ~step⁴, rounding ~1e-16/step
        rate = (curve(t - 2 * step) - 8 * curve(t - step) + 8 * curve(t + step) - curve(t + 2 * step)) / (12 * step)
        xi = group.vee(group.inverse(curve(t)) @ rate)
        total += h * w * 0.5 * xi @ inertia @ xi
    return total


@pytest.mark.parametrize("group, tau", [(SO3, "cay"), (SO3, "exp"), (SE2, "cay"), (SE2, "exp")])
def test_segment_terms_are_the_derivatives_of_the_action(group, tau):
    rng = np.random.default_rng(5)
    scheme, h = GalerkinScheme(3), 0.3
    inertia = np.diag(rng.uniform(1, 3, group.dim))
    xi = rng.normal(size=group.dim)
    internal = np.array([xi / 3 + 0.1 * rng.normal(size=group.dim), 2 * xi / 3 + 0.1 * rng.normal(size=group.dim)])
    residuals, leaving, arriving, _, _ = segment_terms(
        group, tau, inertia, None, group.identity(), xi, internal, h, scheme
    )
    nodes = lambda Theta, b: np.vstack([np.zeros(group.dim), h * b, Theta])
    S = lambda Theta, b: _action(group, tau, inertia, nodes(Theta, b), h, scheme)
    Theta, eps = h * xi, 1e-4
    for j in range(2):  # the internal equations: ∂S/∂θ_j (θ_j = h β_j)
        for m in range(group.dim):
            e = np.zeros_like(internal)
            e[j, m] = eps / h
            fd = (S(Theta, internal + e) - S(Theta, internal - e)) / (2 * eps)
            assert residuals[j, m] == pytest.approx(fd, abs=1e-7)
    tau_map = group.tau(tau)
    for m in range(group.dim):  # μ⁻ = −∂S/∂g_k and μ⁺ = ∂S/∂g_{k+1}, left-trivialised, θ nodes fixed
        eta = np.zeros(group.dim)
        eta[m] = eps
        first = lambda e: S(tau_map.inv(group.exp(-e) @ tau_map(Theta)), internal)
        last = lambda e: S(tau_map.inv(tau_map(Theta) @ group.exp(e)), internal)
        assert leaving[m] == pytest.approx(-(first(eta) - first(-eta)) / (2 * eps), abs=1e-7)
        assert arriving[m] == pytest.approx((last(eta) - last(-eta)) / (2 * eps), abs=1e-7)


def _galerkin_terminal(N, stages, duration=1.0):
    integrator = GalerkinIntegrator(SO3, J, duration / N, stages=stages)
    controls = np.array([torque(t) for t in np.linspace(0, duration, N + 1)])
    g, nu = np.eye(3), np.zeros(3)
    for k in range(N):
        g, nu, _, _ = integrator.step(
            g, nu, hold_force(lambda g_, x_, c: (c,), integrator.scheme, controls[k], controls[k + 1])
        )
    R, w = continuous_body(controls, duration)
    return angle(R.T @ g), float(np.abs(nu - w).max())


def test_galerkin_integrator_is_of_order_2s_against_the_continuous_body():
    errors = {s: [_galerkin_terminal(N, s) for N in (8, 16, 32)] for s in (1, 2, 3)}
    for s, minimum in ((1, 3.5), (2, 12.0), (3, 40.0)):  # 2^{2s}: 4, 16, 64
        for coarse, fine in zip(errors[s], errors[s][1:]):
            assert coarse[0] / fine[0] > minimum and coarse[1] / fine[1] > minimum, (s, errors[s])
    assert errors[3][1][0] < 1e-7  # N = 16, 6th order: 4e-8 rad measured


def test_free_galerkin_body_conserves_spatial_momentum_and_nearly_energy():
    integrator = GalerkinIntegrator(SO3, J, 0.1, stages=3)
    g, nu = np.eye(3), np.array([0.3, 2.0, -0.4])  # near the unstable middle axis
    momentum = lambda g_, nu_: g_ @ (J @ nu_)  # Ad*_{g⁻¹} 𝕀ν on SO(3)
    energy = lambda nu_: 0.5 * nu_ @ J @ nu_
    start_momentum, start_energy = momentum(g, nu), energy(nu)
    worst_energy = 0.0
    for _ in range(300):
        g, nu, _, _ = integrator.step(g, nu)
        worst_energy = max(worst_energy, abs(energy(nu) - start_energy))
    assert np.abs(momentum(g, nu) - start_momentum).max() < 1e-11  # discrete Noether: exact to rounding
    assert worst_energy < 1e-6 * start_energy  # symplectic: bounded, and small at 6th order


def test_integrator_bad_input():
    with pytest.raises(ValueError, match="h"):
        GalerkinIntegrator(SO3, J, -0.1)
    with pytest.raises(ValueError, match="stages"):
        GalerkinIntegrator(SO3, J, 0.1, stages=0)


def so3_galerkin(N=8, map="cay", **kwargs):
    body = RigidBody(inertia=J, h=1.0 / N, map=map)
    return DmocProblem(
        body, N, (np.eye(3), np.zeros(3)), (GOAL, np.zeros(3)), duration=1.0, force_rule="galerkin", **kwargs
    )


def effort_of_the_hold(controls, duration):
    """½∫|u|² dt of the linear interpolation of node controls, by a dense Simpson rule."""
    t = np.linspace(0, duration, 20 * (len(controls) - 1) + 1)
    u = np.stack([np.interp(t, np.linspace(0, duration, len(controls)), column) for column in controls.T], -1)
    values = 0.5 * np.sum(u**2, axis=1)
    dt = t[1] - t[0]
    return float(dt / 3 * (values[0] + values[-1] + 4 * values[1:-1:2].sum() + 2 * values[2:-1:2].sum()))


@pytest.mark.parametrize("solver, map", [("snopt", "cay"), ("ipopt", "cay"), ("snopt", "exp")])
def test_galerkin_dmoc_solves_resimulates_and_is_sixth_order_on_the_continuous_body(solver, map):
    problem = so3_galerkin(8, map)
    solution = problem.solve(solver)
    assert solution.success, solution.status
    trajectory = solution.trajectory
    assert trajectory.force_rule == "galerkin" and trajectory.controls.shape == (9, 3) and trajectory.stages == 3
    g, nu = trajectory.resimulate(problem.vehicle, np.zeros(3))  # GalerkinIntegrator, not the optimiser
    assert np.abs(g[-1] - GOAL).max() < 1e-7 and np.abs(nu[-1]).max() < 1e-7
    assert np.abs(g - trajectory.g).max() < 1e-7
    assert solution.cost == pytest.approx(effort_of_the_hold(trajectory.controls, 1.0), rel=1e-9)
    R, w = continuous_body(trajectory.controls, 1.0)
    assert angle(GOAL.T @ R) < 1e-5 and np.abs(w).max() < 1e-4  # measured 1.5e-7 rad at N = 8
    # The midpoint rule's held torques at the same N miss by 2.6e-2 rad (second order).
    midpoint = DmocProblem(
        RigidBody(inertia=J, h=1 / 8), 8, (np.eye(3), np.zeros(3)), (GOAL, np.zeros(3)), duration=1.0
    )
    assert midpoint.solve("snopt").cost > solution.cost * (
        1 + 1e-3
    )  # and its optimum is further from the continuous one
    signal = trajectory.controls_piecewise()
    for k in range(8):
        assert np.allclose(
            signal.value(trajectory.time[k] + 0.25 * trajectory.h).ravel(),
            0.75 * trajectory.controls[k] + 0.25 * trajectory.controls[k + 1],
            atol=1e-12,
        )


def test_galerkin_optimum_converges_faster_than_the_midpoint_rule():
    galerkin = {n: so3_galerkin(n).solve("snopt").cost for n in (8, 16)}
    midpoint = {
        n: DmocProblem(RigidBody(inertia=J, h=1 / n), n, (np.eye(3), np.zeros(3)), (GOAL, np.zeros(3)), duration=1.0)
        .solve("snopt")
        .cost
        for n in (8, 16)
    }
    # J_8 − J_16: the midpoint rule's changes at O(h²), the Galerkin rule's far less.
    assert abs(galerkin[8] - galerkin[16]) < 1e-2 * abs(midpoint[8] - midpoint[16])


def test_galerkin_boat_with_damping_and_wind():
    # At N = 12 (h = 0.83 s) SNOPT once ended on a spurious root of the Galerkin equations, turning the
    # boat ~5 rad within a step; re-simulation rejects such a point (docs/optimization.md). N = 24 is well resolved.
    boat = Boat(wind=(0.5, -0.3), h=10.0 / 24)
    goal = np.array([[0.0, -1.0, 6.0], [1.0, 0.0, 8.0], [0.0, 0.0, 1.0]])
    problem = DmocProblem(
        boat,
        24,
        (np.eye(3), np.zeros(3)),
        (goal, np.zeros(3)),
        control_bounds=(-10.0, 10.0),
        force_rule="galerkin",
        stages=2,
    )
    solution = problem.solve("snopt")
    assert solution.success, solution.status
    g, nu = solution.trajectory.resimulate(boat, np.zeros(3))
    assert np.abs(g[-1] - goal).max() < 1e-6 and np.abs(nu[-1]).max() < 1e-6
    record = problem.record(solution, "test")
    assert record["force_rule"] == "galerkin" and record["galerkin_stages"] == 2


def test_one_stage_galerkin_rule_is_second_order_and_solves():
    """s = 1: θ linear in t, one Gauss point, no internal nodes; second order like the midpoint rule."""
    errors = []
    for N in (8, 16):
        problem = so3_galerkin(N, stages=1)
        solution = problem.solve("snopt")
        assert solution.success, solution.status
        assert solution.trajectory.internal.shape == (N, 0, 3)
        R, _ = continuous_body(solution.trajectory.controls, 1.0)
        errors.append(angle(GOAL.T @ R))
    assert 3 < errors[0] / errors[1] < 5


def test_galerkin_refinement_reaches_the_same_optimum():
    final, stages = solve_with_refinement(lambda n: so3_galerkin(n), 16, coarsest=4)
    assert [s.problem.N for s in stages] == [8, 16] and final.success
    direct = so3_galerkin(16).solve("snopt")
    assert final.cost == pytest.approx(direct.cost, rel=1e-7)


def test_galerkin_bad_requests():
    body = RigidBody(inertia=J, h=0.1)
    ends = ((np.eye(3), np.zeros(3)), (GOAL, np.zeros(3)))
    with pytest.raises(ValueError, match="stages applies to force_rule='galerkin'"):
        DmocProblem(body, 8, *ends, stages=3)
    with pytest.raises(ValueError, match="velocity_subspace"):
        DmocProblem(body, 8, *ends, force_rule="galerkin", velocity_subspace=np.eye(3)[:, :2])
    with pytest.raises(ValueError, match="stages"):
        DmocProblem(body, 8, *ends, force_rule="galerkin", stages=0)
    from dgmc_drake.optimization.trajectory import DiscreteTrajectory

    guess = DmocProblem(body, 8, *ends, force_rule="galerkin").initial_guess()
    bare = DiscreteTrajectory(guess.g, guess.xi, guess.controls, guess.h, "galerkin")
    with pytest.raises(ValueError, match="needs its internal nodes"):
        bare.resimulate(body, np.zeros(3))
    with pytest.raises(ValueError, match="replay covers the midpoint rule"):
        problem = DmocProblem(body, 8, *ends, force_rule="galerkin")
        problem.replay(problem.initial_guess())


@pytest.mark.parametrize("free_time", [False, True])
def test_galerkin_constraint_jacobians_match_finite_differences(free_time):
    """The τ = cay constraints take their Jacobians by complex steps: check them against central
    differences of the constraint's own float values, boat (forces through AutoDiffXd) and free time."""
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    boat = Boat(wind=(0.5, -0.3), h=0.5)
    goal = np.array([[0.0, -1.0, 6.0], [1.0, 0.0, 8.0], [0.0, 0.0, 1.0]])
    timing = {"duration": (4.0, 12.0)} if free_time else {}
    problem = DmocProblem(boat, 6, (np.eye(3), np.zeros(3)), (goal, np.zeros(3)), force_rule="galerkin", **timing)
    rng = np.random.default_rng(2)
    for binding in problem.dynamics_bindings[:2]:
        variables = list(binding.variables())
        x = rng.uniform(-1, 1, len(variables))
        if free_time:
            x[[v.get_id() for v in variables].index(problem.h.get_id())] = 1.3  # h, within its bounds
        evaluator = binding.evaluator()
        jacobian = ExtractGradient(evaluator.Eval(InitializeAutoDiff(x)))
        step = 1e-6
        columns = [(evaluator.Eval(x + step * e) - evaluator.Eval(x - step * e)) / (2 * step) for e in np.eye(len(x))]
        assert np.abs(jacobian - np.array(columns).T).max() < 1e-6 * max(1.0, np.abs(jacobian).max())
    solution = problem.solve("snopt")
    assert solution.success, solution.status
    g, nu = solution.trajectory.resimulate(boat, np.zeros(3))
    assert np.abs(g[-1] - goal).max() < 1e-6 and np.abs(nu[-1]).max() < 1e-6


def test_galerkin_controls_are_drawn_as_their_first_order_hold():
    from dgmc_drake.viz.plots import plot_trajectory

    problem = so3_galerkin(8)
    solution = problem.solve("snopt")
    figure = plot_trajectory(problem.record(solution, "test"))
    line = figure.axes[-1].lines[0]  # the controls panel: torque_x through the node values
    assert np.allclose(line.get_xdata(), solution.trajectory.time)
    assert np.allclose(line.get_ydata(), solution.trajectory.controls[:, 0])


@pytest.mark.parametrize("method", ["quadratic", "geodesic"])
def test_galerkin_guess_satisfies_the_dynamics(method):
    """The guess's internal nodes and node torques solve every Galerkin equation for the interpolated
    kinematics (the rigid body's control is its body torque, so the fitted controls are exact)."""
    problem = so3_galerkin(8)
    guess = problem.initial_guess(method)
    assert guess.force_rule == "galerkin" and guess.internal.shape == (8, 2, 3)
    problem.set_initial_guess(guess)
    assert problem.max_constraint_violation(problem.prog.initial_guess()) < 1e-10
    g, _ = guess.resimulate(problem.vehicle, np.zeros(3))  # so its controls re-simulate to its kinematics
    assert np.abs(g - guess.g).max() < 1e-9


def test_galerkin_running_cost_is_the_gauss_rule_over_the_hold():
    """add_running_cost under the Galerkin rule integrates over the stages with the held controls: for
    cost = u_x² (quadratic in t on each segment, which the 3-point Gauss rule integrates exactly) it is
    ∫ u_x(t)² dt of the first-order hold, here by a dense Simpson rule."""
    problem = so3_galerkin(8)
    bindings = problem.add_running_cost(lambda g, xi, c: c[0] * c[0] + 0 * xi[0])
    solution = problem.solve("snopt")
    assert solution.success, solution.status
    x = solution.result.get_x_val()
    running = sum(float(problem.prog.EvalBinding(b, x)[0]) for b in bindings)
    u = solution.trajectory.controls
    simpson = 2 * effort_of_the_hold(np.column_stack([u[:, 0], 0 * u[:, 0], 0 * u[:, 0]]), 1.0)
    assert running == pytest.approx(simpson, rel=1e-9)
