"""The helicopter through the canyon (thesis Sec. 2.10.2, Fig. 2.5–2.8): the main job.

    dgmc run helicopter-canyon [--N 30] [--solver snopt|ipopt] [--scene canyon]
                               [--duration-bounds 4 20] [--safety-distance 0.5] [--between-knots 4] [--max-rate 1]
                               [--homotopy [--smooth-terrain SIGMA]] [--out canyon.json] [--html canyon.html]
                               [--meshcat]

The simple helicopter of Sec. 2.10.2 (`Helicopter`: collective and yaw controls, blade pitch and roll) flies
between two hover states of the scene (at rest) with minimum control effort Σ (h/2)|u_k|², a free final time T
within the bounds (h is a variable), and stays at least d_s from the terrain along its whole path g_k τ(s h ξ_k), s
∈ [0, 1] (`add_clearance_constraints` with ``between_knots`` = ``--between-knots`` samples per segment; 0: at the
knots only): SceneGraph signed distances between the helicopter's fuselage box and rotor disk and the terrain's
1440 convex prisms (`dgmc_drake.geometry`). The initial guess flies through the scene's guide point (the northern
passage round the mountain) with matching forces; the solver then shapes it.

``--homotopy`` (thesis Sec. 5.3.1.1, how Fig. 2.5 was computed): no guide point; the straight guess
through the mountain, with every clearance constraint blended into ρ^λ = λ|q − q₁| + (1 − λ)ρ for q₁
at the mountain's centre (`mountain_centre`), λ from 1 (stay d_s from q₁) to 0 (the terrain itself),
each stage warm-started from the last (`solve_by_continuation`). ``--smooth-terrain SIGMA`` deforms the
terrain instead by the Gaussian filter of (5.3) at standard deviation λ·SIGMA (`smoothed`; `SMOOTHING`
is the σ to pick).

Bounds: |ω_i| ≤ --max-rate (the effort-optimal flight otherwise wobbles the body with the tail
rotor, one of many local minima), 0 ≤ u_c ≤ 25, |u_ψ| ≤ 5 (m/s² per unit mass), |φ_p|, |φ_r| ≤ 0.5 rad.

Checks folded into success: the returned controls re-simulated open loop by the helicopter's integrator reach the
goal hover within `GOAL_TOLERANCE` (`_dmoc.record`; this flight is sensitive, see there), and SceneGraph clearance
at every knot (and, with ``--between-knots``, at 20 samples per segment) is ≥ d_s. The result file adds
min_clearance (knots), min_clearance_path (the sampled path), between_knots, the distance-query count, and the
per-evaluation cost (ms) of the clearance constraints against the rest of the program.
"""

import numpy as np

from dgmc_drake.geometry import SceneWorld, add_clearance_constraints
from dgmc_drake.geometry.constraints import BETWEEN_KNOTS
from dgmc_drake.homotopy import mountain_centre, smoothed
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.optimization.solvers import print_progress
from dgmc_drake.programs import _dmoc, _scenes
from dgmc_drake.programs._options import positive_float
from dgmc_drake.vehicles import Helicopter
from dgmc_drake.vehicles.helicopter import CONTROL_BOUNDS

SUMMARY = "the helicopter through the canyon with minimum effort, free final time and terrain clearance (Sec. 2.10.2)"
COMMON_OPTIONS = ("solver", "N", "out", "html", "meshcat")
GOAL_TOLERANCE = 1e-4
"""The re-simulated endpoint's allowed miss (m, and m/s, rad/s): open loop this flight amplifies the solution's
defects about 2× per step, so the 1e-6 of the stable programs would reject correct solutions (measured:
docs/geometry.md, "Sensitivity")."""
SNOPT_OPTIONS = {"Major feasibility tolerance": 1e-12}
"""Tighter than our default 1e-9, so that the amplified defects stay well within `GOAL_TOLERANCE`; it costs a
few more major iterations for the same optimum (measured: docs/geometry.md, "Sensitivity")."""
HOMOTOPY_OPTIONS = {"snopt": {"Major feasibility tolerance": 1e-9}}
"""The homotopy's stages run at our default SNOPT tolerance: at 1e-12 the stages near λ = 0 end in SNOPT info 3
("requested accuracy could not be achieved") and the step in λ collapses (measured: docs/homotopy.md)."""
HOMOTOPY_POLISH = {"snopt": {"Major optimality tolerance": 1e-5}}
"""A stage that SNOPT ends with info 3 at a feasible point is solved once more from there at an optimality
tolerance of 1e-5 (`solve_by_continuation`'s ``polish_options``): a safeguard for a last stage that stalls
over a ridge between the terrain's prisms. The default chains end every stage at info 1 and never use it;
every stage at 1e-5 instead would change the chain's path (measured: docs/homotopy.md)."""
SMOOTHING = 10.0
"""σ (m) for ``--smooth-terrain``: the filter keeps the terrain's local mean, so no σ lowers the mountain
below the straight guess; this one brings it closest, and its chain reaches λ = 0 (docs/homotopy.md)."""


def add_flight_arguments(parser):
    """The flight's options: the free final time's bounds, the body-rate bound and τ (also the forest's)."""
    parser.add_argument(
        "--duration-bounds",
        type=positive_float,
        nargs=2,
        default=(4.0, 20.0),
        metavar=("T_MIN", "T_MAX"),
        help="bounds of the free final time, s (default 4 20)",
    )
    parser.add_argument(
        "--max-rate", type=positive_float, default=1.0, help="bound on each body rate |ω_i|, rad/s (default 1)"
    )
    parser.add_argument("--map", choices=("cay", "exp"), default="cay", help="τ (default cay)")


def add_arguments(parser):
    _scenes.add_scene_arguments(parser, "canyon", safety_distance=0.5, between_knots=BETWEEN_KNOTS)
    add_flight_arguments(parser)
    parser.add_argument(
        "--homotopy",
        action="store_true",
        help="start from the straight guess with the terrain convexified round the mountain "
        "(ρ^λ = λ|q − q₁| + (1 − λ)ρ, Sec. 5.3.1.1) and restore it",
    )
    parser.add_argument(
        "--smooth-terrain",
        type=positive_float,
        metavar="SIGMA",
        help=f"with --homotopy: smooth the terrain by the Gaussian filter (5.3) at standard deviation λ·SIGMA m "
        f"instead (suggested: {SMOOTHING:g})",
    )


def make_problem(scene, N, duration_bounds, max_rate, map="cay"):
    """The DMOC problem (without obstacles) between the scene's start and goal."""
    for name in ("start", "goal"):
        state = getattr(scene, name)
        if state is None:
            raise ValueError(f"scene {scene.name!r} has no {name} state")
        if state.configuration.shape != (4, 4):
            raise ValueError(f"scene {scene.name!r} is planar; the helicopter needs a 3-D scene")
    helicopter = Helicopter(map=map)
    zero = np.zeros(6)
    start = (scene.start.configuration, zero if scene.start.velocity is None else scene.start.velocity)
    goal = (scene.goal.configuration, zero if scene.goal.velocity is None else scene.goal.velocity)
    return DmocProblem(
        helicopter,
        N,
        start,
        goal,
        duration=tuple(duration_bounds),
        velocity_bounds=rate_bounds(max_rate),
        control_bounds=CONTROL_BOUNDS,
    )


def rate_bounds(max_rate):
    """The velocity bounds of |ω_i| ≤ max_rate (the linear velocities free)."""
    rate = np.array([max_rate] * 3 + [np.inf] * 3)
    return -rate, rate


def run(options):
    program = "helicopter-canyon"
    if options.duration_bounds[0] > options.duration_bounds[1]:
        raise ValueError(
            "--duration-bounds: T_MIN must be at most T_MAX, "
            f"got {options.duration_bounds[0]:g} {options.duration_bounds[1]:g}"
        )
    homotopy = getattr(options, "homotopy", False)
    sigma = getattr(options, "smooth_terrain", None)
    if sigma is not None and not homotopy:
        raise ValueError(f"--smooth-terrain {sigma:g}: it deforms the --homotopy chain; add --homotopy")
    N = options.N or 30
    scene, world = _scenes.load_world(program, options.scene)
    if sigma is not None and not any(o.shape.type == "heightmap" for o in world.obstacles):
        raise ValueError(f"--smooth-terrain {sigma:g}: scene {scene.name!r} has no heightmap to smooth")
    problem = make_problem(scene, N, options.duration_bounds, options.max_rate, options.map)
    constraints = add_clearance_constraints(
        problem, world, options.safety_distance, options.influence_distance, between_knots=options.between_knots or None
    )
    guess = (
        through_points(problem, scene.guide) if scene.guide is not None and not homotopy else problem.initial_guess()
    )
    print(
        f"{program}: N={N}, T in [{options.duration_bounds[0]:g}, {options.duration_bounds[1]:g}] s, "
        f"d_s = {constraints.safety_distance:g} m (influence {constraints.influence_distance:g} m), "
        f"|ω| ≤ {options.max_rate:g} rad/s; "
        + (
            "the straight guess, "
            if homotopy or scene.guide is None
            else f"guess through {len(scene.guide)} guide point(s), "
        )
        + f"its knots' clearance {world.min_clearance(guess.g, guess.time):.2f} m"
    )
    print(f"{program}: solving with {options.solver} ...", flush=True)
    print_progress(problem.prog)
    solver_options = SNOPT_OPTIONS if options.solver == "snopt" else None
    stages = None
    if homotopy:
        if sigma is None:
            centre = mountain_centre(scene)
            terrain = [o.name for o in world.obstacles if o.shape.type == "heightmap"]
            q1 = np.round(centre, 2).tolist()
            print(f"{program}: homotopy: the straight guess, terrain convexified round q₁ = {q1}")
            deform = lambda lam: constraints.set_blend(lam, {n: centre for n in terrain})  # noqa: E731
        else:
            print(f"{program}: homotopy: the straight guess, terrain smoothed at σ = λ·{sigma:g} m (5.3)")
            deform = lambda lam: constraints.set_world(SceneWorld(smoothed(scene, lam, sigma)))  # noqa: E731
        solution, stages = _scenes.continuation(
            program,
            problem,
            deform,
            options.solver,
            guess,
            HOMOTOPY_OPTIONS.get(options.solver),
            polish_options=HOMOTOPY_POLISH.get(options.solver),
        )
        if sigma is None:
            constraints.set_blend(0.0, {})
        else:
            constraints.set_world(world)
    else:
        solution = problem.solve(options.solver, initial_guess=guess, solver_options=solver_options)
    result = _dmoc.record(program, problem, solution, goal_tolerance=GOAL_TOLERANCE)
    if stages is not None:
        result.update(stages)
    result = _scenes.clearance_check(result, world, solution.trajectory, constraints, maps=problem.maps)
    result["evaluation_ms"] = _scenes.evaluation_costs(problem.prog, solution.result.get_x_val())
    result["duration_bounds"] = list(options.duration_bounds)
    result["max_rate"] = options.max_rate
    _scenes.show(options, scene, world, solution.trajectory, "/helicopter", problem.vehicle)
    return result
