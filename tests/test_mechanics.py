"""The forced discrete Euler–Poincaré integrator: conservation laws, work–energy, Newton's failure mode."""

import numpy as np
import pytest

from dgmc_drake.lie import SO3
from dgmc_drake.mechanics import ConvergenceError, LieGroupIntegrator
from dgmc_drake.vehicles import Boat

INERTIA = np.diag([1.0, 2.0, 3.5])


def free_rigid_body_run(tau, steps, h=0.05):
    integrator = LieGroupIntegrator(SO3, INERTIA, h, tau)
    g, nu = SO3.exp(np.array([0.3, -0.2, 0.9])), np.array([1.0, 0.3, -2.0])
    momentum0, energy0 = integrator.spatial_momentum(g, nu), integrator.energy(nu)
    momentum_error, energy_error, orthogonality = 0.0, [], 0.0
    for _ in range(steps):
        g, nu, _ = integrator.step(g, nu)
        energy_error.append(integrator.energy(nu) / energy0 - 1)
    momentum_error = np.abs(integrator.spatial_momentum(g, nu) - momentum0).max() / np.abs(momentum0).max()
    orthogonality = np.abs(g.T @ g - np.eye(3)).max()
    return momentum_error, np.array(energy_error), orthogonality


def test_free_rigid_body_cayley_over_1e5_steps():
    # Discrete Noether: the spatial angular momentum R𝕀ν is an exact invariant (to rounding and the
    # Newton tolerance 1e-14); energy oscillates at O(h²) without drift; R stays orthogonal.
    momentum_error, energy_error, orthogonality = free_rigid_body_run("cay", 100_000)
    assert momentum_error < 1e-10
    assert orthogonality < 1e-12
    early, late = np.abs(energy_error[:10_000]).max(), np.abs(energy_error[-10_000:]).max()
    assert early < 1e-2 and late < 1.5 * early, (early, late)


def test_free_rigid_body_exponential():
    momentum_error, energy_error, orthogonality = free_rigid_body_run("exp", 10_000)
    assert momentum_error < 1e-11 and orthogonality < 1e-12
    assert np.abs(energy_error).max() < 1e-2


def test_work_energy_balance_is_second_order():
    # E_N − E_0 = Σ_k h⟨F_k, ξ_k⟩ + O(h²) for the midpoint force rule (thrust, damping and wind on
    # the boat); the residual falls by 4 when h halves and is below 1e-4 of the work at h = 0.01.
    residuals = []
    for h in (0.02, 0.01):
        boat = Boat(wind=(0.4, -0.3), h=h)
        state = boat.initial_state(velocity=[0.2, 1.0, 0.1])
        energy0, work = boat.integrator.energy(boat.velocity(state)), 0.0
        tau = boat.integrator.tau
        for k in range(int(round(4.0 / h))):
            u = np.array([1.0 + np.sin(k * h), 0.5])
            g = boat.configuration(state)
            g_next, nu_next, xi = boat.integrator.step(
                g, boat.velocity(state), lambda g_, x_: boat.body_force(g_, x_, u)
            )
            force, _, _ = boat.body_force(g @ tau(h * xi / 2), xi, u)
            work += h * force @ xi
            state = np.concatenate([g_next.ravel(), nu_next])
        change = boat.integrator.energy(boat.velocity(state)) - energy0
        residuals.append(abs(change - work) / abs(work))
    assert residuals[1] < 1e-4
    assert 3.0 < residuals[0] / residuals[1] < 5.0, residuals


@pytest.mark.filterwarnings(
    "ignore:overflow encountered:RuntimeWarning", "ignore:invalid value encountered:RuntimeWarning"
)
def test_newton_failure_raises_and_returns_nothing():
    integrator = LieGroupIntegrator(SO3, INERTIA, 0.05, "cay", max_iterations=1)
    with pytest.raises(ConvergenceError, match="did not solve the momentum equation in 1 iterations"):
        integrator.step(np.eye(3), np.array([1.0, 0.3, -2.0]))
    # A stiff force whose model lies about its Jacobian makes Newton diverge; a NaN force never
    # converges. Neither may come back as a state.
    integrator = LieGroupIntegrator(SO3, INERTIA, 0.05, "cay")
    lying = lambda g, xi: (1e4 * xi**3, np.zeros((3, 3)), np.zeros((3, 3)))  # noqa: E731
    not_a_number = lambda g, xi: (np.full(3, np.nan), np.zeros((3, 3)), np.zeros((3, 3)))  # noqa: E731
    for force in (lying, not_a_number):
        with pytest.raises(ConvergenceError, match="reduce h or check the forces"):
            integrator.step(np.eye(3), np.array([1.0, 0.3, -2.0]), force)


def test_integrator_arguments_are_checked():
    with pytest.raises(ValueError, match="inertia must be symmetric"):
        LieGroupIntegrator(SO3, [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], 0.1)
    with pytest.raises(ValueError, match="inertia must be positive definite, but has eigenvalue -1"):
        LieGroupIntegrator(SO3, np.diag([1.0, -1.0, 1.0]), 0.1)
    with pytest.raises(ValueError, match=r"inertia must be a \(3, 3\) float matrix, got shape \(2, 2\)"):
        LieGroupIntegrator(SO3, np.eye(2), 0.1)
    with pytest.raises(ValueError, match="h must be a positive finite number, got 0"):
        LieGroupIntegrator(SO3, INERTIA, 0)
    with pytest.raises(ValueError, match="tau: map name must be one of"):
        LieGroupIntegrator(SO3, INERTIA, 0.1, "rk4")
    with pytest.raises(ValueError, match="nu must have shape"):
        LieGroupIntegrator(SO3, INERTIA, 0.1).step(np.eye(3), np.zeros(2))
