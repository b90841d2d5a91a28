"""Benchmark: what the clearance guarantee between the knots costs, against knot-only constraints.

    dgmc bench clearance-between-knots [--samples 0,2,4,8] [--runs 2] [--planners S] [--budget 5]
                                       [--out FILE.json] [--quick]

(``--quick``: the forest alone at N = 12, the first two M: a smoke run, not a measurement.)

The same problems side by side in one run, interleaved (run 1 of every M, then run 2, ...):

- the canyon: `helicopter-canyon`'s problem at N = 30 (free final time, rate and control bounds, d_s =
  0.5 m), from the guess through the scene's guide point, SNOPT at the program's options;
- the forest: `helicopter-forest`'s problem (the SDFormat forest through Drake's Parser) at N = 30 from
  its guide points;
- the tunnel and the traffic: `car-tunnel`'s and `car-traffic`'s problems (the car's `DiscreteUpdateProblem`,
  its exponential arcs between the knots, d_s = 0.1 m; the traffic's cars move) at their N (40, 48) and
  T = 12 s from the straight guess, SNOPT at its defaults.

For each ``--samples`` M (0: the knots only; M ≥ 1: `add_clearance_constraints(..., between_knots=M)`)
the record gives the median solve time, SNOPT's major iterations, the cost, the clearance at the knots and
along the path g_k τ(s h ξ_k) sampled 50 times per segment by the same SceneWorld (at each sample's time),
and the ratios of time and cost to the knot-only solve. M ≥ 1 guarantees the path's clearance; the knots alone do not.

``--planners S`` adds the roadmap planners (`bugtrap` with the point mass and the car, `car-parking`,
`helicopter-urban`, each through its own program) on seeds 0..S−1 with a ``--budget`` s time budget, the
path certified between the primitives' states (the default) against ``--knots-only``, interleaved: success,
first-path time, cost, collision checks, and the clearance at the knots and along the path.
"""

import time

import numpy as np

from dgmc_drake.geometry import add_clearance_constraints, segment_twists
from dgmc_drake.lie import SE2
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.programs import _scenes, car_tunnel, helicopter_canyon, helicopter_forest
from dgmc_drake.programs._options import bounded_int, number_list, positive_float

SUMMARY = (
    "the clearance guarantee between the knots: time and cost against knot-only constraints (canyon, forest, "
    "tunnel, traffic)"
)
PATH_SAMPLES = 50
SAFETY_DISTANCE = 0.5
"""d_s of the helicopter's cases (the car's: its programs' 0.1 m)."""
CAR_SAFETY_DISTANCE = 0.1


def add_arguments(parser):
    parser.add_argument(
        "--samples",
        type=number_list(bounded_int(0, 64)),
        default=[0, 2, 4, 8],
        help="samples per segment M to compare, 0 = knots only (default 0,2,4,8)",
    )
    parser.add_argument("--runs", type=bounded_int(1, 20), default=2, help="solves per case and M (default 2)")
    parser.add_argument(
        "--planners",
        type=bounded_int(0, 100),
        default=0,
        metavar="S",
        help="also the roadmap planners, certified against knots only, on S seeds (default 0: not run)",
    )
    parser.add_argument("--budget", type=positive_float, default=5.0, help="the planners' time budget, s (default 5)")


def _cases(quick):
    """{name: (solve(M) → figures, d_s)}; --quick: the forest alone at N = 12."""
    forest, forest_world = helicopter_forest.load_forest("bench")
    if quick:
        return {"forest": (_helicopter(forest, forest_world, 12, helicopter_forest.SNOPT_OPTIONS), SAFETY_DISTANCE)}
    scene, world = _scenes.load_world("bench", "canyon")
    tunnel, tunnel_world = _scenes.load_world("bench", "tunnel")
    traffic, traffic_world = _scenes.load_world("bench", "traffic")
    return {
        "canyon": (_helicopter(scene, world, 30, helicopter_canyon.SNOPT_OPTIONS), SAFETY_DISTANCE),
        "forest": (_helicopter(forest, forest_world, 30, helicopter_forest.SNOPT_OPTIONS), SAFETY_DISTANCE),
        "tunnel": (_car(tunnel, tunnel_world, 40), CAR_SAFETY_DISTANCE),
        "traffic": (_car(traffic, traffic_world, 48), CAR_SAFETY_DISTANCE),
    }


def _figures(solution, elapsed, world, g, xi, h, maps):
    """A solve's figures: its status, time, cost, and the clearance at the knots and along the path."""
    return {
        "success": bool(solution.success),
        "status": solution.status,
        "solve_time_s": elapsed,
        "iterations": solution.iterations,
        "cost": solution.cost,
        "duration": h * len(xi),
        "min_clearance_knots": world.min_clearance(g, h * np.arange(len(g))),
        "min_clearance_path": _scenes.path_min_clearance(world, maps, g, h * np.asarray(xi), h, PATH_SAMPLES),
    }


def _helicopter(scene, world, N, options):
    """solve(M): the helicopter's DMOC of `helicopter-canyon` through the scene's guide points."""

    def solve(samples):
        problem = helicopter_canyon.make_problem(scene, N, (4.0, 20.0), 1.0)
        add_clearance_constraints(problem, world, SAFETY_DISTANCE, between_knots=samples or None)
        guess = through_points(problem, scene.guide)
        began = time.perf_counter()
        solution = problem.solve("snopt", initial_guess=guess, solver_options=options)
        trajectory = solution.trajectory
        return _figures(
            solution, time.perf_counter() - began, world, trajectory.g, trajectory.xi, trajectory.h, problem.maps
        )

    return solve


def _car(scene, world, N, duration=12.0):
    """solve(M): the car's `DiscreteUpdateProblem` of `car-tunnel` from the straight guess."""

    def solve(samples):
        car, _, problem, _, guess = car_tunnel.pose_problem(
            scene, world, N, duration, CAR_SAFETY_DISTANCE, between_knots=samples or None
        )
        began = time.perf_counter()
        solution = problem.solve("snopt", initial_guess=guess)
        g = solution.states[:, :9].reshape(-1, 3, 3)
        return _figures(
            solution,
            time.perf_counter() - began,
            world,
            g,
            segment_twists(SE2, "exp", g) / car.h,
            car.h,
            SE2.unchecked.tau("exp"),
        )

    return solve


def bench(options):
    samples = list(dict.fromkeys(options.samples))
    if 0 not in samples:
        samples.insert(0, 0)
    runs = 1 if options.quick else options.runs
    if options.quick:
        samples = samples[:2]
    cases = _cases(options.quick)
    measured = {name: {M: [] for M in samples} for name in cases}
    for run in range(runs):
        for name, (solve, _) in cases.items():
            for M in samples:
                figures = solve(M)
                measured[name][M].append(figures)
                print(
                    f"  {name} run {run + 1}, M = {M}: {figures['status'][:40]}, {figures['iterations']} iterations, "
                    f"{figures['solve_time_s']:.2f} s, cost {figures['cost']:.3f}, clearance knots "
                    f"{figures['min_clearance_knots']:.4f} m, path {figures['min_clearance_path']:.4f} m",
                    flush=True,
                )
    table = {}
    for name, by_M in measured.items():
        d_s = cases[name][1]
        base = by_M[0]
        base_time = float(np.median([r["solve_time_s"] for r in base]))
        rows = []
        for M, records in by_M.items():
            ok = [r for r in records if r["success"]]
            median = float(np.median([r["solve_time_s"] for r in records]))
            rows.append(
                {
                    "samples": M,
                    "safety_distance": d_s,
                    "solved": len(ok),
                    "runs": len(records),
                    "median_solve_time_s": median,
                    "time_ratio": median / base_time if base_time > 0 else None,
                    "iterations": [r["iterations"] for r in records],
                    "cost": records[-1]["cost"],
                    "cost_ratio": records[-1]["cost"] / base[-1]["cost"],
                    "min_clearance_knots": min(r["min_clearance_knots"] for r in records),
                    "min_clearance_path": min(r["min_clearance_path"] for r in records),
                    "keeps_d_s_on_the_path": all(r["min_clearance_path"] >= d_s - 1e-6 for r in ok) and bool(ok),
                }
            )
        table[name] = rows
        print(
            f"{name}: "
            + "; ".join(
                f"M = {r['samples']}: ×{r['time_ratio']:.2f} time, ×{r['cost_ratio']:.4f} cost, "
                f"path {r['min_clearance_path']:.3f} m"
                for r in rows
            )
        )
    solved = all(row["solved"] == row["runs"] for rows in table.values() for row in rows)
    record = {
        "benchmark": "clearance-between-knots",
        "quick": bool(options.quick),
        "all_solved": solved,
        "safety_distance": SAFETY_DISTANCE,
        "path_samples": PATH_SAMPLES,
        "runs": runs,
        "cases": table,
        "solves": measured,
    }
    if options.planners and not options.quick:
        record["planners"] = planners(options.planners, options.budget)
    return record


PLANNERS = {
    "bugtrap point mass": ["bugtrap"],
    "bugtrap car": ["bugtrap", "--vehicle", "car"],
    "car-parking": ["car-parking"],
    "helicopter-urban": ["helicopter-urban"],
}


def planners(seeds, budget):
    """The planners certified against knots only (module docstring): {case: {"certified"|"knots only": summary}}."""
    import contextlib
    import io
    import tempfile
    from pathlib import Path

    from dgmc_drake.cli import main
    from dgmc_drake.results import read_result

    runs = {name: {"certified": [], "knots only": []} for name in PLANNERS}
    with tempfile.TemporaryDirectory() as folder:
        for seed in range(seeds):
            for name, arguments in PLANNERS.items():
                for check, extra in (("certified", []), ("knots only", ["--knots-only"])):
                    out = Path(folder) / f"{len(runs[name][check])}-{check[0]}-{name.replace(' ', '_')}.json"
                    with contextlib.redirect_stdout(io.StringIO()):
                        main(
                            [
                                "run",
                                *arguments,
                                "--seed",
                                str(seed),
                                "--time-budget",
                                f"{budget:g}",
                                *extra,
                                "--out",
                                str(out),
                            ]
                        )
                    r = read_result(out)
                    runs[name][check].append(
                        {
                            "seed": seed,
                            "success": r["success"],
                            "cost": r["cost"],
                            "first_solution_s": r.get("first_solution_s"),
                            "collision_checks": r["collision_checks"],
                            "min_clearance": r["min_clearance"],
                            "min_clearance_path": r.get("min_clearance_path"),
                            "margin": r["margin"],
                        }
                    )
            print(f"  planners: seed {seed} done", flush=True)
    summary = {}
    for name, by_check in runs.items():
        summary[name] = {}
        for check, rows in by_check.items():
            found = [r for r in rows if r["cost"] is not None]
            summary[name][check] = {
                "runs": len(rows),
                "found": len(found),
                "median_first_solution_s": float(np.median([r["first_solution_s"] for r in found])) if found else None,
                "median_cost": float(np.median([r["cost"] for r in found])) if found else None,
                "median_collision_checks": float(np.median([r["collision_checks"] for r in rows])),
                "below_margin_between_knots": sum(r["min_clearance_path"] < r["margin"] - 1e-9 for r in found),
                "min_clearance_path": min((r["min_clearance_path"] for r in found), default=None),
                "seeds": rows,
            }
        c, k = summary[name]["certified"], summary[name]["knots only"]
        print(
            f"{name}: certified {c['found']}/{c['runs']} found, first {c['median_first_solution_s']}, "
            f"cost {c['median_cost']}, below margin {c['below_margin_between_knots']}; "
            f"knots only {k['found']}/{k['runs']}, first {k['median_first_solution_s']}, "
            f"cost {k['median_cost']}, below margin {k['below_margin_between_knots']}",
            flush=True,
        )
    return summary
