"""What the planning programs share: options, the library, the anytime run with its progress log, the
independent re-checks folded into the result, and the Meshcat view of the roadmap and the best path."""

import time

import numpy as np

from dgmc_drake.geometry import segment_twists
from dgmc_drake.geometry.constraints import BETWEEN_KNOTS
from dgmc_drake.lie import SE2, SE3
from dgmc_drake.limits import MAX_SEGMENTS
from dgmc_drake.planning.libraries import standard_library
from dgmc_drake.planning.roadmap import MODES, Planner
from dgmc_drake.programs import _scenes
from dgmc_drake.programs._options import (
    bounded_int,
    count,
    finite_cost,
    nonnegative_float,
    number_list,
    positive_float,
    positive_int,
)

CHECKPOINTS = (1.0, 5.0, 20.0)


def add_planning_arguments(parser, time_budget, margin):
    parser.add_argument(
        "--time-budget", type=positive_float, default=time_budget, help=f"planning time, s (default {time_budget:g})"
    )
    parser.add_argument("--max-nodes", type=positive_int, default=None, help="stop at this many roadmap nodes")
    parser.add_argument(
        "--max-iterations",
        type=positive_int,
        default=None,
        help="stop after this many iterations (with a node or iteration limit, a run depends on --seed only)",
    )
    parser.add_argument("--cost-target", type=finite_cost, default=None, help="stop once the best cost is at most this")
    parser.add_argument(
        "--mode",
        choices=MODES,
        default="hybrid",
        help="rrt, prm (incremental roadmap) or hybrid: RRT until a first path, then the roadmap (default)",
    )
    parser.add_argument(
        "--margin", type=nonnegative_float, default=margin, help=f"safety distance to obstacles, m (default {margin:g})"
    )
    parser.add_argument("--rebuild-library", action="store_true", help="rebuild the primitive library")


def add_knots_only_argument(parser):
    """--knots-only: the planner checks clearance at the primitives' states only (`Planner` ``between_knots``)."""
    parser.add_argument(
        "--knots-only",
        action="store_true",
        help="check the margin at the primitives' states only, not along the path between them (faster; "
        "the path may then come closer)",
    )


def add_refine_argument(parser):
    parser.add_argument(
        "--refine",
        type=bounded_int(0, MAX_SEGMENTS),
        default=0,
        metavar="N",
        help="refine the best path with DMOC at N segments, the path as its guess (Sec. 2.10.2; default 0: off)",
    )
    parser.add_argument(
        "--solver", choices=("snopt", "ipopt"), default="snopt", help="NLP solver of --refine (default snopt)"
    )


def check_options(options):
    """The checks across options of `add_planning_arguments` and `add_refine_argument` (each value is
    checked by its argparse type, `dgmc_drake.programs._options`)."""
    if getattr(options, "refine", 0) == 1:
        raise ValueError(f"--refine must be 0 (off) or at least 2 segments, got {options.refine}")


def library(program, model, options):
    began = time.perf_counter()
    lib = standard_library(model, rebuild=options.rebuild_library)
    print(
        f"{program}: {lib} ready in {time.perf_counter() - began:.1f} s"
        + (f"; maneuvers no seed solved: {[f[:2] for f in lib.failed]}" if lib.failed else "")
    )
    return lib


def no_path():
    """The result-file fields of a planning run that found no path (a new dict)."""
    return {
        "success": False,
        "status": "no path found within the limits",
        "N": 0,
        "time": [],
        "configurations": [],
        "velocities": [],
        "controls": [],
        "cost": None,
        "max_constraint_violation": None,
        "min_clearance": None,
    }


def run(planner, options, callback=None):
    """Runs a roadmap planner to the stops of `add_planning_arguments` (time budget, cost target, nodes,
    iterations), ``callback(planner)`` after every improvement."""
    return planner.run(
        time_budget=options.time_budget,
        cost_target=options.cost_target,
        max_nodes=options.max_nodes,
        max_iterations=options.max_iterations,
        callback=callback,
    )


def planar_point_mass(program, options):
    """(scene, world, point-mass library, start pose) of a planning program on a planar scene with a start
    state (``options.scene``), after `check_options`."""
    from dgmc_drake.planning import PointMassModel

    check_options(options)
    scene, world = _scenes.load_world(program, options.scene)
    if not scene.planar or scene.start is None:
        raise ValueError(f"scene {scene.name!r} must be planar with a start state")
    model = PointMassModel()
    return scene, world, library(program, model, options), model.element(scene.start.configuration[:2, 2])


def plan(program, library, world, start, goal, options, **planner_options):
    """Runs the planner with a progress line per improvement; returns (planner, costs at CHECKPOINTS)."""
    planner = Planner(
        library,
        world,
        start,
        goal,
        mode=options.mode,
        seed=options.seed,
        margin=options.margin,
        between_knots=not options.knots_only,
        **planner_options,
    )

    def improved(p):
        print(
            f"  {p.elapsed_s:6.2f} s: cost {p.best.cost:.5g} ({len(p.nodes)} nodes, {p.iterations} iterations)",
            flush=True,
        )

    run(planner, options, improved)
    return planner, checkpoint_costs(planner.history, options.time_budget)


def best_by(history, seconds, value=lambda entry: entry[1]):
    """``value`` of the last history entry (seconds, ...) at or before ``seconds``, or None."""
    found = [entry for entry in history if entry[0] <= seconds]
    return value(found[-1]) if found else None


def checkpoint_costs(history, time_budget):
    """{"1": cost, "5": ..., "20": ...}: the best cost by each of CHECKPOINTS within the budget."""
    return {f"{t:g}": best_by(history, t) for t in CHECKPOINTS if time_budget is None or t <= time_budget + 1e-9}


def add_bench_arguments(parser):
    """--seeds and --budgets of the task benchmarks."""
    parser.add_argument("--seeds", type=count, default=20, help="bench: seeds (default 20)")
    parser.add_argument(
        "--budgets", type=number_list(positive_float), default="1,5,10", help="bench: time budgets, s (default 1,5,10)"
    )


QUICK_BUDGETS = (0.5, 1.0)
QUICK_SEEDS = 3


def bench_settings(options):
    """(budgets, seeds) of a task benchmark: --budgets and --seeds, or the quick run's."""
    if options.quick:
        return list(QUICK_BUDGETS), QUICK_SEEDS
    return list(options.budgets), options.seeds


def recheck(plan, world, goal, library, margin, between_knots=True):
    """A plan's re-checks: every segment re-simulated by the vehicle's integrator (error < 1e-6, junctions
    < 1e-4), clearance re-queried at every knot (≥ margin) and, with ``between_knots`` (the planner's
    guarantee), along the vehicle's path g_k τ(s hξ_k) between them at `_scenes.PATH_SAMPLES` per step, the end
    in the goal region at one of its trims. Returns the figures and ``failed_checks`` (the names of those
    that fail)."""
    model = library.model
    worst, jump = plan.resimulation_error()
    g = plan.configurations
    clearance = world.min_clearance(g)
    path = path_clearance(world, model, g)
    end = g[-1]
    in_goal = (
        bool(goal.contains(model.position(end), model.heading(end)))
        and library.primitives[plan.segments[-1][1]].end in goal.trims
    )
    checks = {
        "re-simulation": worst < 1e-6 and jump < 1e-4,
        "clearance": clearance >= margin - 1e-9,
        "clearance between the knots": path >= margin - 1e-9 or not between_knots,
        "goal": in_goal,
    }
    return {
        "resimulation_error": worst,
        "junction_error": jump,
        "min_clearance": clearance,
        "min_clearance_path": path,
        "path_certified": bool(between_knots),
        "in_goal": in_goal,
        "failed_checks": [name for name, ok in checks.items() if not ok],
    }


def path_clearance(world, model, configurations):
    """The smallest clearance along the vehicle's own path between consecutive configurations, g_k τ(s ζ_k) with
    ζ_k = τ⁻¹(g_k⁻¹ g_{k+1}) and its map τ, at `_scenes.PATH_SAMPLES` per step (the planners' certified path)."""
    g = np.asarray(configurations, float)
    if len(g) < 2:
        return world.min_clearance(g)
    group = SE2 if world.scene.planar else SE3
    return _scenes.path_min_clearance(
        world, group.unchecked.tau(model.vehicle.map), g, segment_twists(group, model.vehicle.map, g), model.h
    )


def record(program, scene, world, planner, cost_at, margin, extra=None):
    """The result record (the result-file contract of docs/results.md, plus the
    planning figures), with the re-checks: every segment re-simulated by the vehicle's integrator,
    clearance re-queried at every knot, the end in the goal region at one of its trims. Success needs a
    plan that passes all three."""
    library, model = planner.library, planner.library.model
    vehicle = model.vehicle
    best = planner.best
    out = {
        "vehicle": vehicle.get_name(),
        "group": vehicle.group.name,
        "map": getattr(vehicle, "map", "exp"),
        "force_rule": "held",
        "solver": f"roadmap-{planner.mode}",
        "iterations": planner.iterations,
        "solve_time_s": planner.elapsed_s,
        "parameters": {**model.parameters(), "library_key": library.key},
        "scene": scene.name,
        "nodes": len(planner.nodes),
        "collision_checks": planner.collision_checks,
        "history": [{"time_s": s, "cost": c, "nodes": n} for s, c, n in planner.history],
        "cost_at_s": cost_at,
        "library": {
            "trims": len(library.trims),
            "primitives": len(library),
            "maneuvers_failed": [list(f[:2]) for f in library.failed],
        },
        "margin": margin,
        "control_names": list(vehicle.control_names),
    }
    if best is None:
        out.update(no_path())
        return {**out, **(extra or {})}
    states = best.states
    checked = recheck(best, world, planner.goal, library, margin, planner.between_knots)
    worst, jump, clearance = checked["resimulation_error"], checked["junction_error"], checked["min_clearance"]
    n = vehicle.group.n
    out.update(
        N=len(states) - 1,
        time=best.times,
        configurations=states[:, : n * n].reshape(-1, n, n),
        velocities=states[:, n * n : n * n + vehicle.group.dim],
        controls=best.controls,
        cost=best.cost,
        max_constraint_violation=max(worst, jump),
        min_clearance=clearance,
        min_clearance_path=checked["min_clearance_path"],
        path_certified=checked["path_certified"],
        primitives=best.names(),
        duration_s=best.duration,
        resimulation_error=worst,
        junction_error=jump,
        first_solution_s=planner.history[0][0],
    )
    if states.shape[1] > n * n + vehicle.group.dim:
        out["shape"] = states[:, n * n + vehicle.group.dim :]
    failed = checked["failed_checks"]
    out["success"] = not failed
    out["status"] = "path found" if not failed else f"path fails its re-check: {', '.join(failed)}"
    return {**out, **(extra or {})}


def refine(program, options, planner, world, result):
    """With ``--refine N``: the best path refined by DMOC (`dgmc_drake.planning.path_optimization.refine_plan`) with
    the same clearance margin along its whole path (`BETWEEN_KNOTS` samples per segment), recorded
    under "refined" (cost in the library's units, solver figures, clearance at the knots and between them
    along the τ-curves, re-sampled: "clear_between_knots" says whether the curve keeps the margin, and the
    trajectory).
    A failed refinement is reported there; the roadmap's path stands either way."""
    if not options.refine or planner.best is None:
        return None
    from dgmc_drake.planning.path_optimization import refine_plan

    check_options(options)
    print(f"{program}: refining the path with DMOC at N = {options.refine} ({options.solver}) ...", flush=True)
    refined = refine_plan(
        planner.best,
        world,
        N=options.refine,
        margin=options.margin,
        solver=options.solver,
        between_knots=BETWEEN_KNOTS,
    )
    solution, trajectory = refined.solution, refined.solution.trajectory
    between = _scenes.path_min_clearance(
        world, refined.problem.maps, trajectory.g, trajectory.h * trajectory.xi, trajectory.h
    )
    result["refined"] = {
        "success": solution.success,
        "status": solution.status,
        "iterations": solution.iterations,
        "solve_time_s": solution.solve_time_s,
        "N": options.refine,
        "cost": refined.cost,
        "cost_ratio": refined.cost / planner.best.cost,
        "duration_s": trajectory.duration,
        "min_clearance": refined.min_clearance,
        "min_clearance_between_knots": between,
        "clear_between_knots": between >= options.margin - 1e-6,
        "max_constraint_violation": solution.max_constraint_violation,
        "time": trajectory.time,
        "configurations": trajectory.g,
        "velocities": trajectory.xi,
        "controls": trajectory.controls,
    }
    print(
        f"{program}: refined: {'ok' if solution.success else 'FAILED'} ({solution.status}), cost {refined.cost:.5g} "
        f"= {refined.cost / planner.best.cost:.2f} × the path's, {trajectory.duration:.1f} s of motion, "
        f"{solution.iterations} iterations in {solution.solve_time_s:.1f} s; "
        f"clearance {refined.min_clearance:.3f} m at the knots, {between:.3f} m between"
    )
    if between < options.margin - 1e-6:
        print(f"{program}: the refined curve comes within {between:.3f} m of an obstacle between its knots", flush=True)
    return refined


def show(options, scene, world, planner, path):
    """The scene, the roadmap's edges (orange), the best path (blue) and the vehicle's animated visual model."""
    if not (options.meshcat or options.html):
        return
    from dgmc_drake.viz.meshcat_draw import publish, start_meshcat
    from dgmc_drake.viz.scene_draw import draw_roadmap, draw_scene, draw_tube, replay_vehicle

    meshcat = start_meshcat()
    draw_scene(meshcat, scene)
    draw_roadmap(meshcat, f"{path}/roadmap", planner, scene.planar, scene.plane_height)
    if planner.best is not None:
        best = planner.best
        size = float(np.max(scene.upper - scene.lower)) if scene.lower is not None else 10.0
        draw_tube(meshcat, f"{path}/path", best.configurations, scene.planar, scene.plane_height, radius=0.004 * size)
        replay_vehicle(
            meshcat,
            f"{path}/vehicle",
            planner.library.model.vehicle,
            best.configurations,
            best.times,
            world.vehicle_geometry,
            scene.vehicle_color,
            scene.planar,
            scene.plane_height,
            scene=scene,
            states=best.states,
            controls=best.controls,
        )
    publish(meshcat, options.html, options.meshcat)


def summary(program, result):
    if result["cost"] is None:
        print(
            f"{program}: no path ({result['nodes']} nodes, {result['iterations']} iterations, "
            f"{result['solve_time_s']:.1f} s)"
        )
        return
    at = ", ".join(f"{k} s: {'-' if v is None else f'{v:.5g}'}" for k, v in result["cost_at_s"].items())
    print(
        f"{program}: cost {result['cost']:.5g}, {result['duration_s']:.1f} s of motion in "
        f"{len(result['primitives'])} primitives; "
        f"first path after {result['first_solution_s']:.2f} s; best cost at {at}; {result['nodes']} nodes; "
        f"min clearance {result['min_clearance']:.3f} m; re-simulation {result['resimulation_error']:.1e}"
    )
