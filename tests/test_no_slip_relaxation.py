"""The car's no-slip relaxation homotopy (thesis Sec. 5.3.2; `car-tunnel --relax-no-slip`): the relaxed car
steps as the car at zero side velocity and slides sideways otherwise, and the chain's λ = 0 solution is the
car's, re-simulated by the car's own update independently of the program's variables."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from dgmc_drake.cli import main
from dgmc_drake.geometry import SceneWorld, load_scene
from dgmc_drake.homotopy import solve_by_continuation
from dgmc_drake.programs import _dmoc, car_tunnel
from dgmc_drake.vehicles import Car


def test_slipping_car_is_the_car_at_zero_side_velocity():
    """v⊥ = 0: the car's step exactly; v⊥ ≠ 0: the car's pose moved by h v⊥ along its body y axis, the rest
    of the state the car's; the AutoDiffXd twin's value and its derivative in v⊥ agree."""
    car = Car(h=0.3)
    slipping = car_tunnel.SlippingCar(car)
    state = car.step(car.initial_state(shape=[0.0, 0.4], shape_velocity=[2.0, 0.0]), [0.5, 0.3])
    assert np.array_equal(slipping.step(state, [0.2, -0.5, 0.0]), car.step(state, [0.2, -0.5]))
    moved, plain = slipping.step(state, [0.2, -0.5, 0.7]), car.step(state, [0.2, -0.5])
    g, g_car = car.configuration(moved), car.configuration(plain)
    assert np.allclose(np.linalg.inv(g_car) @ g, [[1, 0, 0], [0, 1, 0.3 * 0.7], [0, 0, 1]], atol=1e-15)
    assert np.array_equal(moved[9:], plain[9:])
    twin = slipping.ToAutoDiffXd()
    z = InitializeAutoDiff(np.concatenate([state, [0.2, -0.5, 0.7]])).ravel()
    stepped = twin.step(z[:-3], z[-3:])
    assert np.allclose(ExtractValue(stepped).ravel(), moved, atol=1e-14)
    c, s = moved[0], moved[3]
    assert np.allclose(ExtractGradient(stepped)[[2, 5], -1], [-0.3 * s, 0.3 * c], atol=1e-14)
    assert slipping.simulate(state, np.zeros((2, 3))).shape == (3, car.state_size)


def test_relaxation_prices_and_pins_the_side_velocity():
    world = SceneWorld(load_scene("tunnel"))
    _, _, problem, _, guess = car_tunnel.pose_problem(world.scene, world, 20, 12.0, 0.1, relax_no_slip=True)
    relaxation = car_tunnel.NoSlipRelaxation(problem)
    side = np.full(20, 0.5)
    assert guess.shape == (20, 3) and not np.any(guess[:, 2])
    for lam, weight in ((1.0, 0.0), (0.25, 3.0)):
        relaxation(lam)
        cost = relaxation.cost.evaluator().Eval(side)[0]
        assert cost == pytest.approx(weight * 20 * problem.h / 2 * 0.25)
        assert np.all(relaxation.bound.evaluator().upper_bound() == car_tunnel.SIDE_SPEED)
        assert np.all(relaxation.bound.evaluator().lower_bound() == -car_tunnel.SIDE_SPEED)
    relaxation(0.0)
    assert np.all(relaxation.bound.evaluator().upper_bound() == 0)
    assert np.all(relaxation.bound.evaluator().lower_bound() == 0) and relaxation.cost.evaluator().Eval(side)[0] == 0
    with pytest.raises(ValueError, match="must lie in"):
        relaxation(1.5)
    with pytest.raises(ValueError, match="SlippingCar"):
        car_tunnel.NoSlipRelaxation(car_tunnel.pose_problem(world.scene, world, 20, 12.0, 0.1)[2])


@pytest.mark.filterwarnings("ignore::dgmc_drake.optimization.GuessPenetrationWarning")
def test_relaxed_chain_ends_on_the_car():
    """The chain on the tunnel from the straight guess ends at λ = 0 with v⊥ = 0, and the car's own update,
    stepped from the start with the solution's two car controls, reaches the goal within `GOAL_TOLERANCE`, at
    rest, through the program's states and clear of the obstacles by d_s. N = 24: at N = 20, when the disks
    were 24-gons and the car's box 0.15 m tall, the guess's knot 10 sat deeper in a disk than the car was
    tall, where the distance's gradient is vertical, and the first stage (as the direct solve) failed."""
    N, d_s = 24, 0.1
    scene = load_scene("tunnel")
    world = SceneWorld(scene)
    car, start, problem, _, guess = car_tunnel.pose_problem(scene, world, N, 12.0, d_s, relax_no_slip=True)
    chain = solve_by_continuation(problem, car_tunnel.NoSlipRelaxation(problem), "snopt", initial_guess=guess)
    assert chain.stages[0].lam == 1.0 and chain.stages[-1].lam == 0.0 and chain.solution.success
    controls = chain.solution.trajectory.controls
    assert np.all(controls[:, 2] == 0.0)
    states = car.simulate(start, controls[:, :2])
    assert np.abs(car.configuration(states[-1]) - scene.goal.configuration).max() <= _dmoc.GOAL_TOLERANCE
    assert abs(states[-1][car.state_index("wheel_rate")]) <= _dmoc.GOAL_TOLERANCE
    assert np.abs(states - chain.solution.states).max() < 1e-5
    assert world.min_clearance(states[:, :9].reshape(-1, 3, 3), car.h * np.arange(N + 1)) >= d_s - 1e-6
    # the relaxed stages did slide: the chain started off the car
    assert np.abs(chain.stages[0].solution.trajectory.controls[:, 2]).max() > 1e-3


def test_relax_no_slip_excludes_homotopy(capsys):
    assert main(["run", "car-tunnel", "--homotopy", "--relax-no-slip"]) == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--relax-no-slip" in error and "--homotopy" in error
