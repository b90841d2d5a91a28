"""The helicopter with uncertain dynamics, localising from beacons, trades path length for a lower
chance of hitting the terrain (thesis Sec. 4.6, Fig. 4.11–4.12).

    dgmc run helicopter-uncertainty [--scene beacons] [--time-budget 20] [--seed S] [--risk-weight 50]
                                    [--mc-runs 1000] [--force-sigma 0.7 0.7 0.35] [--kp 1] [--kd 1.6]
                                    [--margin 0.3] [--out F.json] [--html F.html] [--meshcat]
    dgmc bench helicopter-uncertainty [--seeds 10] [--time-budget 20] [--mc-runs 1000] [--out F.json] [--quick]

The helicopter (`HelicopterModel`, its shipped primitive library) flies from the scene's start hover to
a hover within 3 m of its goal (height 1–7 m). External forces w ~ N(0, diag(--force-sigma)²) per unit
mass disturb it at every step; it has no GPS and measures its position from the scene's beacons; a
tracking law (gains --kp, --kd) follows the planned path on the estimate of a Kalman filter
(`dgmc_drake.planning.uncertainty`: the linearised translational closed loop, its LQG covariance
propagated along every path and carried in the roadmap's nodes).

Two plans from the same seed and budget: the shortest (`Planner`, objective "length") and the
risk-aware one (`RiskPlanner`: length + --risk-weight × the union bound of the per-knot terrain contact
probabilities 1 − Φ(d/σ_n)). The risk-aware planner is a sampling planner too; when its own best path is
worse by its objective than the shortest path, the shortest path is its answer (both reports then
coincide, and "risk_aware.from" says "shortest").

Each path is then flown --mc-runs times by the Monte-Carlo simulation of the disturbed closed loop
(`monte_carlo`: sampled forces and beacon measurements, each run's own filter, the same tracking law; contact
when a vertex of the vehicle lies below the heightmap). The truth is the full helicopter integrator, disturbed
by the sampled forces and closed round a tracking controller (the tracking law's commanded acceleration, a
geometric attitude loop, the exact inverse of the rotor's control map, the path's controls fed forward:
`dgmc_drake.vehicles.helicopter_control`); the same runs with the same random numbers are repeated on the
linear translational model the covariance is propagated with, so the linear model's fidelity is visible beside
it. The result (the result-file contract of docs/results.md, the risk-aware path's trajectory) adds, for both
paths: length (m), duration, the predicted collision probability (the largest knot's and the union bound, both
on the cautious bounding-ball clearance), the largest position standard deviation, the Monte-Carlo collision
probability with its 95 % Wilson interval and the number of runs (``mc_probability``, ``mc_interval``,
``mc_collisions``, ``mc_runs``, ``mc_time_s``: the helicopter's; ``mc_probability_translational``,
``mc_interval_translational``, ``mc_collisions_translational``, ``mc_time_translational_s``: the translational
model's), and the re-checks (re-simulation by the helicopter's integrator, SceneGraph clearance ≥ --margin at
every knot, the end hovering in the goal region). Success needs both paths to pass the re-checks.

The benchmark runs both planners and the Monte Carlo over seeds and reports the median lengths, the
median Monte-Carlo collision probabilities (the helicopter's and the translational model's) and the
median length ratio.
"""

import time

import numpy as np

from dgmc_drake.planning import HelicopterModel, uncertainty
from dgmc_drake.planning.roadmap import GoalRegion, Planner
from dgmc_drake.programs import _planning, _scenes
from dgmc_drake.programs._options import count, nonnegative_float, positive_float

SUMMARY = (
    "the helicopter localising from beacons: covariance along paths, risk-aware vs shortest path, "
    "Monte-Carlo check (Fig. 4.11–4.12)"
)
COMMON_OPTIONS = ("seed", "out", "html", "meshcat")
GOAL_RADIUS = 3.0
GOAL_HEIGHT = (1.0, 7.0)
CONNECT_RADIUS = 25.0
"""As in helicopter-urban: goal connections only from nodes near the goal."""
QUICK = {"max_iterations": 60, "mc_runs": 100, "seeds": 2}
"""The quick benchmark (for tests): two seeds, 60 iterations per planner, 100 Monte-Carlo runs."""


def add_arguments(parser):
    parser.add_argument(
        "--scene", default="beacons", help="built-in scene name or a scene YAML path with beacons (default beacons)"
    )
    parser.add_argument(
        "--risk-weight",
        type=nonnegative_float,
        default=50.0,
        help="w: metres of path the risk-aware planner pays per unit of collision probability (default 50)",
    )
    parser.add_argument("--mc-runs", type=count, default=1000, help="Monte-Carlo runs per path (default 1000)")
    parser.add_argument(
        "--force-sigma",
        type=nonnegative_float,
        nargs=3,
        default=uncertainty.UncertaintyModel.force_sigma,
        metavar=("SX", "SY", "SZ"),
        help="standard deviations of the external force per unit mass, m/s² (default 0.7 0.7 0.35)",
    )
    parser.add_argument("--kp", type=positive_float, default=1.0, help="tracking law's position gain, 1/s² (default 1)")
    parser.add_argument(
        "--kd", type=positive_float, default=1.6, help="tracking law's velocity gain, 1/s (default 1.6)"
    )
    parser.add_argument("--seeds", type=count, default=10, help="bench: seeds (default 10)")
    _planning.add_planning_arguments(parser, time_budget=20.0, margin=0.3)


def _check(options):
    _planning.check_options(options)


def setup(options):
    """Everything both planners share: (scene, world, library, start pose, goal, uncertainty model,
    risk map, terrain parameters, vehicle vertices)."""
    _check(options)
    scene, world = _scenes.load_world("helicopter-uncertainty", options.scene)
    if scene.planar or scene.start is None or scene.goal is None:
        raise ValueError(f"scene {scene.name!r} must be 3-D with start and goal states for the helicopter")
    if not scene.beacons:
        raise ValueError(
            f"scene {scene.name!r} has no beacons: the helicopter has nothing to localise from (add a 'beacons' list)"
        )
    terrains = [o for o in scene.colliding if o.shape.type == "heightmap"]
    if not terrains:
        raise ValueError(f"scene {scene.name!r} has no heightmap terrain for the collision risk")
    # the risk map and the Monte Carlo know one terrain surface: other colliding obstacles would be
    # avoided by the planner but missing from every risk figure
    others = [o.name for o in scene.colliding if o is not terrains[0]]
    if others:
        raise ValueError(
            f"scene {scene.name!r}: the collision risk covers one heightmap terrain only; "
            f"its colliding obstacles {others} would be left out (mark them collide: false)"
        )
    model = HelicopterModel()
    library = _planning.library("helicopter-uncertainty", model, options)
    start = scene.start.configuration
    start_pose = model.element(start[:3, 3], float(np.arctan2(start[1, 0], start[0, 0])))
    goal = GoalRegion(scene.goal.configuration[:3, 3], GOAL_RADIUS, ("hover",), height=GOAL_HEIGHT)
    um = uncertainty.UncertaintyModel(h=model.h, force_sigma=tuple(options.force_sigma), kp=options.kp, kd=options.kd)
    began = time.perf_counter()
    risk_map = uncertainty.RiskMap(scene, uncertainty.vehicle_radius(world.vehicle_geometry))
    print(
        f"helicopter-uncertainty: terrain distance field {risk_map.distance.shape} "
        f"in {time.perf_counter() - began:.1f} s; "
        f"{len(scene.beacons)} beacons"
    )
    return {
        "scene": scene,
        "world": world,
        "library": library,
        "start": start_pose,
        "goal": goal,
        "model": um,
        "risk_map": risk_map,
        "terrain": terrains[0].shape.params,
        "vertices": uncertainty.vehicle_vertices(world.vehicle_geometry),
    }


def plan_both(context, options, seed):
    """(shortest planner, risk-aware planner, risk-aware plan, its origin)."""
    common = dict(mode=options.mode, seed=seed, margin=options.margin, connect_radius=CONNECT_RADIUS)
    library, world, start, goal = context["library"], context["world"], context["start"], context["goal"]
    shortest = Planner(library, world, start, goal, objective="length", **common)
    shortest.run(time_budget=options.time_budget, max_nodes=options.max_nodes, max_iterations=options.max_iterations)
    risky = uncertainty.RiskPlanner(
        library,
        world,
        start,
        goal,
        uncertainty=context["model"],
        beacons=context["scene"].beacons,
        risk_map=context["risk_map"],
        risk_weight=options.risk_weight,
        **common,
    )
    risky.run(time_budget=options.time_budget, max_nodes=options.max_nodes, max_iterations=options.max_iterations)
    chosen, origin = risky.best, "risk-aware"
    if shortest.best is not None:
        fallback = _evaluate(context, shortest.best)
        fallback_cost = fallback["length_m"] + options.risk_weight * fallback["predicted_union_bound"]
        if chosen is None or fallback_cost < chosen.cost:
            chosen, origin = shortest.best, "shortest"
    return shortest, risky, chosen, origin


def _evaluate(context, plan):
    g = plan.configurations
    positions = g[:, :3, 3]
    u = uncertainty.path_uncertainty(context["model"], context["scene"].beacons, context["risk_map"], g)
    return {
        "length_m": float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()),
        "duration_s": plan.duration,
        "predicted_max_knot": u["risk_max"],
        "predicted_union_bound": u["risk_sum"],
        "max_position_std_m": float(u["position_std"].max()),
        "position_std_m": u["position_std"],
    }


def fly(context, plan, options, seed, label):
    """The path's figures (`_evaluate`) and its Monte-Carlo check."""
    figures = _evaluate(context, plan)
    common = (
        context["model"],
        context["scene"].beacons,
        plan.configurations,
        context["terrain"],
        context["vertices"],
        options.mc_runs,
    )
    n = context["library"].model.vehicle.group.n
    began = time.perf_counter()
    mc = uncertainty.monte_carlo(
        *common,
        seed=seed,
        dynamics="helicopter",
        vehicle=context["library"].model.vehicle,
        velocities=plan.states[:, n * n : n * n + 6],
        controls=plan.controls,
    )
    middle = time.perf_counter()
    linear = uncertainty.monte_carlo(*common, seed=seed, dynamics="translational")
    figures.update(
        mc_runs=mc.runs,
        mc_collisions=mc.collisions,
        mc_probability=mc.probability,
        mc_interval=list(mc.interval),
        mc_time_s=middle - began,
        mc_collisions_translational=linear.collisions,
        mc_probability_translational=linear.probability,
        mc_interval_translational=list(linear.interval),
        mc_time_translational_s=time.perf_counter() - middle,
    )
    print(
        f"  {label}: {figures['length_m']:.1f} m, {figures['duration_s']:.1f} s; "
        f"position std up to {figures['max_position_std_m']:.2f} m; "
        f"predicted collision probability {figures['predicted_max_knot']:.3f} … {figures['predicted_union_bound']:.3f} "
        "(largest knot … union bound); "
        f"Monte Carlo (helicopter) {mc.probability:.3f} [{mc.interval[0]:.3f}, {mc.interval[1]:.3f}] "
        f"({mc.collisions}/{mc.runs} runs, {figures['mc_time_s']:.1f} s), translational model {linear.probability:.3f}",
        flush=True,
    )
    return figures


def run(options):
    context = setup(options)
    print(
        f"helicopter-uncertainty: planning the shortest and the risk-aware path, {options.time_budget:g} s each ...",
        flush=True,
    )
    shortest, risky, chosen, origin = plan_both(context, options, options.seed)
    library, scene = context["library"], context["scene"]
    vehicle = library.model.vehicle
    out = {
        "vehicle": vehicle.get_name(),
        "group": vehicle.group.name,
        "map": vehicle.map,
        "force_rule": "held",
        "solver": f"roadmap-{options.mode}+risk",
        "iterations": shortest.iterations + risky.iterations,
        "solve_time_s": shortest.elapsed_s + risky.elapsed_s,
        "scene": scene.name,
        "margin": options.margin,
        "parameters": {**library.model.parameters(), "library_key": library.key},
        "uncertainty": {
            "force_sigma": list(context["model"].force_sigma),
            "kp": options.kp,
            "kd": options.kd,
            "initial_sigma": list(context["model"].initial_sigma),
            "risk_weight": options.risk_weight,
            "beacons": [
                {"position": b.position, "range": b.range, "noise": b.noise, "noise_slope": b.noise_slope}
                for b in scene.beacons
            ],
        },
        "nodes": {"shortest": len(shortest.nodes), "risk_aware": len(risky.nodes)},
        "control_names": list(vehicle.control_names),
    }
    if shortest.best is None or chosen is None:
        out.update(_planning.no_path())
        print("helicopter-uncertainty: no path found")
        return out
    paths = {}
    for label, plan, seed in (
        ("shortest", shortest.best, 2 * options.seed + 1),
        ("risk_aware", chosen, 2 * options.seed + 2),
    ):
        figures = fly(context, plan, options, seed, label)
        figures.update(_planning.recheck(plan, context["world"], context["goal"], context["library"], options.margin))
        n = vehicle.group.n
        states = plan.states
        figures.update(
            primitives=plan.names(),
            time=plan.times,
            configurations=states[:, : n * n].reshape(-1, n, n),
            velocities=states[:, n * n : n * n + 6],
            controls=plan.controls,
        )
        paths[label] = figures
    paths["risk_aware"]["from"] = origin
    best = paths["risk_aware"]
    failed = [f"{label}: {', '.join(p['failed_checks'])}" for label, p in paths.items() if p["failed_checks"]]
    out.update(
        N=len(best["time"]) - 1,
        time=best["time"],
        configurations=best["configurations"],
        velocities=best["velocities"],
        controls=best["controls"],
        cost=best["length_m"] + options.risk_weight * best["predicted_union_bound"],
        max_constraint_violation=max(p["resimulation_error"] for p in paths.values()),
        min_clearance=min(p["min_clearance"] for p in paths.values()),
        paths=paths,
        length_ratio=best["length_m"] / paths["shortest"]["length_m"],
        success=not failed,
        status="both paths found and re-checked" if not failed else "a path fails its re-check: " + "; ".join(failed),
    )
    s = paths["shortest"]
    print(
        f"helicopter-uncertainty: risk-aware path ({origin}) {best['length_m']:.1f} m "
        f"= {out['length_ratio']:.2f} × the shortest; "
        f"Monte-Carlo collision probability {best['mc_probability']:.3f} against {s['mc_probability']:.3f}"
    )
    if options.meshcat or options.html:
        _show(options, context, paths)
    return out


def _show(options, context, paths):
    """Terrain, beacons (spheres with their range as a faint shell), both paths (shortest red, risk-aware
    blue) and their covariance tubes (radius: the largest position standard deviation at each knot)."""
    from pydrake.geometry import Rgba, Sphere
    from pydrake.math import RigidTransform

    from dgmc_drake.viz.meshcat_draw import publish, start_meshcat
    from dgmc_drake.viz.scene_draw import draw_scene, draw_tube, draw_varying_tube, replay_vehicle

    scene, world = context["scene"], context["world"]
    meshcat = start_meshcat()
    draw_scene(meshcat, scene)
    for k, b in enumerate(scene.beacons):
        meshcat.SetObject(f"/beacons/{k}/beacon", Sphere(0.5), Rgba(1.0, 0.85, 0.0, 1.0))
        meshcat.SetTransform(f"/beacons/{k}/beacon", RigidTransform(b.position))
        meshcat.SetObject(f"/beacons/{k}/range", Sphere(b.range), Rgba(1.0, 0.85, 0.0, 0.08))
        meshcat.SetTransform(f"/beacons/{k}/range", RigidTransform(b.position))
    colours = {"shortest": (0.85, 0.15, 0.1), "risk_aware": (0.1, 0.3, 0.9)}
    for label, p in paths.items():
        g = np.asarray(p["configurations"])
        draw_tube(meshcat, f"/paths/{label}/path", g, radius=0.08, color=(*colours[label], 1.0))
        draw_varying_tube(
            meshcat, f"/paths/{label}/covariance", g[:, :3, 3], p["position_std_m"], (*colours[label], 0.25)
        )
    best = paths["risk_aware"]
    replay_vehicle(
        meshcat,
        "/helicopter/vehicle",
        context["library"].model.vehicle,
        best["configurations"],
        best["time"],
        world.vehicle_geometry,
        scene.vehicle_color,
        scene=scene,
    )
    publish(meshcat, options.html, options.meshcat)


def bench(options):
    """Both paths over seeds: median lengths and Monte-Carlo collision probabilities, and their ratios."""
    if options.quick:
        options.max_iterations, options.mc_runs, options.seeds = (
            QUICK["max_iterations"],
            QUICK["mc_runs"],
            QUICK["seeds"],
        )
    context = setup(options)
    rows = []
    for seed in range(options.seeds):
        began = time.perf_counter()
        shortest, risky, chosen, origin = plan_both(context, options, seed)
        if shortest.best is None or chosen is None:
            rows.append({"seed": seed, "found": False})
            print(f"seed {seed}: no path", flush=True)
            continue
        print(f"seed {seed}:", flush=True)
        s = fly(context, shortest.best, options, 2 * seed + 1, "shortest")
        r = fly(context, chosen, options, 2 * seed + 2, "risk_aware")
        keys = (
            "length_m",
            "predicted_max_knot",
            "predicted_union_bound",
            "mc_probability",
            "mc_interval",
            "max_position_std_m",
            "mc_probability_translational",
            "mc_time_s",
            "mc_time_translational_s",
        )
        rows.append(
            {
                "seed": seed,
                "found": True,
                "from": origin,
                "wall_s": time.perf_counter() - began,
                "shortest": {k: s[k] for k in keys},
                "risk_aware": {k: r[k] for k in keys},
            }
        )
    found = [r for r in rows if r["found"]]
    table = {}
    if found:
        for label in ("shortest", "risk_aware"):
            table[label] = {
                f"median_{k}": float(np.median([r[label][k] for r in found]))
                for k in (
                    "length_m",
                    "predicted_max_knot",
                    "predicted_union_bound",
                    "mc_probability",
                    "mc_probability_translational",
                )
            }
        table["median_length_ratio"] = float(
            np.median([r["risk_aware"]["length_m"] / r["shortest"]["length_m"] for r in found])
        )
        table["risk_aware_from_own_search"] = sum(r["from"] == "risk-aware" for r in found)
        for label in ("shortest", "risk_aware"):
            t = table[label]
            print(
                f"{label}: median {t['median_length_m']:.1f} m, predicted {t['median_predicted_max_knot']:.3f} … "
                f"{t['median_predicted_union_bound']:.3f}, Monte Carlo {t['median_mc_probability']:.3f} "
                f"(translational model {t['median_mc_probability_translational']:.3f})"
            )
        print(
            f"median length ratio {table['median_length_ratio']:.2f}; the risk-aware planner's own path in "
            f"{table['risk_aware_from_own_search']} of {len(found)} seeds"
        )
    return {
        "benchmark": "helicopter-uncertainty",
        "quick": bool(options.quick),
        "seeds": options.seeds,
        "time_budget_s": options.time_budget,
        "max_iterations": options.max_iterations,
        "mc_runs": options.mc_runs,
        "risk_weight": options.risk_weight,
        "force_sigma": list(options.force_sigma),
        "found": len(found),
        "table": table,
        "runs": rows,
    }
