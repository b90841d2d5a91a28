"""Cover as much area as a circular sensor sees within a time horizon (thesis Sec. 4.5.2, Fig. 4.8).

    dgmc run coverage [--sensor-radius 3] [--horizon 100] [--time-budget 10] [--seed S] [--margin 0.05]
                      [--out F.json] [--html F.html] [--meshcat]
    dgmc bench coverage [--seeds 20] [--budgets 1,5,10] [--out F.json] [--quick]

The point mass (`PointMassModel`: rest and 8 headings at 1 m/s) starts at rest at the scene's start;
its sensor sees everything within ``--sensor-radius`` that the obstacles do not hide (exact visibility
for polygonal obstacles, `dgmc_drake.planning.coverage.visible_region`). `CoveragePlanner` grows a tree
whose nodes store the region covered so far and keeps the node with the largest area reached within
``--horizon`` seconds. The result adds the covered area (m²), the coverage rate (area / time), the free
area of the scene, the area history (against planning time), the area along the path (against
mission time, "area_along_path") and the sensor positions; the benchmark reports the median covered
area at each budget over seeds.
"""

import time

import numpy as np

from dgmc_drake.planning.coverage import CoveragePlanner
from dgmc_drake.programs import _planning
from dgmc_drake.programs._options import positive_float

SUMMARY = "cover the most area with a circular, occluded sensor within a time horizon: roadmap (Fig. 4.8)"
COMMON_OPTIONS = ("seed", "out", "html", "meshcat")


def add_arguments(parser):
    parser.add_argument(
        "--scene", default="coverage", help="built-in scene name or a scene YAML path (default coverage)"
    )
    parser.add_argument("--sensor-radius", type=positive_float, default=3.0, help="sensor radius R, m (default 3)")
    parser.add_argument("--horizon", type=positive_float, default=100.0, help="time horizon, s (default 100)")
    _planning.add_bench_arguments(parser)
    _planning.add_planning_arguments(parser, time_budget=10.0, margin=0.05)


def _setup(options):
    return _planning.planar_point_mass("coverage", options)


def _planner(library, world, start, options, seed):
    return CoveragePlanner(
        library,
        world,
        start,
        sensor_radius=options.sensor_radius,
        horizon=options.horizon,
        seed=seed,
        margin=options.margin,
    )


def run(options):
    _planning.check_options(options)
    scene, world, library, start = _setup(options)
    planner = _planner(library, world, start, options, options.seed)
    planner.run(time_budget=options.time_budget, max_nodes=options.max_nodes, max_iterations=options.max_iterations)
    plan = planner.plan()
    vehicle = library.model.vehicle
    n = vehicle.group.n
    states = plan.states if plan.segments else library.trims["rest"].state[None]
    worst, jump = plan.resimulation_error() if plan.segments else (0.0, 0.0)
    configurations = library.model.configuration(states)
    clearance = world.min_clearance(configurations)
    path = _planning.path_clearance(world, library.model, configurations)
    area = planner.best_area
    duration = plan.duration if plan.segments else 0.0
    result = {
        "vehicle": vehicle.get_name(),
        "group": vehicle.group.name,
        "map": vehicle.map,
        "force_rule": "held",
        "solver": "coverage-roadmap",
        "iterations": planner.iterations,
        "solve_time_s": planner.elapsed_s,
        "N": len(states) - 1,
        "time": library.model.h * np.arange(len(states)),
        "configurations": states[:, : n * n].reshape(-1, n, n),
        "velocities": states[:, n * n :],
        "controls": plan.controls if plan.segments else np.zeros((0, 2)),
        "cost": -area,
        "control_names": list(vehicle.control_names),
        "max_constraint_violation": max(worst, jump),
        "min_clearance": clearance,
        "min_clearance_path": path,
        "parameters": {**library.model.parameters(), "library_key": library.key},
        "scene": scene.name,
        "covered_area": area,
        "free_area": planner.free_area,
        "coverage_rate": area / duration if duration else 0.0,
        "duration_s": duration,
        "sensor_radius": options.sensor_radius,
        "horizon_s": options.horizon,
        "sensor_positions": planner.plan_views(plan),
        "nodes": len(planner.nodes),
        "history": [{"time_s": s, "area": a, "nodes": k} for s, a, k in planner.history],
        "area_along_path": dict(zip(("time_s", "area"), planner.area_along(plan))),
        "primitives": plan.names(),
        "resimulation_error": worst,
        "margin": options.margin,
    }
    ok = (
        worst < 1e-6
        and jump < 1e-4
        and min(clearance, path) >= options.margin - 1e-9
        and duration <= options.horizon + 1e-9
    )
    result["success"] = bool(ok and area > 0)
    result["status"] = "covered" if result["success"] else "path fails its re-check"
    print(
        f"coverage: {area:.1f} m² of {planner.free_area:.0f} m² free in {duration:.1f} s "
        f"(horizon {options.horizon:g} s), "
        f"{len(planner.nodes)} nodes in {planner.elapsed_s:.1f} s; min clearance {clearance:.3f} m"
    )
    if options.meshcat or options.html:
        from dgmc_drake.viz.meshcat_draw import publish, start_meshcat
        from dgmc_drake.viz.scene_draw import draw_region, draw_scene, draw_tube, replay_vehicle

        meshcat = start_meshcat()
        draw_scene(meshcat, scene)
        draw_region(meshcat, "/coverage/covered", planner.best_covered)
        if plan.segments:
            draw_tube(meshcat, "/coverage/path", plan.configurations, True, scene.plane_height, radius=0.12)
            replay_vehicle(
                meshcat,
                "/coverage/vehicle",
                vehicle,
                plan.configurations,
                plan.times,
                world.vehicle_geometry,
                scene.vehicle_color,
                True,
                scene.plane_height,
                scene=scene,
            )
        publish(meshcat, options.html, options.meshcat)
    return result


def bench(options):
    """Covered area at each budget over seeds (median, quartiles)."""
    budgets, seeds = _planning.bench_settings(options)
    scene, world, library, start = _setup(options)
    rows, free_area = [], None
    for seed in range(seeds):
        planner = _planner(library, world, start, options, seed)
        free_area = planner.free_area
        began = time.perf_counter()
        planner.run(time_budget=max(budgets))
        at = {f"{b:g}": _planning.best_by(planner.history, b) for b in budgets}
        rows.append({"seed": seed, "area": at, "nodes": len(planner.nodes), "wall_s": time.perf_counter() - began})
        print(f"seed {seed}: {at}", flush=True)
    table = [
        {
            "budget_s": b,
            "median_area": float(np.median([r["area"][f"{b:g}"] for r in rows])),
            "p25_area": float(np.percentile([r["area"][f"{b:g}"] for r in rows], 25)),
            "p75_area": float(np.percentile([r["area"][f"{b:g}"] for r in rows], 75)),
        }
        for b in budgets
    ]
    for t in table:
        print(
            f"budget {t['budget_s']:g} s: median {t['median_area']:.1f} m² ({t['p25_area']:.1f}, {t['p75_area']:.1f})"
        )
    return {"benchmark": "coverage", "budgets_s": budgets, "table": table, "runs": rows, "free_area": free_area}


def plot(record, directory):
    """The covered area (median and quartiles over seeds) against the time budget."""
    from pathlib import Path

    from dgmc_drake.viz.plots import plot_table

    path = Path(directory) / "coverage_bench.png"
    plot_table(
        record["table"],
        "budget_s",
        [("covered area [m²]", [("median_area", "p25_area", "p75_area", "median (quartiles)")])],
        path,
        title=f"coverage: {len(record['runs'])} seeds, {record['free_area']:.0f} m² free",
        xlabel="time budget [s]",
    )
    return [str(path)]
