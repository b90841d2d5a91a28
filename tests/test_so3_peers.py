"""The peers of the SO(3) reorientation benchmark (`dgmc_drake.programs._so3_peers`): the CasADi
implementation of our discrete problem must reproduce our DMOC cost, DirectCollocation must solve,
and the re-simulation metric must give known answers. Fast: one N = 16 solve of each method, plus a
CasADi solve at N = 32 for the convergence order."""

import casadi as ca
import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial

from dgmc_drake.lie import SO3
from dgmc_drake.programs import _so3_peers as peers

J = np.diag([1.0, 2.0, 3.0])
T = 1.0
N = 16


def random_goal(seed):
    """A goal rotation exp(v) with a random axis and an angle in [0.5, 2.5] rad."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    return SO3.exp(axis / np.linalg.norm(axis) * rng.uniform(0.5, 2.5))


GOAL = random_goal(2024)


@pytest.fixture(scope="module")
def ours():
    problem = peers.dmoc_problem(J, GOAL, N, T)
    return problem.solve("ipopt", initial_guess=problem.initial_guess("quadratic"))


@pytest.fixture(scope="module")
def casadi_solution():
    return peers.casadi_dmoc(J, GOAL, N, T)


@pytest.fixture(scope="module")
def dircol():
    return peers.direct_collocation_quaternion(J, GOAL, N, T)


# ---------------------------------------------------------------------- the CasADi peer
def test_dcay_inv_and_cay_formulas_match_dgmc():
    rng = np.random.default_rng(0)
    for x in rng.normal(scale=2.0, size=(20, 3)):
        expected = SO3.dcay_inv(x)
        np.testing.assert_allclose(peers.dcay_inv(x), expected, rtol=0, atol=1e-13)
        np.testing.assert_allclose(np.array(peers.casadi_dcay_inv(ca.DM(x))), expected, rtol=0, atol=1e-13)
        np.testing.assert_allclose(np.array(peers.casadi_cay(ca.DM(x))), SO3.cay(x), rtol=0, atol=1e-13)
        np.testing.assert_allclose(peers.cay(x), SO3.cay(x), rtol=0, atol=1e-13)


def test_casadi_peer_solves_our_problem_to_our_cost(ours, casadi_solution):
    assert ours.success, ours.status
    assert casadi_solution.success, casadi_solution.status
    print(
        f"\nN = {N}: CasADi cost {casadi_solution.cost:.12g} ({casadi_solution.iterations} it, "
        f"{1e3 * casadi_solution.solve_time_s:.1f} ms), ours {ours.cost:.12g} ({ours.iterations} it, "
        f"{1e3 * ours.solve_time_s:.1f} ms)"
    )
    assert casadi_solution.cost == pytest.approx(ours.cost, rel=1e-6)
    # Same problem, same local optimum: the trajectories agree too.
    trajectory = ours.trajectory
    scale = np.abs(trajectory.controls).max()
    np.testing.assert_allclose(casadi_solution.details["u"], trajectory.controls, rtol=0, atol=1e-4 * scale)
    np.testing.assert_allclose(casadi_solution.details["R"], trajectory.g, rtol=0, atol=1e-6)
    # Each solution satisfies the other's constraints (numpy re-evaluation of the discrete problem).
    assert max(peers.dmoc_residuals(J, GOAL, T, trajectory.xi, trajectory.controls, trajectory.g)) < 1e-6
    assert casadi_solution.max_constraint_violation < 1e-8


def test_casadi_solver_is_built_once_per_N(casadi_solution):
    other = random_goal(7)
    again = peers.casadi_dmoc(J, other, N, T, guess=peers.dmoc_guess(J, other, N, T))
    assert again.success and not again.details["built"]
    assert again.build_time_s == casadi_solution.build_time_s
    # J and T are parameters too: a different (non-diagonal) body and duration reuse the same solver,
    # and still solve our problem.
    inertia = np.array([[2.0, 0.3, -0.1], [0.3, 1.0, 0.2], [-0.1, 0.2, 1.5]])
    different = peers.casadi_dmoc(inertia, other, N, 2.0)
    assert different.success and not different.details["built"]
    reference = peers.dmoc_problem(inertia, other, N, 2.0).solve("snopt")
    assert reference.success, reference.status
    assert different.cost == pytest.approx(reference.cost, rel=1e-6)


# ---------------------------------------------------------------------- DirectCollocation and accuracy
def test_direct_collocation_solves_and_resimulates_accurately(dircol, casadi_solution):
    assert dircol.success, dircol.status
    assert dircol.details["moved"]
    assert dircol.max_constraint_violation <= 1e-6
    assert dircol.details["quaternion_norm_error"] < 1e-4
    # Both costs approximate the same continuous optimum (½∫|u|²), each to O(h²).
    assert dircol.cost == pytest.approx(casadi_solution.cost, rel=0.05)

    angle_dircol, rate_dircol = peers.terminal_orientation_error(J, GOAL, dircol.details["control"], T)
    dmoc_control = peers.zero_order_hold(casadi_solution.details["u"], T)
    angle_dmoc, rate_dmoc = peers.terminal_orientation_error(J, GOAL, dmoc_control, T)
    print(
        f"\nN = {N} re-simulated terminal error: DirCol {angle_dircol:.3g} rad, |ω| {rate_dircol:.3g}; "
        f"DMOC (zero-order hold) {angle_dmoc:.3g} rad, |ω| {rate_dmoc:.3g}"
    )
    assert np.isfinite(angle_dircol) and angle_dircol < 1e-4 and rate_dircol < 1e-4
    # Our midpoint rule is second order (Hermite–Simpson is fourth): a few 1e-2 rad at N = 16.
    assert 1e-3 < angle_dmoc < 0.1
    assert angle_dircol < angle_dmoc


def test_dmoc_terminal_error_is_second_order(casadi_solution):
    coarse, _ = peers.terminal_orientation_error(J, GOAL, peers.zero_order_hold(casadi_solution.details["u"], T), T)
    fine_solution = peers.casadi_dmoc(J, GOAL, 2 * N, T)
    assert fine_solution.success
    fine, _ = peers.terminal_orientation_error(J, GOAL, peers.zero_order_hold(fine_solution.details["u"], T), T)
    assert 3.0 < coarse / fine < 5.0


# ---------------------------------------------------------------------- the metric on known answers
def test_zero_torque_stays_at_identity():
    goal = SO3.exp(np.array([0.6, -0.9, 0.7]))
    angle, rate = peers.terminal_orientation_error(J, goal, peers.zero_order_hold(np.zeros((5, 3)), T), T)
    assert angle == pytest.approx(np.linalg.norm([0.6, -0.9, 0.7]), abs=1e-12)
    assert rate == 0.0


def test_constant_torque_about_a_principal_axis():
    # 𝕀₃ω̇ = τ about z: ω(T) = τT/𝕀₃, θ(T) = τT²/(2𝕀₃) — exactly, the gyroscopic term vanishes.
    torque, duration = 0.8, 1.5
    theta = torque * duration**2 / (2 * J[2, 2])
    control = peers.zero_order_hold(np.tile([0.0, 0.0, torque], (4, 1)), duration)
    angle, rate = peers.terminal_orientation_error(J, SO3.exp(np.array([0.0, 0.0, theta])), control, duration)
    assert angle < 1e-10
    assert rate == pytest.approx(torque * duration / J[2, 2], rel=1e-11)
    angle, _ = peers.terminal_orientation_error(J, np.eye(3), control, duration)
    assert angle == pytest.approx(theta, rel=1e-11)


def test_bang_bang_torque_is_resolved_at_the_switch():
    # +c on [0, T/2), −c after, about x: back at rest, turned by cT²/(4𝕀₁). A zero-order hold with a
    # jump mid-interval; the piece-by-piece integration never steps across it.
    c = 2.0
    control = peers.zero_order_hold(np.array([[c, 0, 0], [-c, 0, 0]]), T)
    angle, rate = peers.terminal_orientation_error(J, SO3.exp(np.array([c * T**2 / (4 * J[0, 0]), 0, 0])), control, T)
    assert angle < 1e-10 and rate < 1e-10


def test_ramp_torque_first_order_hold():
    # u = a t about y, linear, so a first-order hold is exact: ω = at²/(2𝕀₂), θ = at³/(6𝕀₂).
    a = 3.0
    times = np.linspace(0.0, T, 4)
    control = peers.first_order_hold(times, np.outer(a * times, [0.0, 1.0, 0.0]))
    angle, rate = peers.terminal_orientation_error(J, SO3.exp(np.array([0, a * T**3 / (6 * J[1, 1]), 0])), control, T)
    assert angle < 1e-10
    assert rate == pytest.approx(a * T**2 / (2 * J[1, 1]), rel=1e-11)


def test_drake_trajectories_convert_to_the_same_holds():
    times = np.array([0.0, 0.25, 0.6, 1.0])
    values = np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0], [0.2, 0.2, -2.0], [4.0, 0.0, 1.0]])
    first = peers.from_drake_trajectory(PiecewisePolynomial.FirstOrderHold(times, values.T))
    zero = peers.from_drake_trajectory(PiecewisePolynomial.ZeroOrderHold(times, values.T))
    assert first.order == 1 and zero.order == 0
    for t in (0.0, 0.1, 0.25, 0.3, 0.599, 0.8, 1.0):
        k = min(np.searchsorted(times, t, side="right") - 1, 2)
        s = (t - times[k]) / (times[k + 1] - times[k])
        np.testing.assert_allclose(first(t), (1 - s) * values[k] + s * values[k + 1], atol=1e-14)
        np.testing.assert_allclose(zero(t), values[k], atol=0)
    np.testing.assert_allclose(zero.piece(1)(0.6), values[1])  # a piece holds its value up to its right end


def test_crocoddyl_peer_solves_the_reorientation_natively_at_fourth_order():
    """Crocoddyl's FDDP on RK4 (the benchmark's native peer): it reaches the goal within its soft terminal
    cost's tolerance, its effort approaches our DMOC optimum's as both discretisations converge (the
    relative gap shrinks with N), and its torques, re-simulated on the continuous body, miss the goal by
    less than the midpoint rule's. Measured: both errors fall 4x per doubling of N (second order; so
    Crocoddyl's RK4 on the rotation group is second order too), Crocoddyl's about 10x smaller."""
    pytest.importorskip("crocoddyl")
    gaps, errors = [], []
    for n in (16, 32):
        croc = peers.crocoddyl_fddp(J, GOAL, n, T)
        assert croc.success, croc.status
        problem = peers.dmoc_problem(J, GOAL, n, T)
        dmoc = problem.solve("snopt")
        gaps.append(abs(croc.cost - dmoc.cost) / dmoc.cost)
        croc_error = peers.terminal_orientation_error(J, GOAL, peers.zero_order_hold(croc.details["u"]), T)[0]
        dmoc_error = peers.terminal_orientation_error(J, GOAL, peers.zero_order_hold(dmoc.trajectory.controls), T)[0]
        assert croc_error < dmoc_error
        errors.append(croc_error)
    assert gaps[1] < gaps[0] < 0.05
    assert errors[0] / errors[1] > 3  # second order: 4.0x measured from 16 to 32
