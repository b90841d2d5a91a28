"""Benchmark: DMOC with and without homotopy continuation, side by side (thesis Ch. 5).

    dgmc bench homotopy [--runs 50] [--solver snopt|ipopt] [--families tunnel terrain rough] [--no-slip]
                        [--workers 1] [--iteration-limit N] [--out FILE.json] [--quick]

Families of randomised instances, each solved three ways from the same guess (`METHODS`):

- direct: the undeformed problem;
- continuation: the embedding from λ = 1 to 0 (`solve_by_continuation`);
- direct-first: the direct solve, then the continuation only if it fails (``direct_first=True``): what
  a user should run. Its direct stage is solved afresh, not copied from the direct row;
- with ``--no-slip``, on the tunnels also no-slip: the car's no-slip relaxation (thesis Sec. 5.3.2,
  `car_tunnel.NoSlipRelaxation`), the car free to slide sideways at λ = 1 and held to rolling at λ = 0,
  with the obstacles at full size throughout.

The families:

- tunnel: the `car-tunnel` problem with its disks and polygons moved and resized at random (seeded).
  Continuation grows them from points as `car-tunnel --homotopy` does (`car_tunnel.growing_obstacles`
  and `car_tunnel.HOMOTOPY`: a nested deformation, first step 1). A solve succeeds when the solver
  reports an optimum, the car's own update re-simulates the controls to the goal, and SceneGraph
  clearance at every knot is ≥ d_s.
- terrain: the `quadruped-terrain` problem on a random rough patch (`rough_terrain_heights`; instance k is
  the k-th generator seed whose start stance a body can stand on, `terrain_instance`).
  Continuation smooths and sharpens the terrain (`smoothed`, σ = 0.3 m). A solve succeeds when the
  solver reports an optimum and the poses pass the independent re-check (feet on the heightmap,
  stability margin, reach, the goal within 2 cm).
- rough: the terrain family four times as rough (`ROUGH`: rocks and step four times as high) on the
  C² bicubic surface through the grid (``surface: cubic``), where the direct solve often fails
  (docs/homotopy.md). About half the generator's seeds at this roughness put the start stance on feet
  no level body can reach; `terrain_instance` skips them, so every instance is feasible by construction
  and the difficulty records the generator seed.

With ``--workers N`` the instances run N at a time in worker processes (`dgmc_drake.batch.run_batch`),
each instance's solves one after another in one process; the times are then those of a machine running N
solves at once. ``--iteration-limit N`` sets the solver's iteration limit (SNOPT's major iterations, IPOPT's
``max_iter``) for every solve of every method, each continuation stage included; by default each solver
keeps its own (SNOPT: max(1000, constraints); IPOPT: 3000).

Reported per family and method: success rate, median and mean solve time (all stages for the
continuation), and median iterations; against the direct solve, the instances only one of the two
solves, and the median time ratio where both do. Each instance also records its difficulty (for the
tunnel: how deep and at how many knots the straight guess penetrates the obstacles) and the direct
solve's status, so the distribution of difficulty can be read off. The thesis claims increased
efficiency, and convergence where the direct approach fails.
"""

import dataclasses
import itertools
import time

import numpy as np

from dgmc_drake.geometry import SceneWorld, load_scene
from dgmc_drake.geometry.terrain import rough_terrain_heights
from dgmc_drake.homotopy import HomotopyFailure, smoothed, solve_by_continuation
from dgmc_drake.programs import _dmoc, car_tunnel, quadruped_terrain
from dgmc_drake.programs._options import count, workers
from dgmc_drake.vehicles import Car
from dgmc_drake.vehicles.quadruped import Quadruped

SUMMARY = "DMOC with and without homotopy continuation over random tunnels and rough terrains (Ch. 5)"


def add_arguments(parser):
    parser.add_argument("--runs", type=count, default=50, help="instances per family (default 50)")
    parser.add_argument("--solver", choices=("snopt", "ipopt"), default="snopt", help="NLP solver (default snopt)")
    parser.add_argument(
        "--families",
        nargs="+",
        choices=("tunnel", "terrain", "rough"),
        default=("tunnel", "terrain", "rough"),
        help="which families to run (default all)",
    )
    parser.add_argument(
        "--no-slip",
        action="store_true",
        help="also solve the tunnels by the car's no-slip relaxation (thesis Sec. 5.3.2; the tunnel family only)",
    )
    parser.add_argument(
        "--workers", type=workers, default=1, help="instances solved at once, in worker processes (default 1)"
    )
    parser.add_argument(
        "--iteration-limit",
        type=count,
        default=None,
        help="the solver's iteration limit for every solve and stage (SNOPT major iterations, IPOPT max_iter; "
        "default the solver's own)",
    )


METHODS = ("direct", "continuation", "direct-first")


def iteration_options(solver, limit):
    """The solver options setting its iteration limit to ``limit`` (None: the solver's own)."""
    if limit is None:
        return None
    return {"Major iterations limit": int(limit)} if solver == "snopt" else {"max_iter": int(limit)}


def _timed_solve(problem, solver, guess, method, deform, solver_options=None, **embed_options):
    """(solution, seconds, iterations, stages) of one `METHODS` entry (all stages counted); the solution is
    None when the chain breaks."""
    began = time.perf_counter()
    if method == "direct":  # the program is posed undeformed
        solution = problem.solve(solver, initial_guess=guess, solver_options=solver_options)
        return solution, time.perf_counter() - began, solution.iterations, []
    try:
        chain = solve_by_continuation(
            problem,
            deform,
            solver,
            initial_guess=guess,
            solver_options=solver_options,
            direct_first=method == "direct-first",
            **embed_options,
        )
    except HomotopyFailure as error:
        return None, time.perf_counter() - began, sum(max(s.iterations, 0) for s in error.stages), error.stages
    return chain.solution, time.perf_counter() - began, chain.iterations, chain.stages


def random_tunnel(seed):
    """The tunnel with its disks and polygons moved (±0.3 m along, ±0.45 m across) and resized (×0.7–1.3)."""
    scene = load_scene("tunnel")
    rng = np.random.default_rng(seed)
    obstacles = []
    for o in scene.obstacles:
        if o.shape.type in ("polygon", "sphere"):
            shift = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.45, 0.45)])
            scale = rng.uniform(0.7, 1.3)
            if o.shape.type == "polygon":
                P = o.shape.params["vertices"]
                centre = P.mean(axis=0)
                moved = centre + shift + scale * (P - centre)
                moved[:, 1] = np.clip(moved[:, 1], -1.6, 1.6)
                shape = dataclasses.replace(o.shape, params={**o.shape.params, "vertices": moved})
            else:
                radius = scale * o.shape.params["radius"]
                position = o.shape.position.copy()
                position[:2] += shift
                position[1] = np.clip(position[1], radius - 1.6, 1.6 - radius)
                shape = dataclasses.replace(o.shape, params={**o.shape.params, "radius": radius}, position=position)
            o = dataclasses.replace(o, shape=shape)
        obstacles.append(o)
    return dataclasses.replace(scene, obstacles=tuple(obstacles))


def solve_tunnel(scene, solver, method, N=40, duration=12.0, d_s=0.1, solver_options=None):
    """The `_outcome` of one car-tunnel instance solved by ``method``: one of `METHODS`, or ``"no-slip"``,
    the no-slip relaxation chain (`car_tunnel.NoSlipRelaxation`, Sec. 5.3.2), whose success also needs
    the sideways velocity to end at 0."""
    world = SceneWorld(scene)
    relax = method == "no-slip"
    car, start, problem, constraints, guess = car_tunnel.pose_problem(
        scene, world, N, duration, d_s, relax_no_slip=relax
    )
    if relax:
        solution, elapsed, iterations, stages = _timed_solve(
            problem, solver, guess, "continuation", car_tunnel.NoSlipRelaxation(problem), solver_options
        )
    else:
        deform = car_tunnel.growing_obstacles(scene, constraints)
        solution, elapsed, iterations, stages = _timed_solve(
            problem, solver, guess, method, deform, solver_options, **car_tunnel.HOMOTOPY
        )
    if solution is None:
        return _outcome(False, elapsed, iterations, np.nan, stages)
    controls = solution.trajectory.controls
    states = car.simulate(start, controls[:, :2])  # the car's own update, without any sideways slide
    miss = float(np.abs(car.configuration(states[-1]) - scene.goal.configuration).max())
    clearance = world.min_clearance(states[:, :9].reshape(-1, 3, 3), car.h * np.arange(N + 1))
    ok = bool(solution.success and miss <= _dmoc.GOAL_TOLERANCE and clearance >= d_s - 1e-6)
    ok = ok and not (relax and np.any(controls[:, 2]))
    return _outcome(ok, elapsed, iterations, solution.cost, stages, solution.status)


def tunnel_difficulty(scene, N=40, duration=12.0):
    """How the straight guess meets the instance's obstacles: its deepest penetration (m, ≥ 0) and the
    number of knots inside an obstacle."""
    world = SceneWorld(scene)
    car = Car(h=duration / N)
    start = car.initial_state(scene.start.configuration)
    states = car.simulate(start, car_tunnel.straight_guess(car, N, scene.start.configuration, scene.goal.configuration))
    distances = np.array([world.min_clearance(g[None]) for g in states[:, :9].reshape(-1, 3, 3)])
    return {"guess_penetration_m": float(max(0.0, -distances.min())), "penetrating_knots": int((distances < 0).sum())}


def _outcome(success, seconds, iterations, cost, stages, status=""):
    """One solve's entry in the bench record; a broken chain's status is its last stage's."""
    if not status and stages:
        status = stages[-1].status
    return {
        "success": bool(success),
        "solve_time_s": float(seconds),
        "iterations": int(iterations),
        "cost": float(cost),
        "status": status if not stages else f"{status} ({_stage_line(stages)})",
    }


def _stage_line(stages):
    """λ, verdict and iterations of every stage, e.g. "direct 0-4 1+116 0.5k 0+80" ("jump 0+299": the
    end from the last accepted stage after the step collapsed)."""
    marks = {"direct": "direct ", "kept": "", "solve": "", "jump": "jump "}
    return " ".join(
        f"{marks[s.kind]}{s.lam:.3g}{'k' if s.kind == 'kept' else ('+' if s.success else '-')}"
        + ("" if s.kind == "kept" else str(s.iterations))
        for s in stages
    )


ROUGH = 4.0
"""The rough family's `rough_terrain_heights` roughness: four times the terrain family's heights and slopes."""


def random_terrain(seed, roughness=1.0, surface="linear"):
    """`rough-terrain` with the random patch of ``seed`` at ``roughness`` (`rough_terrain_heights`) and
    the heightmap ``surface`` between its vertices ("linear" or "cubic")."""
    scene = load_scene("rough-terrain")
    terrain = scene.obstacle("terrain")
    params = {**terrain.shape.params, "heights": rough_terrain_heights(seed, roughness), "surface": surface}
    params["base"] = min(params["base"], float(params["heights"].min()) - 0.01)
    obstacle = dataclasses.replace(terrain, shape=dataclasses.replace(terrain.shape, params=params))
    return dataclasses.replace(scene, obstacles=(obstacle,))


def terrain_instance(instance, roughness=1.0, surface="linear", start=quadruped_terrain.START):
    """(scene, generator seed) of terrain instance ``instance`` (1, 2, ...): `random_terrain` of the
    instance-th seed whose start stance a level body can stand on (`quadruped_terrain.stance_reachable`),
    so that no instance is infeasible by construction."""
    found = 0
    for seed in itertools.count(1):
        scene = random_terrain(seed, roughness, surface)
        if terrain_difficulty(scene, start)["start_reachable"]:
            found += 1
            if found == instance:
                return scene, seed


def solve_terrain(
    scene,
    solver,
    method,
    K=36,
    start=quadruped_terrain.START,
    goal=quadruped_terrain.GOAL,
    margin=0.01,
    sigma=0.3,
    solver_options=None,
):
    """The `_outcome` of one quadruped-terrain instance solved by ``method`` (one of `METHODS`)."""
    original = scene.obstacle("terrain").shape.params
    robot = Quadruped()
    start, goal = np.array(start), np.array(goal)
    start_body, start_feet = quadruped_terrain.start_stance(robot, original, start)
    terrain = quadruped_terrain.Terrain(original)
    program = quadruped_terrain.QuadrupedProgram(robot, K, start_body, start_feet, goal, margin, terrain)
    guess = quadruped_terrain.straight_guess(robot, K, start, goal, quadruped_terrain.STANCE_HEIGHT)

    def deform(lam):
        terrain.params = smoothed(scene, lam, sigma).obstacle("terrain").shape.params

    task = quadruped_terrain.task_check(robot, original, program, goal, margin)
    solution, elapsed, iterations, stages = _timed_solve(
        program, solver, guess, method, deform, solver_options, step=0.25, accept=task
    )
    if solution is None:
        return _outcome(False, elapsed, iterations, np.nan, stages)
    return _outcome(
        bool(solution.success and task(solution)), elapsed, iterations, solution.cost, stages, solution.status
    )


def terrain_difficulty(scene, start=quadruped_terrain.START):
    """How rough the patch is: its height range (m), steepest slope between neighbouring cells, and the
    height spread of the start stance's feet (m), with whether a body can stand on them at all
    (`quadruped_terrain.stance_reachable`: an instance whose start it cannot is infeasible)."""
    params = scene.obstacle("terrain").shape.params
    Z, r = params["heights"], params["resolution"]
    slope = max(np.abs(np.diff(Z, axis=0)).max(), np.abs(np.diff(Z, axis=1)).max()) / r
    robot = Quadruped()
    _, feet = quadruped_terrain.start_stance(robot, params, np.array(start))
    return {
        "height_range_m": float(Z.max() - Z.min()),
        "max_slope": float(slope),
        "start_feet_spread_m": float(np.ptp(feet[:, 2])),
        "start_reachable": quadruped_terrain.stance_reachable(robot, feet),
    }


FAMILIES = {
    "tunnel": (lambda instance: (random_tunnel(instance), instance), solve_tunnel, tunnel_difficulty),
    "terrain": (terrain_instance, solve_terrain, terrain_difficulty),
    "rough": (lambda instance: terrain_instance(instance, ROUGH, "cubic"), solve_terrain, terrain_difficulty),
}
"""Per family: (make: instance number -> (scene, generator seed), solve, difficulty)."""


def bench(options):
    runs = 1 if options.quick else options.runs
    table = {"solver": options.solver, "runs": runs, "iteration_limit": options.iteration_limit, "families": {}}
    for family in options.families:
        methods = METHODS + (("no-slip",) if family == "tunnel" and options.no_slip else ())
        items = [
            {
                "family": family,
                "seed": seed,
                "solver": options.solver,
                "methods": methods,
                "iteration_limit": options.iteration_limit,
            }
            for seed in range(1, runs + 1)
        ]
        if options.workers == 1:
            outcomes = []
            for item in items:
                outcomes.append(solve_instance(item))
                _report(item, outcomes[-1])
        else:
            outcomes = _in_workers(items, options.workers)
        rows = {m: [{"seed": item["seed"], **o["rows"][m]} for item, o in zip(items, outcomes)] for m in methods}
        difficulties = [{"seed": item["seed"], **o["difficulty"]} for item, o in zip(items, outcomes)]
        table["families"][family] = {**_summarise(rows), "difficulty": difficulties}
    _print(table)
    return table


def solve_instance(item):
    """One instance ({"family", "seed", "solver", "methods", "iteration_limit"}) solved by each method in
    turn: {"difficulty": ..., "rows": {method: `_outcome`}} (a batch task: module-level, JSON in and out)."""
    make, solve, difficulty = FAMILIES[item["family"]]
    scene, generator_seed = make(item["seed"])
    options = iteration_options(item["solver"], item.get("iteration_limit"))
    return {
        "difficulty": {"generator_seed": generator_seed, **difficulty(scene)},
        "rows": {method: solve(scene, item["solver"], method, solver_options=options) for method in item["methods"]},
    }


def _report(item, outcome):
    rows = outcome["rows"]
    line = " | ".join(
        f"{m} {'ok' if rows[m]['success'] else '--'} {rows[m]['solve_time_s']:6.2f} s" for m in item["methods"]
    )
    print(f"  {item['family']} {item['seed']:3d}: {line}", flush=True)


def _in_workers(items, count):
    from dgmc_drake.batch import run_batch

    keys = [f"{item['family']}/{item['seed']}" for item in items]

    def finished(record):
        if record["status"] == "ok":
            _report(items[record["index"]], record["result"])

    records = run_batch(solve_instance, items, keys=keys, workers=count, progress=False, on_record=finished)
    for record in records:
        if record["status"] != "ok":
            error = record["error"] or {}
            raise RuntimeError(f"instance {record['key']}: {record['status']}: {error.get('message', '')}")
    return [record["result"] for record in records]


def _summarise(rows):
    """Per method: success and times; against the direct solve: instances won and lost, the median time
    ratio and the lower optima where both succeed."""
    out = {"instances": rows}
    direct = rows["direct"]
    for method, entries in rows.items():
        good = [e for e in entries if e["success"]]
        summary = {
            "success_rate": len(good) / len(entries),
            "median_time_s": float(np.median([e["solve_time_s"] for e in good])) if good else None,
            "mean_time_s": float(np.mean([e["solve_time_s"] for e in good])) if good else None,
            "median_iterations": float(np.median([e["iterations"] for e in good])) if good else None,
        }
        if method != "direct":
            both = [(a, b) for a, b in zip(direct, entries) if a["success"] and b["success"]]
            summary.update(
                only_this=sum(1 for a, b in zip(direct, entries) if b["success"] and not a["success"]),
                only_direct=sum(1 for a, b in zip(direct, entries) if a["success"] and not b["success"]),
                median_time_ratio_on_both=(
                    float(np.median([b["solve_time_s"] / a["solve_time_s"] for a, b in both])) if both else None
                ),
                lower_cost=sum(1 for a, b in both if b["cost"] < a["cost"] - 1e-6 * max(1.0, abs(a["cost"]))),
            )
        out[method] = summary
    return out


def _print(table):
    limit = table.get("iteration_limit")
    limit = f", iteration limit {limit}" if limit else ""
    print(f"homotopy bench ({table['solver']}{limit}, {table['runs']} instances per family)")
    print("| family | method | success | median time | mean time | median iterations |")
    print("|---|---|---|---|---|---|")
    fmt = lambda v, u="": "—" if v is None else f"{v:.3g}{u}"
    for family, summary in table["families"].items():
        methods = list(summary["instances"])
        for method in methods:
            s = summary[method]
            print(
                f"| {family} | {method} | {s['success_rate']:.0%} | {fmt(s['median_time_s'], ' s')} | "
                f"{fmt(s['mean_time_s'], ' s')} | {fmt(s['median_iterations'])} |"
            )
        for method in methods[1:]:
            s = summary[method]
            print(
                f"  {family} {method}: solved {s['only_this']} that direct did not, lost {s['only_direct']} that "
                f"direct solved; median time ratio to direct where both did {fmt(s['median_time_ratio_on_both'])}; "
                f"a lower cost on {s['lower_cost']}"
            )


def plot(record, directory):
    """Per family: the success rate of each method, and each instance's solve time by each method
    (filled: the method succeeded)."""
    from pathlib import Path

    from matplotlib.figure import Figure

    from dgmc_drake.viz.plots import save_png

    families = record["families"]
    figure = Figure(figsize=(5.5 * len(families), 7.0), layout="constrained")
    axes = figure.subplots(2, len(families), squeeze=False)
    for column, (family, summary) in enumerate(families.items()):
        rates, times = axes[0, column], axes[1, column]
        methods = list(summary["instances"])
        colours = ("tab:blue", "tab:orange", "tab:green", "tab:red")[: len(methods)]
        rates.bar(methods, [summary[m]["success_rate"] for m in methods], color=colours)
        instances = f"{record['runs']} instance{'s' if record['runs'] != 1 else ''}"
        rates.set(ylim=(0, 1.05), ylabel="success rate", title=f"{family} ({instances}, {record['solver']})")
        for method, colour in zip(methods, colours):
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
