"""The car and the snakeboard (thesis Sec. 3.4): their continuous equations against the unreduced
Lagrange–d'Alembert equations, their integrators' convergence and structure.

The unreduced references here are written from the Lagrangians and constraint one-forms as the thesis
states them, as 𝕄q̈ = Cᵀλ + F with C q̈ + Ċ q̇ = 0 (KKT), independently of the reduced equations and of
the discrete updates in the vehicle modules; they are integrated by solve_ivp (DOP853, rtol 1e-10).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dgmc_drake.lie import SE2
from dgmc_drake.vehicles import Car, Snakeboard

RNG = np.random.default_rng(4)


# ---------------------------------------------------------------------- unreduced references
def car_unreduced(car, t, y, control):
    """y = (ψ, θ, x, y, ψ̇, θ̇, ẋ, ẏ, σ); the steering σ is kinematic (σ̇ = u^σ)."""
    q, q_dot, sigma = y[:4], y[4:8], y[8]
    torque, steering_rate = control(t)
    rho, l = car.wheel_radius, car.axle_distance
    theta, theta_dot = q[1], q_dot[1]
    M = np.diag([car.wheel_inertia, car.rotational_inertia, car.mass, car.mass])
    C = np.array(
        [[-rho, 0, np.cos(theta), np.sin(theta)], [0, 0, -np.sin(theta), np.cos(theta)], [-rho * sigma / l, 1, 0, 0]]
    )
    C_dot = np.array(
        [
            [0, 0, -np.sin(theta) * theta_dot, np.cos(theta) * theta_dot],
            [0, 0, -np.cos(theta) * theta_dot, -np.sin(theta) * theta_dot],
            [-rho * steering_rate / l, 0, 0, 0],
        ]
    )
    kkt = np.block([[M, -C.T], [C, np.zeros((3, 3))]])
    q_ddot = np.linalg.solve(kkt, np.concatenate([[torque, 0, 0, 0], -C_dot @ q_dot]))[:4]
    return np.concatenate([q_dot, q_ddot, [steering_rate]])


def snakeboard_unreduced(board, t, y, control):
    """y = (q, q̇) with q = (ψ, φ, θ, x, y)."""
    q, q_dot = y[:5], y[5:]
    m, l, I, J = board.mass, board.half_length, board.rotor_inertia, board.steering_inertia
    _, phi, theta, _, _ = q
    M = np.array([[I, 0, I, 0, 0], [0, 2 * J, 0, 0, 0], [I, 0, m * l**2, 0, 0], [0, 0, 0, m, 0], [0, 0, 0, 0, m]])
    C = np.array(
        [
            [0, 0, -l * np.cos(phi), -np.sin(theta + phi), np.cos(theta + phi)],
            [0, 0, l * np.cos(phi), -np.sin(theta - phi), np.cos(theta - phi)],
        ]
    )
    dC_dphi = np.array(
        [
            [0, 0, l * np.sin(phi), -np.cos(theta + phi), -np.sin(theta + phi)],
            [0, 0, -l * np.sin(phi), np.cos(theta - phi), np.sin(theta - phi)],
        ]
    )
    dC_dtheta = np.array(
        [[0, 0, 0, -np.cos(theta + phi), -np.sin(theta + phi)], [0, 0, 0, -np.cos(theta - phi), -np.sin(theta - phi)]]
    )
    C_dot = dC_dphi * q_dot[1] + dC_dtheta * q_dot[2]
    f_psi, f_phi = control(t)
    kkt = np.block([[M, -C.T], [C, np.zeros((2, 2))]])
    q_ddot = np.linalg.solve(kkt, np.concatenate([[f_psi, f_phi, 0, 0, 0], -C_dot @ q_dot]))[:5]
    return np.concatenate([q_dot, q_ddot])


def pose(theta, x, y):
    return np.array([[np.cos(theta), -np.sin(theta), x], [np.sin(theta), np.cos(theta), y], [0, 0, 1.0]])


def integrate(rhs, y0, T):
    return solve_ivp(rhs, (0, T), y0, method="DOP853", rtol=1e-10, atol=1e-12).y[:, -1]


CAR_CONTROL = lambda t: np.array([0.05 * np.sin(1.3 * t), 0.4 * np.cos(0.7 * t)])  # noqa: E731
BOARD_CONTROL = lambda t: np.array([0.05 * np.sin(2 * t), 0.03 * np.cos(1.5 * t)])  # noqa: E731


# ---------------------------------------------------------------------- continuous equations
def test_car_equations_match_the_unreduced_system():
    car = Car()
    for _ in range(5):
        theta, sigma, psi_dot = RNG.normal(size=3)
        control = RNG.normal(size=2)
        rho, l = car.wheel_radius, car.axle_distance
        y = np.array(
            [
                0.3,
                theta,
                1.0,
                -2.0,
                psi_dot,
                rho * sigma * psi_dot / l,
                rho * np.cos(theta) * psi_dot,
                rho * np.sin(theta) * psi_dot,
                sigma,
            ]
        )
        reference = car_unreduced(car, 0.0, y, lambda t: control)
        ours = np.array(car.reduced_dynamics([theta, 1.0, -2.0, 0.3, sigma, psi_dot], control))
        np.testing.assert_allclose(ours[5], reference[4], rtol=1e-12)  # ψ̈
        np.testing.assert_allclose(ours[:3], [reference[1], reference[2], reference[3]], rtol=1e-12)


def test_snakeboard_equations_3_43_to_3_46_match_the_unreduced_system():
    board = Snakeboard()
    m, l, I = board.mass, board.half_length, board.rotor_inertia
    for _ in range(5):
        psi, phi, theta, x, y = RNG.normal(size=5) * 0.5
        psi_dot, phi_dot, mu = RNG.normal(size=3)
        control = RNG.normal(size=2)
        state = board.initial_state(pose(theta, x, y), [psi, phi], [psi_dot, phi_dot], momentum=mu)
        xi = board.velocity(state)
        world = pose(theta, x, y)[:2, :2] @ xi[1:]
        q, q_dot = np.array([psi, phi, theta, x, y]), np.array([psi_dot, phi_dot, xi[0], *world])
        reference = snakeboard_unreduced(board, 0.0, np.concatenate([q, q_dot]), lambda t: control)
        ours = np.array(board.reduced_dynamics([x, y, theta, psi, phi, mu, psi_dot, phi_dot], control))
        np.testing.assert_allclose(ours[[2, 0, 1]], q_dot[2:], rtol=1e-12)  # (3.43)
        np.testing.assert_allclose(ours[6:], reference[5:7], rtol=1e-10)  # (3.45), (3.46)
        # (3.44): μ̇₁ against d/dt⟨∂ℓ/∂ξ, e₁(r)⟩ along the unreduced solution (central difference).
        eps = 1e-6

        def momentum(z):
            q_, v_ = z[:5], z[5:]
            body = pose(q_[2], 0, 0)[:2, :2].T @ v_[3:]
            e1 = 2 * l * np.cos(q_[1]) ** 2 * np.array([np.tan(q_[1]) / l, -1.0, 0.0])
            return np.array([I * v_[0] + m * l**2 * v_[2], m * body[0], m * body[1]]) @ e1

        z = np.concatenate([q, q_dot])
        numeric = (momentum(z + eps * reference) - momentum(z - eps * reference)) / (2 * eps)
        np.testing.assert_allclose(ours[5], numeric, atol=1e-7)
        assert abs(momentum(z) - mu) < 1e-12


# ---------------------------------------------------------------------- integrators
def car_error(h, T=3.0, alpha=0.5):
    car = Car(h=h, alpha=alpha)
    g0 = pose(0.2, 1.0, -1.0)
    state = car.initial_state(g0, [0.0, 0.3], [8.0, CAR_CONTROL(0)[1]])
    for k in range(int(round(T / h))):
        state = car.step(state, CAR_CONTROL((k + alpha) * h))
    rho, l = car.wheel_radius, car.axle_distance
    y0 = np.array(
        [0.0, 0.2, 1.0, -1.0, 8.0, rho * 0.3 * 8.0 / l, rho * np.cos(0.2) * 8.0, rho * np.sin(0.2) * 8.0, 0.3]
    )
    y = integrate(lambda t, y_: car_unreduced(car, t, y_, CAR_CONTROL), y0, T)
    return max(
        np.abs(car.configuration(state) - pose(y[1], y[2], y[3])).max(), abs(car.shape_velocity(state)[0] - y[4])
    )


def snakeboard_error(h, T=3.0):
    board = Snakeboard(h=h)
    state = board.initial_state(pose(0.2, 1.0, -1.0), [0.0, 0.4], [2.0, 0.1], momentum=0.3)
    xi = board.velocity(state)
    q0 = np.array([0.0, 0.4, 0.2, 1.0, -1.0])
    v0 = np.array([2.0, 0.1, xi[0], *(pose(0.2, 0, 0)[:2, :2] @ xi[1:])])
    for k in range(int(round(T / h))):
        state = board.step(state, BOARD_CONTROL((k + 0.5) * h))
    y = integrate(lambda t, y_: snakeboard_unreduced(board, t, y_, BOARD_CONTROL), np.concatenate([q0, v0]), T)
    return max(
        np.abs(board.configuration(state) - pose(y[2], y[3], y[4])).max(),
        np.abs(board.shape_velocity(state) - y[5:7]).max(),
        np.abs(board.shape(state) - y[:2]).max(),
    )


@pytest.mark.parametrize("error", [car_error, snakeboard_error], ids=["car", "snakeboard"])
def test_second_order_convergence_to_the_unreduced_system(error):
    errors = np.array([error(h) for h in (0.02, 0.01, 0.005)])
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all((orders > 1.8) & (orders < 2.2)), (errors, orders)


def test_car_alpha_zero_is_first_order():
    errors = np.array([car_error(h, alpha=0.0) for h in (0.02, 0.01)])
    assert 0.8 < np.log2(errors[0] / errors[1]) < 1.3, errors


def test_car_constraints_hold_exactly_along_the_discrete_path():
    car = Car(h=0.05)
    states = car.simulate(car.initial_state(shape_velocity=[6.0, 0.0]), [CAR_CONTROL(k * 0.05) for k in range(400)])
    rho, l = car.wheel_radius, car.axle_distance
    for a, b in zip(states[:-1], states[1:]):
        step = SE2.log(SE2.inverse(car.configuration(a)) @ car.configuration(b))  # h·(ω, v, v⊥)
        d_psi = car.shape(b)[0] - car.shape(a)[0]
        sigma_mid = (car.shape(a)[1] + car.shape(b)[1]) / 2
        assert abs(step[2]) < 1e-12  # no side slip
        assert abs(step[1] - rho * d_psi) < 1e-12  # rolling
        assert abs(step[0] - rho / l * sigma_mid * d_psi) < 1e-12  # steering


def test_snakeboard_momentum_is_conserved_with_steering_locked():
    board = Snakeboard(h=0.05)
    state = board.initial_state(shape=[0.0, 0.5], shape_velocity=[3.0, 0.0], momentum=0.7)
    states = board.simulate(state, np.tile([0.2, 0.0], (2000, 1)))  # rotor driven, steering free of torque
    momenta = np.array([board.momentum(x) for x in states])
    np.testing.assert_allclose(board.shape_velocity(states[-1])[1], 0.0, atol=0)
    # Exact but for rounding, which grows with the rotor speed the torque builds (measured 5e-12).
    assert np.abs(momenta - 0.7).max() < 1e-10
    # Steering moving: μ₁ changes, as (3.44) says it must.
    moving = board.simulate(state, np.tile([0.0, 0.05], (200, 1)))
    assert abs(board.momentum(moving[-1]) - 0.7) > 1e-3


def test_parameters_are_validated():
    with pytest.raises(ValueError, match="rotor_inertia must be below mass·half_length²"):
        Snakeboard(rotor_inertia=1.0)
    with pytest.raises(ValueError, match="alpha must be a number in \\[0, 1\\], got 2"):
        Car(alpha=2)
    with pytest.raises(ValueError, match="wheel_radius must be a positive finite number"):
        Car(wheel_radius=-1)
    with pytest.raises(ValueError, match="steering angle must stay away from ±π/2"):
        Snakeboard().initial_state(shape=[0.0, np.pi / 2])
    with pytest.raises(ValueError, match="shape_velocity must be two finite numbers"):
        Car().initial_state(shape_velocity=[1.0])


# ---------------------------------------------------------------------- the generic integrator (3.36)/(3.40)
from dgmc_drake.mechanics import ConvergenceError, NonholonomicIntegrator  # noqa: E402


def generic_snakeboard_run(h, T=3.0):
    board = Snakeboard(h=h)
    model = board.model()
    integrator = NonholonomicIntegrator(model, h, "exp", 0.5)
    r0, u0 = np.array([0.0, 0.4]), np.array([2.0, 0.1])
    state = board.initial_state(pose(0.2, 1.0, -1.0), r0, u0, momentum=0.3)
    w0 = np.linalg.lstsq(model.symmetry_basis(r0), board.velocity(state) + model.connection(r0) @ u0, rcond=None)[0]
    node = integrator.node_state(pose(0.2, 1.0, -1.0), r0, u0, w0)
    history = [node]
    segments = []
    for k in range(int(round(T / h))):
        node, segment = integrator.step(*node, BOARD_CONTROL((k + 0.5) * h))
        history.append(node)
        segments.append(segment)
    return board, integrator, history, segments


def test_generic_integrator_converges_for_the_snakeboard_and_the_car():
    errors = []
    for h in (0.04, 0.02, 0.01):
        board, _, history, _ = generic_snakeboard_run(h)
        g, r = history[-1][0], history[-1][1]
        state = board.initial_state(pose(0.2, 1.0, -1.0), [0.0, 0.4], [2.0, 0.1], momentum=0.3)
        xi = board.velocity(state)
        y0 = np.concatenate([[0.0, 0.4, 0.2, 1.0, -1.0], [2.0, 0.1, xi[0], *(pose(0.2, 0, 0)[:2, :2] @ xi[1:])]])
        y = integrate(lambda t, y_: snakeboard_unreduced(board, t, y_, BOARD_CONTROL), y0, 3.0)
        errors.append(max(np.abs(g - pose(y[2], y[3], y[4])).max(), np.abs(r - y[:2]).max()))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), (errors, orders)
    # The car: the steering is kinematic; the generic step and the explicit one differ at O(h²).
    differences = []
    for h in (0.04, 0.02):
        car = Car(h=h)
        integrator = NonholonomicIntegrator(car.model(), h, "exp", 0.5)
        node = integrator.node_state(pose(0.2, 1.0, -1.0), [0.0, 0.3], [8.0, 0.0], np.zeros(0))
        state = car.initial_state(pose(0.2, 1.0, -1.0), [0.0, 0.3], [8.0, 0.0])
        for k in range(int(round(2.0 / h))):
            torque, rate = CAR_CONTROL((k + 0.5) * h)
            node, _ = integrator.step(*node, [torque, 0.0], [rate])
            state = car.step(state, [torque, rate])
        differences.append(np.abs(node[0] - car.configuration(state)).max())
    assert 3.0 < differences[0] / differences[1] < 5.0, differences


def test_discrete_momentum_map_changes_as_proposition_6_says():
    # J_b(k) − J_b(k−1) = ⟨J(k−1), e_b(r_k, g_k) − e_b(r_{k−1}, g_{k−1})⟩ with the spatial map
    # J(k) = Ad*_{g_k⁻¹} J^loc_k, J^loc_k = (dexp⁻¹_{hξ_k})ᵀ μ_k, and e_b(r, g) = Ad_g e_b(r).
    board, integrator, history, segments = generic_snakeboard_run(0.02, T=1.0)
    model, h = board.model(), 0.02
    local, spatial = [], []
    for (g, r, _, _), (u, _w, xi) in zip(history[:-1], segments):
        mu = model.mass_matrix(r + 0.5 * h * u)[2:] @ np.concatenate([u, xi])
        J_loc = SE2.dexp_inv(h * xi).T @ mu
        local.append(J_loc @ model.symmetry_basis(r)[:, 0])
        spatial.append((SE2.Ad(SE2.inverse(g)).T @ J_loc, SE2.Ad(g) @ model.symmetry_basis(r)[:, 0]))
        assert abs(integrator.momentum_map(r, xi, mu)[0] - local[-1]) < 1e-14
    for k in range(1, len(local)):
        predicted = spatial[k - 1][0] @ (spatial[k][1] - spatial[k - 1][1])
        assert abs((local[k] - local[k - 1]) - predicted) < 1e-10 * max(1.0, abs(local[k]))
    assert np.ptp(local) > 1e-3  # it does change: not a conservation law while the steering moves


def test_generic_integrator_refuses_to_return_an_unconverged_step():
    board = Snakeboard(h=0.05)
    integrator = NonholonomicIntegrator(board.model(), 0.05, "exp", 0.5, max_iterations=1)
    node = integrator.node_state(SE2.identity(), [0.0, 0.4], [2.0, 0.1], [0.3])
    with pytest.raises(ConvergenceError, match="did not solve"):
        integrator.step(*node, [0.1, 0.1])
    with pytest.raises(ValueError, match="alpha must be a number in"):
        NonholonomicIntegrator(board.model(), 0.05, "exp", 1.5)


def test_the_former_name_of_reduced_dynamics_still_works_and_warns():
    car, y, control = Car(), (0.3, 1.0, -2.0, 0.4, 0.2, 1.5), (0.5, -0.3)
    with pytest.warns(DeprecationWarning, match="reduced_dynamics"):
        former = car.continuous_dynamics(y, control)
    assert former == car.reduced_dynamics(y, control)
