"""Benchmark: what the clearance guarantee between the knots costs, against knot-only constraints.

    dgmc bench clearance-between-knots [--samples 0,2,4,8] [--runs 2] [--out FILE.json] [--quick]

(``--quick``: the forest alone at N = 12, the first two M: a smoke run, not a measurement.)

The same problems side by side in one run, interleaved (run 1 of every M, then run 2, ...):

- the canyon: `helicopter-canyon`'s problem at N = 30 (free final time, rate and control bounds, d_s =
  0.5 m), from the guess through the scene's guide point, SNOPT at the program's options;
- the forest: `helicopter-forest`'s problem (the SDFormat forest through Drake's Parser) at N = 30 from
  its guide points.

For each ``--samples`` M (0: the knots only; M ≥ 1: `add_clearance_constraints(..., between_knots=M)`)
the record gives the median solve time, SNOPT's major iterations, the cost, the clearance at the knots and
along the path g_k τ(s h ξ_k) sampled 50 times per segment by the same SceneWorld, and the ratios of time
and cost to the knot-only solve. M ≥ 1 guarantees the path's clearance; the knots alone do not.
"""

import time

import numpy as np

from dgmc_drake.geometry import add_clearance_constraints
from dgmc_drake.geometry.constraints import segment_configurations
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.programs import _scenes, helicopter_canyon, helicopter_forest
from dgmc_drake.programs._options import bounded_int, number_list

SUMMARY = "the clearance guarantee between the knots: time and cost against knot-only constraints (canyon, forest)"
PATH_SAMPLES = 50
SAFETY_DISTANCE = 0.5


def add_arguments(parser):
    parser.add_argument("--samples", type=number_list(bounded_int(0, 64)), default=[0, 2, 4, 8],
                        help="samples per segment M to compare, 0 = knots only (default 0,2,4,8)")
    parser.add_argument("--runs", type=bounded_int(1, 20), default=2, help="solves per case and M (default 2)")


def _cases(quick):
    """{name: (scene, world, N, SNOPT options)}; --quick: the forest alone at N = 12."""
    forest, forest_world = helicopter_forest.load_forest("bench")
    if quick:
        return {"forest": (forest, forest_world, 12, helicopter_forest.SNOPT_OPTIONS)}
    scene, world = _scenes.load_world("bench", "canyon")
    return {"canyon": (scene, world, 30, helicopter_canyon.SNOPT_OPTIONS),
            "forest": (forest, forest_world, 30, helicopter_forest.SNOPT_OPTIONS)}


def solve(scene, world, N, options, samples):
    """One solve of a case at M = ``samples``: its figures."""
    problem = helicopter_canyon.make_problem(scene, N, (4.0, 20.0), 1.0)
    add_clearance_constraints(problem, world, SAFETY_DISTANCE, between_knots=samples or None)
    guess = through_points(problem, scene.guide)
    began = time.perf_counter()
    solution = problem.solve("snopt", initial_guess=guess, solver_options=options)
    elapsed = time.perf_counter() - began
    trajectory = solution.trajectory
    path = segment_configurations(problem.maps, trajectory.g, trajectory.xi, trajectory.h, PATH_SAMPLES)
    return {"success": bool(solution.success), "status": solution.status, "solve_time_s": elapsed,
            "iterations": solution.iterations, "cost": solution.cost, "duration": trajectory.duration,
            "min_clearance_knots": world.min_clearance(trajectory.g),
            "min_clearance_path": world.min_clearance(path.reshape(-1, *path.shape[2:]))}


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
        for name, (scene, world, N, solver_options) in cases.items():
            for M in samples:
                figures = solve(scene, world, N, solver_options, M)
                measured[name][M].append(figures)
                print(f"  {name} run {run + 1}, M = {M}: {figures['status'][:40]}, {figures['iterations']} iterations, "
                      f"{figures['solve_time_s']:.2f} s, cost {figures['cost']:.3f}, clearance knots "
                      f"{figures['min_clearance_knots']:.4f} m, path {figures['min_clearance_path']:.4f} m", flush=True)
    table = {}
    for name, by_M in measured.items():
        base = by_M[0]
        base_time = float(np.median([r["solve_time_s"] for r in base]))
        rows = []
        for M, records in by_M.items():
            ok = [r for r in records if r["success"]]
            median = float(np.median([r["solve_time_s"] for r in records]))
            rows.append({"samples": M, "solved": len(ok), "runs": len(records), "median_solve_time_s": median,
                         "time_ratio": median / base_time if base_time > 0 else None,
                         "iterations": [r["iterations"] for r in records],
                         "cost": records[-1]["cost"], "cost_ratio": records[-1]["cost"] / base[-1]["cost"],
                         "min_clearance_knots": min(r["min_clearance_knots"] for r in records),
                         "min_clearance_path": min(r["min_clearance_path"] for r in records),
                         "keeps_d_s_on_the_path": all(r["min_clearance_path"] >= SAFETY_DISTANCE - 1e-6 for r in ok) and bool(ok)})
        table[name] = rows
        print(f"{name}: " + "; ".join(f"M = {r['samples']}: ×{r['time_ratio']:.2f} time, ×{r['cost_ratio']:.4f} cost, "
                                       f"path {r['min_clearance_path']:.3f} m" for r in rows))
    solved = all(row["solved"] == row["runs"] for rows in table.values() for row in rows)
    return {"benchmark": "clearance-between-knots", "quick": bool(options.quick), "all_solved": solved, "safety_distance": SAFETY_DISTANCE,
            "path_samples": PATH_SAMPLES, "runs": runs, "cases": table, "solves": measured}
