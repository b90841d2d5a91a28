"""A LittleDog-like quadruped crosses rough terrain as statically stable poses (thesis Sec. 5.3.1.3,
Fig. 5.3–5.4), solved by the terrain homotopy (5.3).

    dgmc run quadruped-terrain [--poses 36] [--start 0.9 0] [--goal 1.9 0] [--margin 0.01]
                               [--sigma 0.3] [--surface linear|cubic] [--no-homotopy] [--solver snopt|ipopt]
                               [--out FILE] [--html FILE]

The `Quadruped` (`dgmc_drake.vehicles.quadruped`) walks with the crawl gait. Poses k = 0..K each have a
body pose B_k = (x, y, z, ψ) and four feet F_k on the ground; between pose k and k+1 the swing leg
s_k = CRAWL[k mod 4] moves, and the other three feet stay put. Constraints at each pose k:

- take-off of s_k: the centre of mass projects into the triangle of the other three feet with
  stability margin ≥ ``--margin`` (signed distance to each edge, `support_margin`). The body stays
  at B_k while s_k swings, so this also makes its touchdown stable. The body then shifts to B_{k+1}
  with all four feet down, inside their support polygon (both ends are inside, and it is convex);
- reach: every foot within [r_min, r_max] of its hip, at least r_min below it, at B_k; the swing foot's
  new place is reachable from B_k too (it lands before the body moves on);
- every foot and the body over the map (the body r_max inside its edges);
- feet on the terrain surface: z = z(x, y) for every new foot and for the start stance's four (their
  x–y fixed), on the heightmap's surface (`heightmap_height`: its triangulation, or the bicubic spline
  of a heightmap with ``surface: cubic``);
- the body between 0.07 and 0.15 m above the terrain under it; steps of at most 0.12 m.

Objective: |B_K,xy − goal|² plus a small smoothness term Σ|B_{k+1} − B_k|².

The homotopy (thesis (5.3)): the terrain is smoothed by a Gaussian of standard deviation λσ,
`dgmc_drake.homotopy.smoothed`. At λ = 1 the surface is almost flat; it is sharpened back to the
original as λ → 0, each stage warm-started from the last; the start stance stands on each stage's
ground. ``--no-homotopy`` solves on the original
terrain from the same flat guess. The result reports both: the thesis' claim is that the direct solve
fails "because of the high irregularity of the terrain" where the homotopy succeeds.

Re-check, independent of the program: every foot's height against the original heightmap
(`heightmap_height`; a foot off the map fails); margins, reach and the inverse kinematics
(`Quadruped.leg_angles`, touchdowns included) recomputed from the returned poses; the body within
`GOAL_TOLERANCE` of the goal.
"""

import dataclasses

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram, QuadraticConstraint, SolverOptions

from dgmc_drake.geometry import heightmap_height, load_scene
from dgmc_drake.geometry.meshes import SURFACES, heightmap_normal
from dgmc_drake.homotopy import HomotopyFailure, smoothed, solve_by_continuation
from dgmc_drake.limits import MAX_SEGMENTS
from dgmc_drake.optimization.direct import run_solver
from dgmc_drake.programs import _scenes
from dgmc_drake.programs._options import bounded_int, finite_float, nonnegative_float, positive_float
from dgmc_drake.vehicles.quadruped import CRAWL, CYCLIC, LEGS, Quadruped, support_margin

SUMMARY = "a quadruped's statically stable crossing of rough terrain by the terrain homotopy (Sec. 5.3.1.3)"
COMMON_OPTIONS = ("solver", "out", "html", "meshcat")
BODY_HEIGHT = (0.07, 0.15)
STEP = 0.12
FOOT_TOLERANCE = 1e-6
START, GOAL = (0.9, 0.0), (1.9, 0.0)
"""The default start and goal (x, y) on the map (m)."""
STANCE_HEIGHT = 0.11
"""The hips' height above the ground of the nominal stance (m): the start and the straight guess."""
SNOPT_OPTIONS = {"Iterations limit": 1_000_000}
"""On rough ground SNOPT's QP subproblems can take thousands of minor iterations each; its default total
then stops the solve within a few major iterations (info 31), which says nothing of the problem."""


def add_arguments(parser):
    parser.add_argument("--scene", default="rough-terrain", help="a scene with a heightmap (default rough-terrain)")
    parser.add_argument(
        "--poses", type=bounded_int(4, MAX_SEGMENTS), default=36, help="number of pose transitions K (default 36)"
    )
    parser.add_argument(
        "--start", type=finite_float, nargs=2, default=START, metavar=("X", "Y"), help="start (default 0.9 0)"
    )
    parser.add_argument(
        "--goal", type=finite_float, nargs=2, default=GOAL, metavar=("X", "Y"), help="goal (default 1.9 0)"
    )
    parser.add_argument(
        "--margin", type=nonnegative_float, default=0.01, help="static stability margin, m (default 0.01)"
    )
    parser.add_argument("--sigma", type=positive_float, default=0.3, help="σ of the terrain homotopy, m (default 0.3)")
    parser.add_argument(
        "--surface",
        choices=SURFACES,
        help="the heightmap's surface between its vertices: linear (the triangulation) or cubic (the C² spline "
        "through them); default: the scene's",
    )
    parser.add_argument("--no-homotopy", action="store_true", help="solve on the original terrain only")


class Terrain:
    """The height z(x, y) of one heightmap and its gradient, for the program's constraints (swappable)."""

    def __init__(self, params):
        self.params = params

    def __call__(self, x):
        """z(x, y) − z_foot as a Drake constraint function of (x, y, z) (floats or AutoDiffXd)."""
        if x.dtype == object:
            values = np.array([v.value() for v in x])
            z, gradient = self._height(values)
            return InitializeAutoDiff(
                np.array([z - values[2]]), np.array([[gradient[0], gradient[1], -1.0]]) @ ExtractGradient(x)
            )
        z, _ = self._height(np.asarray(x, float))
        return np.array([z - x[2]])

    def _height(self, p):
        z = float(heightmap_height(self.params, p[0], p[1]))
        n = heightmap_normal(self.params, np.array([p[0]]), np.array([p[1]]))[0]
        if not np.isfinite(z):
            return 0.0, np.zeros(2)
        return z, np.array([-n[0] / n[2], -n[1] / n[2]])


def start_stance(robot, params, start, height=None):
    """(start body pose, start feet (4, 3)): the nominal stance at ``height`` (default `STANCE_HEIGHT`)
    above the ground at ``start``, its feet on the heightmap ``params``."""
    height = STANCE_HEIGHT if height is None else height
    body = np.array([*start, float(heightmap_height(params, *start)) + height, 0.0])
    feet = robot.nominal_feet(body, height)
    feet[:, 2] = heightmap_height(params, feet[:, 0], feet[:, 1])
    return body, feet


def stance_reachable(robot, feet):
    """Whether a body pose can stand on four feet at all: the hips are level (the body has no roll or
    pitch), so one hip height must have every foot at least r_min below it and at most r_max from it,
    which needs the feet's height spread ≤ r_max − r_min."""
    return bool(np.ptp(np.asarray(feet, float)[:, 2]) <= robot.r_max - robot.r_min)


def map_extent(params, inset=0.0):
    """(lower, upper) x–y corners of a heightmap, moved ``inset`` inwards."""
    origin = np.asarray(params["origin"], float)
    upper = origin + params["resolution"] * (np.array(params["heights"].shape) - 1)
    return origin + inset, upper - inset


class QuadrupedProgram:
    """The pose-sequence program (module docstring); ``terrain.params`` is swapped per homotopy stage."""

    def __init__(self, robot, K, start_body, start_feet, goal, margin, terrain):
        self.robot, self.K, self.goal, self.margin, self.terrain = robot, K, np.asarray(goal, float), margin, terrain
        self.lower, self.upper = map_extent(terrain.params, inset=0.01)
        self.prog = prog = MathematicalProgram()
        self.body = prog.NewContinuousVariables(K + 1, 4, "B")
        self.moves = prog.NewContinuousVariables(K, 3, "f")  # the landing place of the swing foot of step k
        # B_0 is free: from the symmetric start stance the body must first shift over a support triangle
        # (its centre lies on every diagonal edge, margin 0), as a real crawl does.
        prog.AddBoundingBoxConstraint(start_body[:2] - 0.05, start_body[:2] + 0.05, self.body[0, :2])
        for row in self.body:  # the body (and so every foot, within reach) stays over the map
            prog.AddBoundingBoxConstraint(self.lower + robot.r_max, self.upper - robot.r_max, row[:2])
        self.start_feet = np.asarray(start_feet, float)
        # the start stance: its feet stand at the given places on the (deformed) terrain, so that a
        # homotopy stage's start is on that stage's ground, not the original's
        self.stance = prog.NewContinuousVariables(4, 3, "F0")
        prog.SetInitialGuess(self.stance, self.start_feet)
        self.terrain_bindings = []
        for place, foot in zip(self.start_feet, self.stance):
            prog.AddBoundingBoxConstraint(place[:2], place[:2], foot[:2])
            self.terrain_bindings.append(prog.AddConstraint(terrain, [0.0], [0.0], foot))
        feet = self.feet_expressions()
        with np.errstate(invalid="ignore"):
            for k in range(K + 1):
                B = self.body[k]
                hips = robot.hips(B)
                for i in range(4):
                    d = feet[k][i] - hips[i]
                    prog.AddConstraint(d @ d, robot.r_min**2, robot.r_max**2)
                    prog.AddConstraint(d[2], -np.inf, -robot.r_min)
                triangle = [feet[k][i][:2] for i in CYCLIC if i != CRAWL[k % 4]]
                for m in support_margin(B[:2], triangle):
                    prog.AddConstraint(m, margin, np.inf)
                if k < K:
                    swing = CRAWL[k % 4]
                    d = self.moves[k] - hips[swing]
                    prog.AddConstraint(d @ d, robot.r_min**2, robot.r_max**2)
                    prog.AddConstraint(d[2], -np.inf, -robot.r_min)  # it lands below its hip, from B_k
                    prog.AddBoundingBoxConstraint(self.lower, self.upper, self.moves[k][:2])
                    step = self.moves[k][:2] - feet[k][swing][:2]
                    prog.AddQuadraticConstraint(
                        step @ step, 0.0, STEP**2, QuadraticConstraint.HessianType.kPositiveSemidefinite
                    )
                    self.terrain_bindings.append(prog.AddConstraint(terrain, [0.0], [0.0], self.moves[k]))
                    prog.AddCost(1e-2 * (self.body[k + 1] - B) @ (self.body[k + 1] - B))
        self.body_bindings = [
            prog.AddConstraint(_BodyHeight(terrain), [BODY_HEIGHT[0]], [BODY_HEIGHT[1]], self.body[k, :3])
            for k in range(1, K + 1)
        ]
        with np.errstate(invalid="ignore"):  # numpy's object loops over Drake expressions (no value is NaN)
            end = self.body[K, :2] - self.goal
            prog.AddCost(end @ end)

    def feet_expressions(self):
        """F_k (K+1, 4, 3): the start feet, each replaced by its swing's landing place as the gait goes."""
        current = list(self.stance)
        feet = [list(current)]
        for k in range(self.K):
            current = list(current)
            current[CRAWL[k % 4]] = self.moves[k]
            feet.append(current)
        return feet

    def feet_values(self, result):
        moves = result.GetSolution(self.moves)
        current = result.GetSolution(self.stance)
        feet = [current.copy()]
        for k in range(self.K):
            current[CRAWL[k % 4]] = moves[k]
            feet.append(current.copy())
        return np.array(feet)

    def solve(self, solver="snopt", initial_guess=None, solver_options=None, tolerance=1e-6):
        if initial_guess is not None:
            bodies, moves = initial_guess
            self.prog.SetInitialGuess(self.body, bodies)
            self.prog.SetInitialGuess(self.moves, moves)
        if solver == "snopt" and not isinstance(solver_options, SolverOptions):
            solver_options = {**SNOPT_OPTIONS, **(solver_options or {})}
        result, elapsed, iterations, violation, success, status = run_solver(
            self.prog, solver, solver_options, tolerance
        )
        return _Solution(success, status, iterations, elapsed, float(result.get_optimal_cost()), violation, result)


class _BodyHeight:
    """z_body − z(x_body, y_body)."""

    def __init__(self, terrain):
        self.terrain = terrain

    def __call__(self, x):
        if x.dtype == object:
            values = np.array([v.value() for v in x])
            z, gradient = self.terrain._height(values)
            return InitializeAutoDiff(
                np.array([values[2] - z]), np.array([[-gradient[0], -gradient[1], 1.0]]) @ ExtractGradient(x)
            )
        z, _ = self.terrain._height(np.asarray(x, float))
        return np.array([x[2] - z])


class _Solution:
    def __init__(self, success, status, iterations, solve_time_s, cost, violation, result):
        self.success, self.status, self.iterations, self.solve_time_s = success, status, iterations, solve_time_s
        self.cost, self.max_constraint_violation, self.result = cost, violation, result


def straight_guess(robot, K, start, goal, height):
    """The body marching straight at ``height`` over the flat ground z = 0, each foot landing where the
    nominal stance puts it at the next body pose."""
    bodies = np.array([[*(start + (goal - start) * min(1.0, (k + 0.5) / K)), height, 0.0] for k in range(K + 1)])
    bodies[0, :2] = start
    moves = []
    for k in range(K):
        moves.append(robot.nominal_feet(bodies[min(k + 1, K)], height)[CRAWL[k % 4]])
    return bodies, np.array(moves)


def check(robot, params, bodies, feet):
    """(largest foot height error against the heightmap, smallest stability margin, reach violations):
    recomputed from the poses alone."""
    errors = np.array([abs(float(heightmap_height(params, f[0], f[1])) - f[2]) for F in feet for f in F])
    height_error = float(np.max(np.where(np.isfinite(errors), errors, np.inf)))  # a foot off the map: inf
    margins, reach = [], 0
    for k, (B, F) in enumerate(zip(bodies, feet)):
        margins.append(min(support_margin(B[:2], [F[i][:2] for i in CYCLIC if i != CRAWL[k % 4]])))
        placed = [(i, F[i]) for i in range(4)]
        if k + 1 < len(feet):  # the swing foot's landing, made from this pose
            placed.append((CRAWL[k % 4], feet[k + 1][CRAWL[k % 4]]))
        for i, f in placed:
            try:
                robot.leg_angles(B, f, i)
            except ValueError:
                reach += 1
    return height_error, float(min(margins)), reach


def run(options):
    program = "quadruped-terrain"
    K = options.poses
    scene = load_scene(options.scene)
    maps = [o for o in scene.colliding if o.shape.type == "heightmap"]
    if not maps:
        raise ValueError(f"scene {scene.name!r} has no heightmap for the quadruped to walk on")
    if options.surface:
        ground = maps[0]
        params = {**ground.shape.params, "surface": options.surface}
        maps[0] = dataclasses.replace(ground, shape=dataclasses.replace(ground.shape, params=params))
        scene = dataclasses.replace(scene, obstacles=tuple(maps[0] if o is ground else o for o in scene.obstacles))
    original = maps[0].shape.params
    robot = Quadruped()
    start, goal = np.array(options.start, float), np.array(options.goal, float)
    height = STANCE_HEIGHT
    lower, upper = map_extent(original)
    for name, point in (("--start", start), ("--goal", goal)):
        if not (
            np.all(np.isfinite(point))
            and np.all(point >= lower + 2 * robot.r_max)
            and np.all(point <= upper - 2 * robot.r_max)
        ):
            raise ValueError(
                f"{name} {point.tolist()} must lie on the map, at least {2 * robot.r_max:g} m inside its edges "
                f"{lower.tolist()}–{upper.tolist()}"
            )
    start_body, start_feet = start_stance(robot, original, start, height)
    spread = float(np.ptp(start_feet[:, 2]))
    if not stance_reachable(robot, start_feet):
        raise ValueError(
            f"--start {start.tolist()}: the start stance's feet span {spread:.3g} m in height, more than the legs' "
            f"{robot.r_max - robot.r_min:g} m (r_max − r_min): no body pose stands on them"
        )
    terrain = Terrain(original)
    guess = straight_guess(robot, K, start, goal, height)
    print(
        f"{program}: {K} poses from {start.tolist()} to {goal.tolist()} on {scene.name!r}, margin {options.margin:g} m"
    )

    def build():
        return QuadrupedProgram(robot, K, start_body, start_feet, goal, options.margin, terrain)

    # the direct solve on the original terrain
    terrain.params = original
    direct_program = build()
    direct = direct_program.solve(options.solver, initial_guess=guess)
    direct_check = _summary(robot, original, direct_program, direct, goal)
    print(
        f"{program}: direct on the original terrain: {direct.status}; {direct.iterations} iterations, "
        f"{direct.solve_time_s:.2f} s, ends {direct_check['goal_distance']:.3f} m from the goal"
    )
    stages, failure = [], None
    homotopy = not options.no_homotopy
    chosen, chosen_program = direct, direct_program
    if homotopy:
        quadruped = build()

        def deform(lam):
            terrain.params = smoothed(scene, lam, options.sigma).obstacle(maps[0].name).shape.params

        try:
            chain = solve_by_continuation(
                quadruped,
                deform,
                options.solver,
                initial_guess=guess,
                progress=_scenes.log_stage,
                step=0.25,
                accept=task_check(robot, original, quadruped, goal, options.margin),
            )
            stages, chosen = chain.stages, chain.solution
        except HomotopyFailure as error:
            stages, failure = error.stages, str(error)
            accepted = [s for s in stages if s.success]
            chosen = accepted[-1].solution if accepted else stages[-1].solution
        chosen_program = quadruped
        terrain.params = original
    summary = _summary(robot, original, chosen_program, chosen, goal)
    success = bool(chosen.success and failure is None and passes(summary, options.margin))
    status = chosen.status if failure is None else f"homotopy failed: {failure}"
    if chosen.success and failure is None and not success:
        status += (
            f"; re-check: foot height error {summary['foot_height_error']:.3g}, margin "
            f"{summary['stability_margin']:.4g}, {summary['unreachable_feet']} unreachable feet, "
            f"{summary['goal_distance']:.3g} m from the goal"
        )
    print(
        f"{program}: {'homotopy' if homotopy else 'direct'}: {status}; "
        f"ends {summary['goal_distance']:.3f} m from the goal; "
        f"foot height error {summary['foot_height_error']:.2e}, smallest margin {summary['stability_margin']:.4f} m"
    )
    bodies, feet = summary.pop("bodies"), summary.pop("feet")
    direct_check.pop("bodies"), direct_check.pop("feet")
    result = {
        "vehicle": "quadruped",
        "group": "R3xSO2",
        "map": "none",
        "force_rule": "static",
        "solver": options.solver,
        "success": success,
        "status": status,
        "iterations": int(sum(max(s.iterations, 0) for s in stages)) if homotopy else direct.iterations,
        "solve_time_s": float(sum(s.solve_time_s for s in stages)) if homotopy else direct.solve_time_s,
        "N": K,
        "time": np.arange(K + 1, dtype=float),
        "configurations": bodies,
        "velocities": np.zeros((K, 4)),
        "controls": feet.reshape(K + 1, 12),
        "cost": chosen.cost,
        "max_constraint_violation": chosen.max_constraint_violation,
        "min_clearance": None,
        "parameters": robot.parameters(),
        "scene": scene.name,
        "goal": goal,
        "feet": feet,
        "legs": list(LEGS),
        **summary,
        "direct": {
            "success": bool(direct.success and passes(direct_check, options.margin)),
            "status": direct.status,
            "iterations": direct.iterations,
            "solve_time_s": direct.solve_time_s,
            "cost": direct.cost,
            **direct_check,
        },
        "homotopy": [s.record() for s in stages],
    }
    _show(options, scene, robot, bodies, feet)
    return result


GOAL_TOLERANCE = 0.02
"""How far from the goal (m) a successful crossing may end (the goal is a cost, not a constraint)."""


def passes(summary, margin):
    """The independent re-check: feet on the map's surface, the stability margin, reach, the goal."""
    return (
        summary["foot_height_error"] <= FOOT_TOLERANCE
        and summary["stability_margin"] >= margin - 1e-6
        and summary["unreachable_feet"] == 0
        and summary["goal_distance"] <= GOAL_TOLERANCE
    )


def task_check(robot, params, program, goal, margin):
    """solution ↦ whether its poses pass the independent re-check on the heightmap ``params`` (`passes`):
    the goal is held only by the cost, so an optimum may stop short of it (`solve_by_continuation`'s
    ``accept``)."""
    return lambda solution: passes(_summary(robot, params, program, solution, goal), margin)


def _summary(robot, params, program, solution, goal):
    """The poses of a solution and their independent re-check."""
    bodies = solution.result.GetSolution(program.body)
    feet = program.feet_values(solution.result)
    height_error, margin, reach = check(robot, params, bodies, feet)
    return {
        "bodies": bodies,
        "feet": feet,
        "goal_distance": float(np.linalg.norm(bodies[-1, :2] - goal)),
        "foot_height_error": height_error,
        "stability_margin": margin,
        "unreachable_feet": reach,
    }


def _show(options, scene, robot, bodies, feet):
    """The terrain, the body's path (red), the footholds (blue) and the quadruped's visual model stepping
    through the poses, one per second, its legs posed by their joint angles (`quadruped_shapes`)."""
    if not (options.meshcat or options.html):
        return
    from pydrake.geometry import Rgba, Sphere
    from pydrake.math import RigidTransform

    from dgmc_drake.viz.meshcat_draw import publish, start_meshcat
    from dgmc_drake.viz.scene_draw import animate, draw_scene, draw_vehicle
    from dgmc_drake.viz.vehicle_geometry import body_pose, quadruped_shapes, vehicle_visual

    meshcat = start_meshcat()
    draw_scene(meshcat, scene)
    meshcat.SetLine("/quadruped/body_path", np.asfortranarray(bodies[:, :3].T), 3.0, Rgba(0.9, 0.2, 0.1, 1))
    for i, foot in enumerate(np.unique(np.round(np.reshape(feet, (-1, 3)), 6), axis=0)):  # each foothold once
        meshcat.SetObject(f"/quadruped/footholds/{i}", Sphere(0.008), Rgba(0.1, 0.3, 0.9, 1))
        meshcat.SetTransform(f"/quadruped/footholds/{i}", RigidTransform(foot))
    visual = vehicle_visual(robot)
    angles = quadruped_shapes(robot, bodies, feet)
    draw_vehicle(meshcat, "/quadruped/robot", (), (0.9, 0.2, 0.1, 1.0), visual=visual, shape=angles[0])
    animate(
        meshcat,
        "/quadruped/robot",
        [body_pose(visual, b) for b in bodies],
        np.arange(len(bodies), dtype=float),
        visual=visual,
        shape=angles,
    )
    publish(meshcat, options.html, options.meshcat)
