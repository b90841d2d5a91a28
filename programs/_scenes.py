"""What the scene programs share: loading a scene into SceneGraph with a log line, the clearance re-check
folded into the result, the per-evaluation cost of the distance constraints, and the Meshcat view of
scene, path and vehicle."""

import time

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff

from dgmc_drake.geometry import SceneWorld, load_scene
from dgmc_drake.geometry.constraints import segment_configurations
from dgmc_drake.programs._options import bounded_int, nonnegative_float, positive_float

CLEARANCE_TOLERANCE = 1e-6
"""How far below d_s a successful run's knot clearance may be (the solver's feasibility tolerance)."""


PATH_SAMPLES = 20
"""Samples per segment of the path g_k τ(s h ξ_k) in a result's min_clearance_path."""


def add_scene_arguments(parser, scene, safety_distance, between_knots=None):
    """--scene, --safety-distance, --influence-distance and, for programs whose path between the knots is
    guaranteed (``between_knots`` its default samples per segment), --between-knots."""
    parser.add_argument(
        "--scene",
        default=scene,
        help="built-in scene name or a scene YAML path (default "
        + (scene if scene is not None else "none: no obstacles")
        + ")",
    )
    parser.add_argument(
        "--safety-distance",
        type=nonnegative_float,
        default=safety_distance,
        help=f"d_s: smallest allowed distance to any obstacle, m (default {safety_distance:g})",
    )
    parser.add_argument(
        "--influence-distance",
        type=positive_float,
        default=None,
        help="obstacles farther than this are ignored by the constraint, m (default d_s + max(d_s, 1))",
    )
    if between_knots is not None:
        add_between_knots_argument(parser, between_knots)


def add_between_knots_argument(parser, default):
    """--between-knots M: the clearance guarantee along the path (`add_clearance_constraints`)."""
    parser.add_argument(
        "--between-knots",
        type=bounded_int(0, 1000),
        default=default,
        metavar="M",
        help="keep d_s along the whole path, from M samples per segment and a bound on the motion "
        f"between them; 0: at the knots only (default {default})",
    )


def load_world(program, source):
    """(scene, world), printing what SceneGraph holds and how long it took to build."""
    began = time.perf_counter()
    scene = load_scene(source)
    world = SceneWorld(scene)
    parts = ", ".join(f"{o.name}: {n} {'piece' if n == 1 else 'pieces'}" for o, n in zip(world.obstacles, world.pieces))
    print(f"{program}: scene {scene.name!r} in SceneGraph ({parts}), built in {time.perf_counter() - began:.1f} s")
    return scene, world


def path_min_clearance(world, maps, g, twists, h, samples=PATH_SAMPLES):
    """The smallest clearance along the segments g_k τ(s ζ_k), s = j/``samples`` (ζ_k = hξ_k, ``maps`` a group's
    `UncheckedTau`), at each sample's time (k + s) h. A re-check: its queries are not counted in
    ``world.queries``."""
    twists = np.asarray(twists, float)
    path = segment_configurations(maps, g, twists, 1.0, samples)
    steps = np.arange(samples + 1) / samples
    times = (np.arange(len(twists))[:, None] + steps[None]) * h
    queries = world.queries
    clearance = world.min_clearance(path.reshape(-1, *path.shape[2:]), times.ravel())
    world.queries = queries
    return clearance


def clearance_check(result, world, trajectory, constraints, times=None, maps=None):
    """Adds min_clearance (SceneGraph, at the knots of the returned trajectory), min_clearance_path (along
    g_k τ(s h ξ_k) at `PATH_SAMPLES` per segment, when ``maps`` gives τ) and the distance-query counts to a
    result; a knot clearance below d_s, or a path clearance below it where the constraints guarantee the
    path, turns success off."""
    clearance = world.min_clearance(trajectory.g, trajectory.time if times is None else times)
    result["min_clearance"] = clearance
    result["between_knots"] = constraints.between_knots or 0
    if maps is not None:
        path_clearance = path_min_clearance(
            world, maps, trajectory.g, trajectory.h * np.asarray(trajectory.xi), trajectory.h
        )
        result["min_clearance_path"] = path_clearance
        print(f"  min clearance along the path {path_clearance:.4f} m ({PATH_SAMPLES} samples per segment)")
        if (
            constraints.between_knots
            and result["success"]
            and path_clearance < constraints.safety_distance - CLEARANCE_TOLERANCE
        ):
            result["success"] = False
            result["status"] += (
                f"; clearance between the knots {path_clearance:.4g} m below d_s = {constraints.safety_distance:g} m"
            )
    result["safety_distance"] = constraints.safety_distance
    result["influence_distance"] = constraints.influence_distance
    result["scene"] = world.scene.name
    result["scene_pieces"] = {o.name: n for o, n in zip(world.obstacles, world.pieces)}
    result["distance_queries"] = world.queries
    if result["success"] and clearance < constraints.safety_distance - CLEARANCE_TOLERANCE:
        result["success"] = False
        result["status"] += f"; clearance {clearance:.4g} m below d_s = {constraints.safety_distance:g} m"
    print(
        f"  min clearance at the knots {clearance:.4f} m (d_s = {constraints.safety_distance:g} m), "
        f"{world.queries} SceneGraph distance queries"
    )
    return result


def evaluation_costs(prog, x, repeats=5):
    """Milliseconds per evaluation (values and gradients, as the solver asks for them) of the clearance
    constraints (described "clearance ...") and of every other constraint and cost, at x."""
    x = np.asarray(x, float)
    buckets = {"clearance_ms": 0.0, "rest_ms": 0.0}
    bindings = list(prog.GetAllConstraints()) + list(prog.GetAllCosts())
    prepared = []
    for b in bindings:
        values = x[prog.FindDecisionVariableIndices(b.variables())]
        prepared.append((b, InitializeAutoDiff(values)))
    for _ in range(repeats):
        for b, z in prepared:
            began = time.perf_counter()
            b.evaluator().Eval(z)
            elapsed = (time.perf_counter() - began) * 1e3 / repeats
            clearance = b.evaluator().get_description().startswith("clearance")
            buckets["clearance_ms" if clearance else "rest_ms"] += elapsed
    return buckets


def show(options, scene, world, trajectory, path, vehicle, times=None, states=None):
    """Draws the scene, the path and the vehicle's animated visual model when --meshcat or --html asks for
    it; its moving parts follow ``states`` (the car's steering) or the trajectory's controls (the
    helicopter's blade angles)."""
    if not (options.meshcat or options.html):
        return
    from dgmc_drake.viz.meshcat_draw import publish, start_meshcat
    from dgmc_drake.viz.scene_draw import draw_path, draw_scene, replay_vehicle

    meshcat = start_meshcat()
    draw_scene(meshcat, scene)
    draw_path(meshcat, f"{path}/path", trajectory.g, scene.planar, scene.plane_height)
    replay_vehicle(
        meshcat,
        f"{path}/vehicle",
        vehicle,
        trajectory.g,
        trajectory.time if times is None else times,
        world.vehicle_geometry,
        scene.vehicle_color,
        scene.planar,
        scene.plane_height,
        scene=scene,
        states=states,
        controls=getattr(trajectory, "controls", None),
    )
    publish(meshcat, options.html, options.meshcat)


def log_stage(stage):
    """One line per homotopy stage (a `progress` callback of `solve_by_continuation`)."""
    print(
        f"  homotopy λ = {stage.lam:.4g}: {'ok' if stage.success else 'failed'}, {stage.iterations} iterations, "
        f"{stage.solve_time_s:.2f} s",
        flush=True,
    )


def stage_record(stage):
    """A homotopy stage in a result file: λ, verdict, iterations, time, status; for an accepted stage also
    its cost and trajectory (configurations, velocities, the full control vectors, h), so the chain can be
    replayed or a stage re-solved from the file."""
    out = stage.record()
    trajectory = getattr(stage.solution, "trajectory", None)
    if stage.success and trajectory is not None:
        out.update(
            cost=stage.solution.cost,
            configurations=trajectory.g,
            velocities=trajectory.xi,
            controls=trajectory.controls,
            h=trajectory.h,
        )
    return out


def continuation(program, problem, deform, solver, guess, solver_options=None, **embed_options):
    """(the λ = 0 solution, result fields) of `solve_by_continuation`, logging every stage. A chain that
    breaks returns the last accepted stage's solution marked failed, with the breaking status."""
    from dgmc_drake.homotopy import HomotopyFailure, solve_by_continuation

    try:
        chain = solve_by_continuation(
            problem,
            deform,
            solver,
            initial_guess=guess,
            solver_options=solver_options,
            progress=log_stage,
            **embed_options,
        )
        stages, solution, failure = chain.stages, chain.solution, None
    except HomotopyFailure as error:
        stages, failure = error.stages, str(error)
        accepted = [s for s in stages if s.success]
        solution = (accepted or stages)[-1].solution
        solution.success = False
        solution.status = f"homotopy failed: {failure}"
    fields = {
        "homotopy": [stage_record(s) for s in stages],
        "solve_time_s": float(sum(s.solve_time_s for s in stages)),
        "iterations": int(sum(max(s.iterations, 0) for s in stages)),
    }
    return solution, fields
