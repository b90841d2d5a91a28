"""Reach a goal that moves on a known trajectory, in minimum time (thesis Sec. 4.5.1, Fig. 4.7).

    dgmc run moving-goal [--time-budget 10] [--seed S] [--margin 0.05] [--radius 0.5]
                         [--out F.json] [--html F.html] [--meshcat]
    dgmc bench moving-goal [--seeds 20] [--budgets 1,5,10] [--out F.json] [--quick]

The scene's display-only ``target`` follows its waypoints (y(t), linear in between); the point mass
(`PointMassModel`, rest and 8 headings at 1 m/s) starts at rest and must come within ``--radius`` of
y(t) at some time t_f ≤ the last waypoint's time. `InterceptPlanner` (`dgmc_drake.planning.tasks`) grows
the roadmap with the time objective and connects nodes to the goal's track at the earliest reachable
stage. The result adds the arrival time t_f (the cost), the miss at t_f re-computed from the path's own
last knot, and the t_f history; the benchmark reports how the best t_f improves with computation over
seeds (median t_f at each budget).
"""

import time

import numpy as np

from dgmc_drake.planning import PointMassModel
from dgmc_drake.planning.tasks import InterceptPlanner, MovingGoal
from dgmc_drake.programs import _planning, _scenes
from dgmc_drake.programs._options import positive_float

SUMMARY = "reach a goal moving on a known trajectory in minimum time: roadmap with intercepts (Fig. 4.7)"
COMMON_OPTIONS = ("seed", "out", "html", "meshcat")


def add_arguments(parser):
    parser.add_argument(
        "--scene", default="moving-goal", help="built-in scene name or a scene YAML path (default moving-goal)"
    )
    parser.add_argument(
        "--target", default="target", help="the scene obstacle whose waypoints the goal follows (default target)"
    )
    parser.add_argument(
        "--radius", type=positive_float, default=0.5, help="how near the goal counts as reaching it, m (default 0.5)"
    )
    _planning.add_bench_arguments(parser)
    _planning.add_planning_arguments(parser, time_budget=10.0, margin=0.05)


def _setup(options):
    _planning.check_options(options)
    scene, world = _scenes.load_world("moving-goal", options.scene)
    if not scene.planar or scene.start is None:
        raise ValueError(f"scene {scene.name!r} must be planar with a start state")
    try:
        obstacle = scene.obstacle(options.target)
    except KeyError as error:
        raise ValueError(str(error).strip("'\"")) from None
    goal = MovingGoal.from_obstacle(obstacle, options.radius)
    model = PointMassModel()
    library = _planning.library("moving-goal", model, options)
    start = model.element(scene.start.configuration[:2, 2])
    return scene, world, goal, library, start


def _planner(library, world, start, goal, options, seed):
    return InterceptPlanner(library, world, start, goal, mode=options.mode, seed=seed, margin=options.margin)


def run(options):
    _planning.check_options(options)
    scene, world, goal, library, start = _setup(options)
    planner = _planner(library, world, start, goal, options, options.seed)

    def improved(p):
        print(f"  {p.elapsed_s:6.2f} s: t_f = {p.best.cost:.2f} s ({len(p.nodes)} nodes)", flush=True)

    _planning.run(planner, options, improved)
    at = _planning.checkpoint_costs(planner.history, options.time_budget)
    result = _planning.record("moving-goal", scene, world, planner, at, options.margin, {"goal_radius": options.radius})
    if planner.best is not None:
        t_f, miss = planner.arrival(planner.best)
        result["arrival_time_s"], result["arrival_miss"] = t_f, miss
        # the goal check here is the meeting at t_f, not a static region
        checks_ok = (
            result["resimulation_error"] < 1e-6
            and result["junction_error"] < 1e-4
            and result["min_clearance"] >= options.margin - 1e-9
        )
        met = miss <= options.radius + 1e-9 and t_f <= planner.horizon + 1e-9 and abs(t_f - planner.best.cost) < 1e-9
        result["success"] = bool(checks_ok and met)
        result["status"] = "intercepted" if result["success"] else "path fails its re-check"
        print(
            f"moving-goal: t_f = {t_f:.2f} s (miss {miss:.3f} m ≤ {options.radius:g}); "
            f"first after {result['first_solution_s']:.2f} s; "
            f"{result['nodes']} nodes; min clearance {result['min_clearance']:.3f} m"
        )
    else:
        print(f"moving-goal: no intercept ({result['nodes']} nodes, {result['iterations']} iterations)")
    _planning.show(options, scene, world, planner, "/vehicle")
    return result


def bench(options):
    """Best t_f at each budget over seeds, side by side (median, quartiles, success)."""
    budgets, seeds = _planning.bench_settings(options)
    scene, world, goal, library, start = _setup(options)
    rows = []
    for seed in range(seeds):
        planner = _planner(library, world, start, goal, options, seed)
        began = time.perf_counter()
        planner.run(time_budget=max(budgets))
        row = {
            "seed": seed,
            "first_s": planner.history[0][0] if planner.history else None,
            "t_f": {f"{b:g}": _planning.best_by(planner.history, b) for b in budgets},
            "wall_s": time.perf_counter() - began,
        }
        rows.append(row)
        print(f"seed {seed}: first {row['first_s']}, t_f {row['t_f']}", flush=True)
    table = []
    for b in budgets:
        values = [r["t_f"][f"{b:g}"] for r in rows if r["t_f"][f"{b:g}"] is not None]
        table.append(
            {
                "budget_s": b,
                "solved": len(values),
                "runs": seeds,
                "median_t_f": float(np.median(values)) if values else None,
                "p25_t_f": float(np.percentile(values, 25)) if values else None,
                "p75_t_f": float(np.percentile(values, 75)) if values else None,
            }
        )
    firsts = [r["first_s"] for r in rows if r["first_s"] is not None]
    print("budget  solved  median t_f  (p25, p75)")
    for t in table:
        print(
            f"{t['budget_s']:6g}  {t['solved']:3d}/{t['runs']}  {t['median_t_f'] or float('nan'):9.2f}  "
            f"({t['p25_t_f'] or float('nan'):.2f}, {t['p75_t_f'] or float('nan'):.2f})"
        )
    print(f"median time to the first intercept: {np.median(firsts) if firsts else float('nan'):.2f} s")
    return {
        "benchmark": "moving-goal",
        "budgets_s": budgets,
        "table": table,
        "runs": rows,
        "median_first_s": float(np.median(firsts)) if firsts else None,
    }


def plot(record, directory):
    """The best arrival time t_f (median and quartiles over seeds) and the fraction of seeds with an
    intercept against the time budget."""
    from pathlib import Path

    from dgmc_drake.viz.plots import plot_table

    rows = [{**row, "solved_fraction": row["solved"] / row["runs"]} for row in record["table"]]
    path = Path(directory) / "moving_goal_bench.png"
    plot_table(
        rows,
        "budget_s",
        [
            ("arrival time t_f [s]", [("median_t_f", "p25_t_f", "p75_t_f", "median (quartiles)")]),
            ("fraction of seeds", [("solved_fraction", "intercept found")]),
        ],
        path,
        title=f"moving goal: {record['table'][0]['runs']} seeds",
        xlabel="time budget [s]",
    )
    return [str(path)]
