"""Benchmark: DMOC with and without homotopy continuation, side by side (thesis Ch. 5).

    dgmc bench homotopy [--runs 50] [--solver snopt|ipopt] [--families tunnel terrain] [--out FILE.json] [--quick]

Two families of randomised instances, each solved twice from the same guess: directly on the
undeformed problem, and by continuation from λ = 1 to 0 (`solve_by_continuation`).

- tunnel: the `car-tunnel` problem with its three disks and two polygons moved and resized at random
  (seeded). Continuation grows them from points (`shrunk`). A solve succeeds when the solver reports
  an optimum, the car's own update re-simulates the controls to the goal, and SceneGraph clearance at
  every knot is ≥ d_s.
- terrain: the `quadruped-terrain` problem on a random rough patch (`rough_terrain_heights(seed)`).
  Continuation smooths and sharpens the terrain (`smoothed`, σ = 0.3 m). A solve succeeds when the
  solver reports an optimum and the poses pass the independent re-check (feet on the heightmap,
  stability margin, reach, the goal within 2 cm).

Reported per family and method: success rate, median and mean solve time (all stages for the
continuation), and median iterations, with the ratio continuation/direct. Instances where exactly one
method succeeds are counted both ways. The thesis claims increased efficiency, and convergence where
the direct approach fails.
"""

import dataclasses
import time

import numpy as np

from dgmc_drake.geometry import SceneWorld, heightmap_height, load_scene
from dgmc_drake.geometry.terrain import rough_terrain_heights
from dgmc_drake.homotopy import HomotopyFailure, shrunk, smoothed, solve_by_continuation
from dgmc_drake.programs import _dmoc, car_tunnel, quadruped_terrain
from dgmc_drake.programs._options import count
from dgmc_drake.vehicles.quadruped import Quadruped

SUMMARY = "DMOC with and without homotopy continuation over random tunnels and rough terrains (Ch. 5)"


def add_arguments(parser):
    parser.add_argument("--runs", type=count, default=50, help="instances per family (default 50)")
    parser.add_argument("--solver", choices=("snopt", "ipopt"), default="snopt", help="NLP solver (default snopt)")
    parser.add_argument(
        "--families",
        nargs="+",
        choices=("tunnel", "terrain"),
        default=("tunnel", "terrain"),
        help="which families to run (default both)",
    )


def _timed_solve(problem, solver, guess, deform=None, **embed_options):
    """(solution, seconds, iterations): the direct solve, or with ``deform`` the continuation (all its
    stages counted); the solution is None when the chain breaks."""
    began = time.perf_counter()
    if deform is None:
        solution = problem.solve(solver, initial_guess=guess)
        return solution, time.perf_counter() - began, solution.iterations
    try:
        chain = solve_by_continuation(problem, deform, solver, initial_guess=guess, **embed_options)
    except HomotopyFailure as error:
        return None, time.perf_counter() - began, sum(max(s.iterations, 0) for s in error.stages)
    return chain.solution, time.perf_counter() - began, chain.iterations


def random_tunnel(seed):
    """The tunnel with its disks and polygons moved (±0.3 m along, ±0.45 m across) and resized (×0.7–1.3)."""
    scene = load_scene("tunnel")
    rng = np.random.default_rng(seed)
    obstacles = []
    for o in scene.obstacles:
        if o.shape.type == "polygon":
            P = o.shape.params["vertices"]
            centre = P.mean(axis=0)
            shift = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.45, 0.45)])
            scale = rng.uniform(0.7, 1.3)
            moved = centre + shift + scale * (P - centre)
            moved[:, 1] = np.clip(moved[:, 1], -1.6, 1.6)
            o = dataclasses.replace(o, shape=dataclasses.replace(o.shape, params={**o.shape.params, "vertices": moved}))
        obstacles.append(o)
    return dataclasses.replace(scene, obstacles=tuple(obstacles))


def solve_tunnel(scene, solver, homotopy, N=40, duration=12.0, d_s=0.1):
    """(success, seconds, iterations, cost) of one car-tunnel instance."""
    world = SceneWorld(scene)
    car, start, problem, constraints, guess = car_tunnel.pose_problem(scene, world, N, duration, d_s)
    names = [o.name for o in scene.colliding if o.shape.type == "polygon"]
    deform = (lambda lam: constraints.set_world(SceneWorld(shrunk(scene, lam, names)))) if homotopy else None
    solution, elapsed, iterations = _timed_solve(problem, solver, guess, deform)
    if solution is None:
        return False, elapsed, iterations, np.nan
    states = car.simulate(start, solution.trajectory.controls)
    miss = float(np.abs(car.configuration(states[-1]) - scene.goal.configuration).max())
    clearance = world.min_clearance(states[:, :9].reshape(-1, 3, 3), car.h * np.arange(N + 1))
    ok = bool(solution.success and miss <= _dmoc.GOAL_TOLERANCE and clearance >= d_s - 1e-6)
    return ok, elapsed, iterations, solution.cost


def random_terrain(seed):
    scene = load_scene("rough-terrain")
    terrain = scene.obstacle("terrain")
    params = {**terrain.shape.params, "heights": rough_terrain_heights(seed)}
    params["base"] = min(params["base"], float(params["heights"].min()) - 0.01)
    obstacle = dataclasses.replace(terrain, shape=dataclasses.replace(terrain.shape, params=params))
    return dataclasses.replace(scene, obstacles=(obstacle,))


def solve_terrain(scene, solver, homotopy, K=36, start=(0.9, 0.0), goal=(1.9, 0.0), margin=0.01, sigma=0.3):
    """(success, seconds, iterations, cost) of one quadruped-terrain instance."""
    original = scene.obstacle("terrain").shape.params
    robot = Quadruped()
    start, goal, height = np.array(start), np.array(goal), 0.11
    start_body = np.array([*start, float(heightmap_height(original, *start)) + height, 0.0])
    start_feet = robot.nominal_feet(start_body, height)
    start_feet[:, 2] = [float(heightmap_height(original, f[0], f[1])) for f in start_feet]
    terrain = quadruped_terrain.Terrain(original)
    program = quadruped_terrain.QuadrupedProgram(robot, K, start_body, start_feet, goal, margin, terrain)
    guess = quadruped_terrain.straight_guess(robot, K, start, goal, height)

    def deform(lam):
        terrain.params = smoothed(scene, lam, sigma).obstacle("terrain").shape.params

    solution, elapsed, iterations = _timed_solve(program, solver, guess, deform if homotopy else None, step=0.25)
    if solution is None:
        return False, elapsed, iterations, np.nan
    bodies = solution.result.GetSolution(program.body)
    feet = program.feet_values(solution.result)
    height_error, worst_margin, reach = quadruped_terrain.check(robot, original, bodies, feet)
    summary = {
        "foot_height_error": height_error,
        "stability_margin": worst_margin,
        "unreachable_feet": reach,
        "goal_distance": float(np.linalg.norm(bodies[-1, :2] - goal)),
    }
    ok = bool(solution.success and quadruped_terrain.passes(summary, margin))
    return ok, elapsed, iterations, solution.cost


FAMILIES = {"tunnel": (random_tunnel, solve_tunnel), "terrain": (random_terrain, solve_terrain)}


def bench(options):
    runs = 1 if options.quick else options.runs
    table = {"solver": options.solver, "runs": runs, "families": {}}
    for family in options.families:
        make, solve = FAMILIES[family]
        rows = {"direct": [], "continuation": []}
        for seed in range(1, runs + 1):
            scene = make(seed)
            for method in rows:
                ok, seconds, iterations, cost = solve(scene, options.solver, method == "continuation")
                rows[method].append(
                    {"seed": seed, "success": ok, "solve_time_s": seconds, "iterations": iterations, "cost": cost}
                )
            d, c = rows["direct"][-1], rows["continuation"][-1]
            print(
                f"  {family} {seed:3d}: direct {'ok' if d['success'] else '--'} {d['solve_time_s']:6.2f} s | "
                f"continuation {'ok' if c['success'] else '--'} {c['solve_time_s']:6.2f} s",
                flush=True,
            )
        table["families"][family] = _summarise(rows)
    _print(table)
    return table


def _summarise(rows):
    out = {"instances": rows}
    for method, entries in rows.items():
        good = [e for e in entries if e["success"]]
        out[method] = {
            "success_rate": len(good) / len(entries),
            "median_time_s": float(np.median([e["solve_time_s"] for e in good])) if good else None,
            "mean_time_s": float(np.mean([e["solve_time_s"] for e in good])) if good else None,
            "median_iterations": float(np.median([e["iterations"] for e in good])) if good else None,
        }
    d, c = rows["direct"], rows["continuation"]
    out["only_continuation"] = sum(1 for a, b in zip(d, c) if b["success"] and not a["success"])
    out["only_direct"] = sum(1 for a, b in zip(d, c) if a["success"] and not b["success"])
    both = [(a, b) for a, b in zip(d, c) if a["success"] and b["success"]]
    out["median_time_ratio_on_both"] = (
        float(np.median([b["solve_time_s"] / a["solve_time_s"] for a, b in both])) if both else None
    )
    out["better_cost_by_continuation"] = sum(1 for a, b in both if b["cost"] < a["cost"] - 1e-9)
    return out


def _print(table):
    print(f"homotopy bench ({table['solver']}, {table['runs']} instances per family)")
    print("| family | method | success | median time | mean time | median iterations |")
    print("|---|---|---|---|---|---|")
    for family, summary in table["families"].items():
        for method in ("direct", "continuation"):
            s = summary[method]
            fmt = lambda v, u="": "—" if v is None else f"{v:.3g}{u}"
            print(
                f"| {family} | {method} | {s['success_rate']:.0%} | {fmt(s['median_time_s'], ' s')} | "
                f"{fmt(s['mean_time_s'], ' s')} | {fmt(s['median_iterations'])} |"
            )
        print(
            f"  {family}: only continuation succeeded on {summary['only_continuation']}, only direct on "
            f"{summary['only_direct']}; median time ratio continuation/direct where both did: "
            f"{summary['median_time_ratio_on_both']}; continuation found a lower cost on "
            f"{summary['better_cost_by_continuation']}"
        )


def plot(record, directory):
    """Per family: the success rate of each method, and each instance's solve time direct against
    continuation (filled: the method succeeded)."""
    from pathlib import Path

    from matplotlib.figure import Figure

    from dgmc_drake.viz.plots import save_png

    families = record["families"]
    figure = Figure(figsize=(5.5 * len(families), 7.0), layout="constrained")
    axes = figure.subplots(2, len(families), squeeze=False)
    for column, (family, summary) in enumerate(families.items()):
        rates, times = axes[0, column], axes[1, column]
        methods = ("direct", "continuation")
        rates.bar(methods, [summary[m]["success_rate"] for m in methods], color=("tab:blue", "tab:orange"))
        instances = f"{record['runs']} instance{'s' if record['runs'] != 1 else ''}"
        rates.set(ylim=(0, 1.05), ylabel="success rate", title=f"{family} ({instances}, {record['solver']})")
        for method, colour in zip(methods, ("tab:blue", "tab:orange")):
            entries = summary["instances"][method]
            seeds = [e["seed"] for e in entries]
            seconds = [e["solve_time_s"] for e in entries]
            times.plot(seeds, seconds, color=colour, linewidth=0.8, label=method)
            times.scatter(
                seeds,
                seconds,
                color=[colour if e["success"] else "white" for e in entries],
                edgecolors=colour,
                zorder=3,
            )
        times.set(xlabel="instance (seed)", ylabel="solve time [s]")
        times.grid(True, alpha=0.3)
        times.legend(fontsize="small")
    return [save_png(figure, Path(directory) / "homotopy_bench.png")]
