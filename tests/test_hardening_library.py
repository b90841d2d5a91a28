"""Hardening of the library's entry points: no silently wrong result, a clear error instead.

- the integrators never return (nor iterate on) a non-finite state: `ConvergenceError`, for every
  vehicle's `step`, `step_batch` and the LeafSystem's discrete update; non-finite inputs are a
  `ValueError` naming the argument;
- the checked `vee` of every group refuses a matrix outside the Lie algebra;
- constructors and problem sizes are checked against `dgmc_drake.limits` before any work;
- the programs' shared option types (`dgmc_drake.programs._options`).
"""

import argparse
import time
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgmc_drake.lie import SE2, SE3, SO3, MatrixGroup, Translations, quadratic
from dgmc_drake.limits import MAX_MAGNITUDE, MAX_SEGMENTS
from dgmc_drake.mechanics import ConvergenceError, LieGroupIntegrator
from dgmc_drake.mechanics.galerkin import GalerkinIntegrator
from dgmc_drake.mechanics.lie_group import step_batch
from dgmc_drake.vehicles import Boat, Car, Helicopter, PointMass, RigidBody, Snakeboard

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")


# ---------------------------------------------------------------------- integrators: no NaN state
@pytest.mark.parametrize(
    "make, control",
    [
        (lambda: RigidBody(h=0.1), [1e150, 0.0, 0.0]),
        (lambda: RigidBody(h=0.1, map="exp"), [0.0, 1e200, 0.0]),
        (lambda: Boat(), [1e200, -1e200]),
    ],
)
def test_a_diverging_integrator_step_raises_convergence_error(make, control):
    """Forces so large that the Newton iterates overflow (past `step`'s own magnitude check, through the
    integrator with the vehicle's force model): a `ConvergenceError`, never a NaN state."""
    vehicle = make()
    state = vehicle.initial_state()
    with pytest.raises(ConvergenceError, match="not finite"):
        vehicle.integrator.step(
            vehicle.configuration(state), vehicle.velocity(state), vehicle.force_model(np.array(control))
        )


@pytest.mark.parametrize(
    "make, control",
    [
        (lambda: RigidBody(h=0.1), [1e150, 0.0, 0.0]),
        (lambda: Boat(), [1e200, -1e200]),
        (lambda: Car(), [0.0, 1e300]),
    ],
)
def test_a_step_refuses_controls_beyond_the_magnitude_limit(make, control):
    vehicle = make()
    with pytest.raises(ValueError, match=r"control must have entries of magnitude at most 1e\+06"):
        vehicle.step(vehicle.initial_state(), control)


@pytest.mark.parametrize("make", [RigidBody, Boat, Helicopter, PointMass, Car, Snakeboard])
def test_non_finite_control_and_state_are_refused(make):
    vehicle = make()
    state = vehicle.initial_state()
    m = len(vehicle.control_names)
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="control"):
            vehicle.step(state, [bad] * m)
        broken = state.copy()
        broken[-1] = bad
        with pytest.raises(ValueError, match="state"):
            vehicle.step(broken, np.zeros(m))


def test_every_returned_state_is_finite():
    """Steps that do not diverge return finite states (the check does not refuse good steps)."""
    for vehicle, control in (
        (RigidBody(h=0.1), [1.0, -2.0, 0.5]),
        (Boat(), [1.0, 2.0]),
        (Car(), [1.0, 0.5]),
        (Snakeboard(), [0.3, 0.2]),
        (PointMass(), [1.0, 1.0]),
    ):
        state = vehicle.initial_state()
        for _ in range(5):
            state = vehicle.step(state, control)
        assert np.all(np.isfinite(state))


def test_leaf_system_update_raises_convergence_error():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    builder = DiagramBuilder()
    body = builder.AddSystem(RigidBody(h=10.0))
    source = builder.AddSystem(ConstantVectorSource([1e6, 0.0, 0.0]))  # within the limit, but h = 10 s: Newton fails
    builder.Connect(source.get_output_port(0), body.get_input_port(0))
    simulator = Simulator(builder.Build())
    with pytest.raises(ConvergenceError):
        simulator.AdvanceTo(1.0)


def test_step_batch_refuses_non_finite_and_diverging():
    helicopter = Helicopter()
    g = np.stack([np.eye(4)] * 2)
    nu = np.zeros((2, 6))
    with pytest.raises(ValueError, match="controls"):
        helicopter.step_batch(g, nu, np.array([[np.nan, 0, 0, 0], [9.81, 0, 0, 0]]))
    with pytest.raises(ValueError, match="world_force"):
        helicopter.step_batch(g, nu, np.array([[9.81, 0, 0, 0]] * 2), world_force=np.array([[np.inf, 0, 0]] * 2))
    with pytest.raises(ValueError, match="nu"):
        step_batch(helicopter.integrator, g, np.full((2, 6), np.nan), helicopter.force_model(np.zeros((2, 4))))
    integrator = LieGroupIntegrator(SO3, np.diag([1.0, 2.0, 3.0]), 0.1)
    huge = lambda g_, xi: (np.full(xi.shape, 1e308) * 10, np.zeros(xi.shape + (3,)), np.zeros(xi.shape + (3,)))
    with pytest.raises(ConvergenceError):
        step_batch(integrator, np.stack([np.eye(3)] * 2), np.zeros((2, 3)), huge)


def test_integrator_step_with_infinite_force_raises():
    integrator = LieGroupIntegrator(SE2, np.diag([3.0, 1.0, 5.0]), 0.05)
    infinite = lambda g, xi: (np.array([np.inf, 0.0, 0.0]), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ConvergenceError, match="not finite"):
        integrator.step(np.eye(3), np.zeros(3), infinite)


def test_galerkin_and_nonholonomic_divergence():
    galerkin = GalerkinIntegrator(SO3, np.diag([1.0, 2.0, 3.0]), 0.1, stages=2)
    infinite = lambda i, g, xi: np.array([np.inf, 0.0, 0.0])
    with pytest.raises(ConvergenceError):
        galerkin.step(np.eye(3), np.zeros(3), infinite)
    from dgmc_drake.mechanics import NonholonomicIntegrator

    car = Car()
    integrator = NonholonomicIntegrator(car.model(), car.h)
    g, r, pi, rho = integrator.node_state(np.eye(3), np.zeros(2), np.zeros(2), np.zeros(0))
    with pytest.raises(ConvergenceError):
        integrator.step(g, r, pi, rho, [1e308 * 10, 0.0], kinematic_rate=[0.0])


# ---------------------------------------------------------------------- vee: only algebra matrices
GROUPS = [SO3, SE2, SE3, Translations(2), MatrixGroup(SO3.basis, name="generic SO3")]


@pytest.mark.parametrize("group", GROUPS, ids=lambda g: g.name)
def test_vee_refuses_a_matrix_outside_the_algebra(group):
    X = group.hat(np.arange(1.0, group.dim + 1))
    off = np.zeros_like(X)
    off[-1, 0] = 1.0  # a nonzero bottom row (SE(n), Rᵈ) or a non-skew entry (SO(3))
    with pytest.raises(ValueError, match="X .*not in the Lie algebra"):
        group.vee(X + off)
    with pytest.raises(ValueError, match="not in the Lie algebra"):
        group.vee(np.ones((group.n, group.n)))
    np.testing.assert_allclose(group.vee(X), np.arange(1.0, group.dim + 1))
    group.unchecked.vee(X + off)  # the fast path projects without checking


def test_vee_refuses_a_non_skew_rotation_block():
    with pytest.raises(ValueError, match="not in the Lie algebra of SO3"):
        SO3.vee(np.eye(3))
    M = SE3.hat(np.ones(6))
    M[0, 1] += 0.5
    with pytest.raises(ValueError, match="SE3"):
        SE3.vee(M)
    batch = np.stack([SO3.hat([1.0, 2.0, 3.0]), np.eye(3)])
    with pytest.raises(ValueError, match="shape \\(2, 3, 3\\)"):
        SO3.vee(batch)


@settings(max_examples=40, deadline=None)
@given(x=st.lists(st.floats(-1e6, 1e6), min_size=6, max_size=6), noise=st.floats(-1.0, 1.0))
def test_vee_tolerance_scales_with_the_matrix(x, noise):
    """Round-off of an algebra matrix of any scale passes; a perturbation well above it does not."""
    for group in (SO3, SE2, SE3):
        X = group.hat(np.array(x[: group.dim]))
        scale = max(1.0, np.abs(X).max())
        np.testing.assert_allclose(group.vee(X * (1 + 1e-13)), x[: group.dim], rtol=1e-12, atol=1e-12 * scale)
        jitter = np.zeros_like(X)
        jitter[0, 0] = 1e-12 * scale * noise  # far inside the tolerance 1e-9·scale
        group.vee(X + jitter)
        jitter[0, 0] = 1e-6 * scale * (1 if noise >= 0 else -1)
        with pytest.raises(ValueError):
            group.vee(X + jitter)


# ---------------------------------------------------------------------- limits before work
@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: RigidBody(h=1e300), "h"),
        (lambda: RigidBody(h=float("nan")), "h"),
        (lambda: RigidBody(h=0.0), "h"),
        (lambda: Car(mass=1e9), "mass"),
        (lambda: Snakeboard(half_length=float("inf")), "half_length"),
        (lambda: PointMass(max_speed=-1.0), "max_speed"),
        (lambda: Helicopter(gravity=1e7), "gravity"),
        (lambda: Boat(mass_matrix=np.eye(3) * 1e9), "inertia"),
        (lambda: RigidBody(inertia=np.eye(3) * np.nan), "inertia"),
    ],
)
def test_vehicle_constructors_refuse_bad_parameters(make, field):
    with pytest.raises(ValueError, match=field):
        make()


@pytest.mark.parametrize("N", [MAX_SEGMENTS + 1, 3_000_000, 10**9, 1e9, 1, 0, -5, 2.5, True])
def test_dmoc_problem_refuses_n_beyond_the_limit_before_allocating(N):
    from dgmc_drake.optimization import DiscreteUpdateProblem, DmocProblem

    body = RigidBody()
    rest = (np.eye(3), np.zeros(3))
    tracemalloc.start()
    began = time.perf_counter()
    try:
        with pytest.raises(ValueError, match="^N must be "):
            DmocProblem(body, N, start=rest, goal=rest, duration=1.0)
        with pytest.raises(ValueError, match="^N must be "):
            DiscreteUpdateProblem(Car(), N, Car().initial_state(), np.eye(3))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6 and time.perf_counter() - began < 10


def test_interpolation_and_resampling_refuse_huge_n():
    rest = np.zeros(3)
    with pytest.raises(ValueError, match="N .*10000"):
        quadratic(SO3, np.eye(3), rest, SO3.exp([0.1, 0.2, 0.3]), rest, 10**8, 0.01)
    from dgmc_drake.optimization.refinement import resolutions

    with pytest.raises(ValueError, match="N must be at most 10000"):
        resolutions(10**12)


# ---------------------------------------------------------------------- the programs' option types
def test_option_types():
    from dgmc_drake.programs import _options as o

    for text in ("nan", "inf", "-inf", "1e300", "-1e300", "", "abc", "x" * 10_000, str(2 * MAX_MAGNITUDE)):
        with pytest.raises(argparse.ArgumentTypeError):
            o.finite_float(text)
    assert o.finite_float("-2.5") == -2.5 and o.finite_float(str(MAX_MAGNITUDE)) == MAX_MAGNITUDE
    for text in ("0", "-1", "nan", "1e7"):
        with pytest.raises(argparse.ArgumentTypeError, match="positive|finite|magnitude"):
            o.positive_float(text)
    assert o.nonnegative_float("0") == 0.0
    with pytest.raises(argparse.ArgumentTypeError, match="in \\[1, 3\\]"):
        o.bounded_float(1, 3)("4")
    for text in ("0", "-1", "1e9", "1.5", "", "abc", "9" * 5000):
        with pytest.raises(argparse.ArgumentTypeError):
            o.count(text if text != "0" else "-0")
        with pytest.raises(argparse.ArgumentTypeError):
            o.segments(text)
    with pytest.raises(argparse.ArgumentTypeError, match="10000"):
        o.segments(str(MAX_SEGMENTS + 1))
    assert o.segments("2") == 2 and o.optional_count("0") == 0
    assert o.number_list(o.segments)("8,16") == [8, 16]
    with pytest.raises(argparse.ArgumentTypeError, match="entry 2"):
        o.number_list(o.positive_float)("1,nan")
    message = str(pytest.raises(argparse.ArgumentTypeError, o.finite_float, "y" * 100_000).value)
    assert len(message) < 200  # a huge value is not echoed whole


def test_a_benchmark_with_nothing_measured_exits_1():
    from dgmc_drake.programs._options import require_measured

    timed_out = [{"status": "timeout"}, {"status": "crash"}]
    from dgmc_drake.cli import Failure

    with pytest.raises(Failure, match=r"nothing was measured: all 2 runs ended without a result \(crash, timeout\)"):
        require_measured("so3-monte-carlo", timed_out)
    require_measured("so3-monte-carlo", timed_out + [{"status": "ok"}])  # something measured: reported


def test_so3_monte_carlo_with_every_run_timed_out_exits_1(monkeypatch, capsys):
    """`dgmc bench so3-monte-carlo --timeout 0.05`: no run returns, so no NaN table is reported as a
    measurement; the benchmark ends with exit code 1 and says why."""
    from dgmc_drake import batch, cli

    def timed_out(function, tasks, keys, **_):
        return [
            {
                "key": key,
                "index": i,
                "status": "timeout",
                "result": None,
                "error": {"type": "Timeout", "message": "ran longer than timeout=0.05 s"},
            }
            for i, key in enumerate(keys)
        ]

    monkeypatch.setattr(batch, "run_batch", timed_out)
    assert cli.main(["bench", "so3-monte-carlo", "--quick", "--timeout", "0.05"]) == 1
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "nothing was measured" in error and "--timeout" in error


def test_interpolation_with_a_vanishing_duration_says_so():
    """A time step of 1e-300 s (the guess's velocities would overflow): refused in one line naming h."""
    rest = np.zeros(3)
    with pytest.raises(ValueError, match=r"h must be at least 1e-06 s, got 1e-300"):
        quadratic(SO3, np.eye(3), rest, SO3.exp([0.1, 0.2, 0.3]), rest, 40, 1e-300)


def test_dmoc_start_and_goal_beyond_the_magnitude_limit_are_refused_before_building():
    from dgmc_drake.lie import SE2, SO3
    from dgmc_drake.limits import MAX_MAGNITUDE
    from dgmc_drake.optimization import DmocProblem
    from dgmc_drake.optimization.shooting import DiscreteUpdateProblem
    from dgmc_drake.vehicles import RigidBody, Snakeboard

    rest = (SO3.identity(), np.zeros(3))
    with pytest.raises(ValueError, match=r"goal velocity must have entries of magnitude at most 1e\+06, got 1e\+300"):
        DmocProblem(RigidBody(h=0.1), 8, rest, (SO3.identity(), np.array([1e300, 0.0, 0.0])), duration=1.0)
    with pytest.raises(ValueError, match=r"start velocity must be finite"):
        DmocProblem(RigidBody(h=0.1), 8, (SO3.identity(), np.array([np.nan, 0.0, 0.0])), rest, duration=1.0)
    board = Snakeboard(h=0.1)
    far = SE2.exp(np.array([0.0, 2 * MAX_MAGNITUDE, 0.0]))
    with pytest.raises(ValueError, match=r"goal_configuration must have entries of magnitude at most"):
        DiscreteUpdateProblem(board, 8, board.initial_state(), far)
    with pytest.raises(ValueError, match=r"goal_entries\[13\] must have entries of magnitude at most"):
        DiscreteUpdateProblem(board, 8, board.initial_state(), SE2.identity(), {13: 1e300})
    huge = board.initial_state().copy()
    huge[13] = 1e300
    with pytest.raises(ValueError, match=r"start must have entries of magnitude at most"):
        DiscreteUpdateProblem(board, 8, huge, SE2.identity())


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_ctrl_c_inside_a_solve_is_a_keyboard_interrupt_not_a_solver_failure(solver):
    """Drake reports an exception raised in a Python cost as a RuntimeError of the solver; Ctrl-C is the
    user's, so `run_solver` gives it back as `KeyboardInterrupt` (the CLI's exit 130), and removes its log."""
    import glob
    import tempfile

    from pydrake.solvers import MathematicalProgram

    from dgmc_drake.optimization.solvers import run_solver

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    calls = []

    def cost(values):
        calls.append(1)
        if len(calls) > 1:
            raise KeyboardInterrupt
        return (values[0] - 3) ** 2 + (values[1] + 1) ** 2

    prog.AddCost(cost, x)
    prog.SetInitialGuess(x, [10.0, 10.0])
    before = set(glob.glob(f"{tempfile.gettempdir()}/dgmc-{solver}-*.log"))
    with pytest.raises(KeyboardInterrupt):
        run_solver(prog, solver)
    assert set(glob.glob(f"{tempfile.gettempdir()}/dgmc-{solver}-*.log")) == before
