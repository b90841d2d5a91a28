"""Two vehicles search for a target that moves north with uncertain dynamics (thesis Sec. 4.5.3,
Fig. 4.9–4.10).

    dgmc run target-search [--vehicles 2] [--particles 30] [--sensor-radius 4] [--horizon 80]
                           [--time-budget 10] [--seed S] [--margin 0.05] [--out F.json] [--html F.html] [--meshcat]
    dgmc bench target-search [--seeds 20] [--budgets 1,5,10] [--out F.json] [--quick]

The target's possible motions are ``--particles`` Monte-Carlo trajectories (`northward_particles`: from
``--target-start`` north at 0.5 ± 0.1 m/s, wandering sideways, sliding round the obstacles; seeded by
``--particle-seed``). The point-mass vehicles (`PointMassModel`, 1 m/s) start at rest in the lower left,
each with a circular field of view of ``--sensor-radius``. `TargetSearchPlanner` grows an RRT of joint
nodes carrying one constant-velocity Kalman filter per particle trajectory; the result is the joint
path with the highest probability of detection (the fraction of particle trajectories some vehicle
sees), and the earliest such. The result file adds per-vehicle trajectories ("vehicles"), the detection
probability and time, the expected filter spread at the end, and the particles. The benchmark reports
the median probability of detection and time at each budget over seeds.
"""

import time

import numpy as np

from dgmc_drake.planning.coverage import footprints
from dgmc_drake.planning.search import TargetSearchPlanner, northward_particles
from dgmc_drake.programs import _planning
from dgmc_drake.programs._options import MAX_COUNT, bounded_int, count, finite_float, nonnegative_int, positive_float

SUMMARY = (
    "several vehicles search for a target with uncertain motion: particles, Kalman filters, joint RRT (Fig. 4.9–4.10)"
)
COMMON_OPTIONS = ("seed", "out", "html", "meshcat")


def add_arguments(parser):
    parser.add_argument(
        "--scene", default="coverage", help="built-in scene name or a scene YAML path (default coverage)"
    )
    parser.add_argument("--vehicles", type=count, default=2, help="number of vehicles (default 2)")
    parser.add_argument(
        "--particles",
        type=bounded_int(1, MAX_COUNT, "an empty particle set has nothing to find"),
        default=30,
        help="particle trajectories of the target (default 30)",
    )
    parser.add_argument(
        "--particle-seed", type=nonnegative_int, default=0, help="seed of the particle trajectories (default 0)"
    )
    parser.add_argument(
        "--target-start",
        type=finite_float,
        nargs=2,
        default=(17.0, 1.0),
        metavar=("X", "Y"),
        help="where the target starts, m (default 17 1)",
    )
    parser.add_argument("--sensor-radius", type=positive_float, default=4.0, help="field-of-view radius, m (default 4)")
    parser.add_argument("--horizon", type=positive_float, default=80.0, help="time horizon, s (default 80)")
    _planning.add_bench_arguments(parser)
    _planning.add_planning_arguments(parser, time_budget=10.0, margin=0.05)


def _setup(options):
    scene, world, library, start = _planning.planar_point_mass("target-search", options)
    model = library.model
    particles = northward_particles(
        footprints(scene),
        options.target_start,
        count=options.particles,
        duration=options.horizon,
        bounds=(scene.lower, scene.upper),
        seed=options.particle_seed,
    )
    first = model.position(start)
    starts = [model.element(first + np.array([2.0 * k, 0.0])) for k in range(options.vehicles)]
    return scene, world, library, starts, particles


def _planner(library, world, starts, particles, options, seed):
    return TargetSearchPlanner(
        library,
        world,
        starts,
        particles,
        sensor_radius=options.sensor_radius,
        horizon=options.horizon,
        seed=seed,
        margin=options.margin,
    )


def run(options):
    _planning.check_options(options)
    scene, world, library, starts, particles = _setup(options)
    planner = _planner(library, world, starts, particles, options, options.seed)
    best = planner.run(
        time_budget=options.time_budget, max_iterations=options.max_iterations, max_nodes=options.max_nodes
    )
    plans = planner.plans()
    model, vehicle = library.model, library.model.vehicle
    n = vehicle.group.n
    vehicles, checks = [], []
    for plan in plans:
        states = plan.states if plan.segments else library.trims["rest"].state[None]
        worst, jump = plan.resimulation_error() if plan.segments else (0.0, 0.0)
        g = model.configuration(states)
        clearance = world.min_clearance(g)
        path = _planning.path_clearance(world, model, g)
        vehicles.append(
            {
                "time": model.h * np.arange(len(states)),
                "configurations": g,
                "velocities": states[:, n * n :],
                "controls": plan.controls if plan.segments else np.zeros((0, 2)),
                "primitives": plan.names(),
                "resimulation_error": worst,
                "min_clearance": clearance,
                "min_clearance_path": path,
            }
        )
        checks.append(worst < 1e-6 and jump < 1e-4 and min(clearance, path) >= options.margin - 1e-9)
    spread = float(np.mean(np.sqrt(np.trace(best.covariances, axis1=1, axis2=2))))
    first = vehicles[0]
    result = {
        "vehicle": vehicle.get_name(),
        "group": vehicle.group.name,
        "map": vehicle.map,
        "force_rule": "held",
        "solver": "joint-rrt",
        "iterations": planner.iterations,
        "solve_time_s": planner.elapsed_s,
        "N": len(first["time"]) - 1,
        "time": first["time"],
        "configurations": first["configurations"],
        "velocities": first["velocities"],
        "controls": first["controls"],
        "cost": planner.cost(best),
        "control_names": list(vehicle.control_names),
        "max_constraint_violation": max(v["resimulation_error"] for v in vehicles),
        "min_clearance": min(v["min_clearance"] for v in vehicles),
        "parameters": {**model.parameters(), "library_key": library.key},
        "scene": scene.name,
        "vehicles": vehicles,
        "detection_probability": best.probability,
        "detection_time_s": best.time,
        "detected": best.detected,
        "expected_spread_m": spread,
        "sensor_radius": options.sensor_radius,
        "horizon_s": options.horizon,
        "particles": {"times": particles.times, "positions": particles.positions},
        "nodes": len(planner.nodes),
        "history": [
            {"time_s": s, "probability": p, "detection_time_s": t, "nodes": k} for s, p, t, k in planner.history
        ],
    }
    result["success"] = bool(all(checks) and best.probability > 0)
    result["status"] = "searched" if result["success"] else "a path fails its re-check or nothing was detected"
    print(
        f"target-search: probability of detection {best.probability:.3f} by t = {best.time:.1f} s "
        f"(expected spread {spread:.2f} m), {len(planner.nodes)} joint nodes in {planner.elapsed_s:.1f} s"
    )
    if options.meshcat or options.html:
        from dgmc_drake.viz.meshcat_draw import publish, start_meshcat
        from dgmc_drake.viz.scene_draw import draw_scene, draw_tube, replay_vehicle

        meshcat = start_meshcat()
        draw_scene(meshcat, scene)
        from pydrake.geometry import Rgba

        for j, p in enumerate(particles.positions):
            points = np.column_stack([p, np.full(len(p), scene.plane_height)])
            meshcat.SetLine(f"/target/particle_{j}", np.asfortranarray(points.T), 1.0, Rgba(0.2, 0.75, 0.2, 0.7))
        colours = [(0.1, 0.3, 0.9, 1.0), (0.9, 0.2, 0.1, 1.0), (0.6, 0.1, 0.7, 1.0), (0.9, 0.6, 0.0, 1.0)]
        animation = None
        for k, v in enumerate(vehicles):
            if len(v["configurations"]) > 1:
                colour = colours[k % len(colours)]
                draw_tube(
                    meshcat,
                    f"/vehicles/{k}/path",
                    v["configurations"],
                    True,
                    scene.plane_height,
                    radius=0.15,
                    color=colour,
                )
                animation = replay_vehicle(
                    meshcat,
                    f"/vehicles/{k}/vehicle",
                    vehicle,
                    v["configurations"],
                    v["time"],
                    world.vehicle_geometry,
                    colour,
                    True,
                    scene.plane_height,
                    animation=animation,
                )
        publish(meshcat, options.html, options.meshcat)
    return result


def bench(options):
    """Probability of detection and its time at each budget over seeds (medians)."""
    budgets, seeds = _planning.bench_settings(options)
    scene, world, library, starts, particles = _setup(options)
    rows = []
    for seed in range(seeds):
        planner = _planner(library, world, starts, particles, options, seed)
        began = time.perf_counter()
        planner.run(time_budget=max(budgets))
        at = {
            f"{b:g}": _planning.best_by(planner.history, b, lambda h: {"probability": h[1], "time_s": h[2]})
            for b in budgets
        }
        rows.append({"seed": seed, "at": at, "nodes": len(planner.nodes), "wall_s": time.perf_counter() - began})
        print(f"seed {seed}: {at}", flush=True)
    table = [
        {
            "budget_s": b,
            "median_probability": float(np.median([r["at"][f"{b:g}"]["probability"] for r in rows])),
            "median_time_s": float(np.median([r["at"][f"{b:g}"]["time_s"] for r in rows])),
        }
        for b in budgets
    ]
    for t in table:
        print(
            f"budget {t['budget_s']:g} s: median probability {t['median_probability']:.3f}, "
            f"median time {t['median_time_s']:.1f} s"
        )
    return {"benchmark": "target-search", "budgets_s": budgets, "table": table, "runs": rows}


def plot(record, directory):
    """The median probability of detection and its median time against the time budget."""
    from pathlib import Path

    from dgmc_drake.viz.plots import plot_table

    path = Path(directory) / "target_search_bench.png"
    plot_table(
        record["table"],
        "budget_s",
        [
            ("probability of detection", [("median_probability", "median")]),
            ("time of the best detection [s]", [("median_time_s", "median")]),
        ],
        path,
        title=f"target search: {len(record['runs'])} seeds",
        xlabel="time budget [s]",
    )
    return [str(path)]
