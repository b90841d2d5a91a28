"""The car through the tunnel (thesis Fig. 5.1): disk and polygon obstacles, DMOC on the nonholonomic
integrator.

    dgmc run car-tunnel [--N 40] [--duration 12] [--safety-distance 0.1] [--between-knots 4]
                        [--solver snopt|ipopt] [--scene tunnel] [--homotopy | --relax-no-slip]
                        [--out FILE] [--html FILE] [--meshcat]

The car with simple dynamics of Sec. 3.4.1 (`Car`: rear-wheel torque and steering rate) drives from
rest at the tunnel's entrance to rest at its exit with minimum effort Σ (h/2)|u_k|², its discrete
update (the nonholonomic integrator, 3.39) as the constraint between consecutive states
(`DiscreteUpdateProblem`), and its body box at least d_s from the walls, the disks and the polygons along
its whole path: the exponential arcs g_k exp(s hξ_k), s ∈ [0, 1], of its update (`add_clearance_constraints`
with ``between_knots`` = ``--between-knots`` samples per segment; 0: at the knots only), by SceneGraph
signed distances (`dgmc_drake.geometry`). The straight initial guess (full torque,
then full braking) runs through three obstacles; the solver weaves the path round them.

``--homotopy`` (thesis Fig. 5.1): the disks and polygons start as points (1 % of their size) and grow
back as λ goes from 1 to 0 (`dgmc_drake.homotopy.shrunk`), each stage warm-started from the last, with
an adaptive step in λ (`solve_by_continuation` with `HOMOTOPY`); the walls stay. The result adds the
stages.

``--relax-no-slip`` (the nonholonomic relaxation, thesis Sec. 5.3.2): the car may also slide sideways.
`SlippingCar` steps the car's own update and then moves the pose sideways by h v⊥_k, v⊥_k a third control
held over the step (|v⊥| ≤ `SIDE_SPEED`); `NoSlipRelaxation` prices it by w(λ) Σ (h/2) (v⊥_k)², w = (1 − λ)/λ,
and pins v⊥ = 0 at λ = 0, which is the car (the penalty form of `unicycle-homotopy`, whose docstring says
why not the printed one). λ changes only that cost's coefficients and the bounds, so one program serves the
whole chain from λ = 1 (sliding free) to 0. The result's controls are the car's two (v⊥ is 0 at the end;
the stages keep all three), and it adds the stages and ``no_slip_relaxation`` (the bound and the largest
|v⊥| at the end).

Bounds: |f^ψ| ≤ 1 N·m, |u^σ| ≤ 2 /s, |σ| = |tan(steering)| ≤ 1. The solution is re-checked by stepping
the car's LeafSystem update from the start with the returned controls, and by SceneGraph clearance at
every re-simulated knot and at 20 samples along every arc (min_clearance, min_clearance_path).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgmc_drake.geometry import SceneWorld, add_clearance_constraints, segment_twists
from dgmc_drake.geometry.constraints import BETWEEN_KNOTS
from dgmc_drake.homotopy import relaxation_weight, shrunk
from dgmc_drake.lie import SE2
from dgmc_drake.optimization import DiscreteUpdateProblem
from dgmc_drake.optimization.solvers import print_progress
from dgmc_drake.programs import _dmoc, _scenes
from dgmc_drake.programs._options import positive_float
from dgmc_drake.vehicles import Car

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

SUMMARY = "the car through the tunnel of disks and polygons, on its nonholonomic integrator (Fig. 5.1)"
COMMON_OPTIONS = ("solver", "N", "out", "html", "meshcat")
REST = {"wheel_rate": 0.0}  # at rest: ψ̇ = 0 (ξ = 0 with it)
STEERING = 1.0  # |σ| = |tan(steering angle)| ≤ this
CONTROL_BOUNDS = (np.array([-1.0, -2.0]), np.array([1.0, 2.0]))
HOMOTOPY = {"nested": True, "step": 1.0, "feasible_stages": True}
"""The chain's `solve_by_continuation` options. Growing convex obstacles about their centroids nest the
feasible sets, so a solution still clear of the grown obstacles is kept without a solve. The first step
goes straight from λ = 1 to 0 and is halved on failure: every stage costs about a fresh solve, since the
solver rebuilds its curvature estimate from a warm primal start. A stage before λ = 0 that ends feasible
but uncertified (SNOPT info 3) still starts the next one: at λ = 1 the points the obstacles shrank to can
sit on the straight guess's path (measured: docs/homotopy.md)."""
SIDE_SPEED = 1.0
"""|v⊥| ≤ this, m/s, while --relax-no-slip relaxes the no-slip constraint (λ > 0)."""


def add_arguments(parser):
    _scenes.add_scene_arguments(parser, "tunnel", safety_distance=0.1, between_knots=BETWEEN_KNOTS)
    parser.add_argument("--duration", type=positive_float, default=12.0, help="final time T, s (default 12)")
    methods = parser.add_mutually_exclusive_group()
    methods.add_argument(
        "--homotopy",
        action="store_true",
        help="grow the disks and polygons from points (thesis Fig. 5.1) instead of solving at once",
    )
    methods.add_argument(
        "--relax-no-slip",
        action="store_true",
        help="let the car slide sideways at a price (1 - λ)/λ and restore its no-slip constraint as λ goes to 0 "
        "(thesis Sec. 5.3.2) instead of solving at once",
    )


class Solved:
    """A DiscreteUpdateProblem solution as the scene helpers see it: configurations, knot times and the arcs'
    body velocities ξ_k = exp⁻¹(g_k⁻¹ g_{k+1})/h."""

    def __init__(self, states, h):
        self.g = states[:, :9].reshape(-1, 3, 3)
        self.time = h * np.arange(len(states))
        self.h = h
        self.xi = segment_twists(SE2, "exp", self.g) / h


def growing_names(scene):
    """The obstacles --homotopy grows from points: the disks and polygons (the walls stay)."""
    return [o.name for o in scene.colliding if o.shape.type in ("polygon", "sphere", "cylinder", "capsule")]


def growing_obstacles(scene, constraints):
    """``deform(λ)`` of --homotopy: points the clearance constraints at the scene with its `growing_names`
    obstacles shrunk to max(1 − λ, 1 %) of their size about their centroids."""
    names = growing_names(scene)
    return lambda lam: constraints.set_world(SceneWorld(shrunk(scene, lam, names)))


def straight_guess(car, N, start, goal):
    """Torques that drive straight from rest to rest over the start–goal distance: bang–bang."""
    distance = float(np.linalg.norm(goal[:2, 2] - start[:2, 2]))
    T = car.h * N
    inertia = car.wheel_inertia + car.wheel_radius**2 * car.mass
    torque = min(4 * distance / (car.wheel_radius * T**2) * inertia, CONTROL_BOUNDS[1][0])
    u = np.zeros((N, 2))
    u[: N // 2, 0], u[N // 2 :, 0] = torque, -torque
    return u


class SlippingCar:
    """The car with its no-slip constraint relaxed (thesis Sec. 5.3.2), as `DiscreteUpdateProblem` steps it.

    Controls (f^ψ, u^σ, v⊥): the car's two and a sideways velocity v⊥ (m/s) held over the step. One step is
    the car's own `step` under (f^ψ, u^σ), then the pose slid sideways, g_{k+1} = g'_{k+1} exp(h (0, 0, v⊥_k))
    with g'_{k+1} the car's: to first order in h the body velocity gains the sideways component v⊥, and at
    v⊥ = 0 the step is the car's exactly. The state is the car's (its ξ the constrained ((ρ/l)σψ̇, ρψ̇, 0));
    everything but `control_names`, `step`, `simulate` and `ToAutoDiffXd` is the car's."""

    def __init__(self, car: Car) -> None:
        self.car = car
        self.control_names = (*car.control_names, "side_velocity")

    def __getattr__(self, name: str) -> object:
        if name == "car":  # not set yet (copy, pickle): no recursion through self.car
            raise AttributeError(name)
        return getattr(self.car, name)

    def step(self, state: ArrayLike, control: ArrayLike) -> np.ndarray:
        """The car's step under the first two controls, then the sideways slide by h v⊥ (class docstring)."""
        control = np.asarray(control)
        following = np.array(self.car.step(state, control[:2]))
        slide = self.car.h * control[2]
        c, s = following[0], following[3]  # g row-major: the rotation's first column (cos θ, sin θ)
        following[2] = following[2] - s * slide
        following[5] = following[5] + c * slide
        return following

    simulate = Car.simulate  # every vehicle's repeated `step`, here this class's

    def ToAutoDiffXd(self) -> SlippingCar:
        """The relaxed car over the car's AutoDiffXd twin (the problem's Jacobians)."""
        return SlippingCar(self.car.ToAutoDiffXd())


class NoSlipRelaxation:
    """``deform(λ)`` of the no-slip relaxation homotopy (thesis Sec. 5.3.2) on a `SlippingCar` problem: the
    cost w(λ) Σ (h/2) (v⊥_k)², w = (1 − λ)/λ, and |v⊥_k| ≤ `SIDE_SPEED` for λ > 0; v⊥ = 0 at λ = 0 (the car).
    Made at λ = 0. Changes the program in place: one cost's coefficients and one bound."""

    def __init__(self, problem: DiscreteUpdateProblem, limit: float = SIDE_SPEED) -> None:
        if not isinstance(problem.vehicle, SlippingCar):
            raise ValueError("NoSlipRelaxation takes a problem over a SlippingCar (pose_problem(relax_no_slip=True))")
        N = problem.N
        self.side = problem.controls[:, 2]
        self.h, self.limit = problem.h, float(limit)
        self.bound = problem.prog.AddBoundingBoxConstraint(np.zeros(N), np.zeros(N), self.side)
        self.cost = problem.prog.AddQuadraticCost(np.zeros((N, N)), np.zeros(N), self.side, is_convex=True)
        self.cost.evaluator().set_description("no-slip relaxation penalty")
        self(0.0)

    def __call__(self, lam: float) -> None:
        """The stage at λ ∈ [0, 1]: penalty weight (1 − λ)/λ on v⊥ (λ > 0), or v⊥ pinned to 0 (λ = 0)."""
        weight = relaxation_weight(lam)  # and λ ∈ [0, 1]
        limit = 0.0 if lam == 0 else self.limit
        N = len(self.side)
        self.cost.evaluator().UpdateCoefficients(self.h * weight * np.eye(N), np.zeros(N), 0.0, True)
        self.bound.evaluator().set_bounds(np.full(N, -limit), np.full(N, limit))


def run(options):
    return solve(options, "car-tunnel", "/car")


def pose_problem(
    scene, world, N, duration, safety_distance, influence_distance=None, between_knots=None, relax_no_slip=False
):
    """(car, start state, problem, clearance constraints, straight-guess controls): the minimum-effort drive
    from the scene's start to its goal at rest in ``duration`` s over N steps, clear of ``world`` by
    ``safety_distance`` at every knot, or along every arc with ``between_knots`` samples per segment.
    car-tunnel, car-traffic and the homotopy tutorial all pose it here. With ``relax_no_slip`` the problem is
    over the `SlippingCar` (a third, unpriced and unbounded control v⊥, zero in the guess) for a
    `NoSlipRelaxation` to price and bound (Sec. 5.3.2)."""
    if not scene.planar or scene.start is None or scene.goal is None:
        raise ValueError(f"scene {scene.name!r} must be planar with start and goal states for the car")
    car = Car(h=duration / N)
    start = car.initial_state(scene.start.configuration)
    vehicle, bounds, weight = car, CONTROL_BOUNDS, 1.0
    if relax_no_slip:
        vehicle, weight = SlippingCar(car), np.array([1.0, 1.0, 0.0])
        bounds = tuple(np.append(b, v) for b, v in zip(CONTROL_BOUNDS, (-np.inf, np.inf)))
    problem = DiscreteUpdateProblem(
        vehicle,
        N,
        start,
        scene.goal.configuration,
        REST,
        effort_weight=weight,
        control_bounds=bounds,
        state_bounds={"steering": (-STEERING, STEERING)},
    )
    constraints = add_clearance_constraints(
        problem, world, safety_distance, influence_distance, between_knots=between_knots
    )
    guess = straight_guess(car, N, scene.start.configuration, scene.goal.configuration)
    if relax_no_slip:
        guess = np.column_stack([guess, np.zeros(N)])
    return car, start, problem, constraints, guess


def solve(options, program, path):
    """The car's minimum-effort drive through ``options.scene`` (car-tunnel and car-traffic)."""
    N = options.N or 40
    relax = getattr(options, "relax_no_slip", False)
    scene, world = _scenes.load_world(program, options.scene)
    car, start, problem, constraints, guess = pose_problem(
        scene,
        world,
        N,
        options.duration,
        options.safety_distance,
        options.influence_distance,
        options.between_knots or None,
        relax_no_slip=relax,
    )
    guess_states = car.simulate(start, guess[:, :2])
    print(
        f"{program}: N={N}, T = {options.duration:g} s, d_s = {constraints.safety_distance:g} m; straight guess, "
        "its knots' clearance "
        f"{world.min_clearance(guess_states[:, :9].reshape(-1, 3, 3), car.h * np.arange(N + 1)):.2f} m"
    )
    print(f"{program}: solving with {options.solver} ...", flush=True)
    print_progress(problem.prog)
    stages = None
    if getattr(options, "homotopy", False):
        solution, stages = _scenes.continuation(
            program, problem, growing_obstacles(scene, constraints), options.solver, guess, **HOMOTOPY
        )
        constraints.set_world(world)
    elif relax:
        solution, stages = _scenes.continuation(program, problem, NoSlipRelaxation(problem), options.solver, guess)
    else:
        solution = problem.solve(options.solver, initial_guess=guess)
    controls = solution.trajectory.controls[:, :2]  # the car's (without the relaxation's v⊥)
    states = car.simulate(start, controls)  # the independent re-check
    end = states[-1]
    miss = max(
        float(np.abs(car.configuration(end) - scene.goal.configuration).max()),
        *(abs(end[car.state_index(name)] - v) for name, v in REST.items()),
    )
    success = bool(solution.success and miss <= _dmoc.GOAL_TOLERANCE)
    status = solution.status + (
        "" if success or not solution.success else f"; re-simulation misses the goal by {miss:.3g}"
    )
    side_speed = float(np.abs(solution.trajectory.controls[:, 2]).max()) if relax else None
    if success and side_speed:  # the λ = 0 stage pins v⊥ = 0: anything else is not the car's solution
        success, status = False, f"{status}; the car slides sideways at up to {side_speed:.3g} m/s"
    print(
        f"{program}: N={N} {options.solver}: {status}; iterations {solution.iterations}, solve "
        f"{solution.solve_time_s:.2f} s, cost {solution.cost:.6g}, re-simulated goal error {miss:.2e}"
    )
    solved = Solved(states, car.h)
    result = problem.record(solution, program, states=states)
    result.update(
        success=success, status=status, scene=scene.name, resimulation_error=miss, goal_tolerance=_dmoc.GOAL_TOLERANCE
    )
    if stages is not None:
        result.update(stages)
    if relax:
        result.update(
            controls=controls,
            control_names=list(car.control_names),
            no_slip_relaxation={"side_speed_limit": SIDE_SPEED, "max_side_speed": side_speed},
        )
    result = _scenes.clearance_check(result, world, solved, constraints, maps=SE2.unchecked.tau("exp"))
    result["evaluation_ms"] = _scenes.evaluation_costs(problem.prog, solution.result.get_x_val())
    _scenes.show(options, scene, world, solved, path, car, states=states)
    return result
