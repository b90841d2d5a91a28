"""Benchmark: rest-to-rest SO(3) reorientation over random goals (thesis Sec. 2.10.1, Fig. 2.2–2.3).

    dgmc bench so3-monte-carlo [--runs 500] [--N 100] [--sweep 8,16,32,64,128,256] [--sweep-runs 10]
                               [--plots DIR] [--out FILE.json] [--quick]
                               [--scheduler ADDRESS|local] [--workers N] [--stream FILE.jsonl] [--resume]
                               [--timeout S]

The body has 𝕀 = diag(1, 2, 3) and T = 1 s. The goals are uniformly random rotations (seeded); every
method solves the same goals, side by side in one run:

- ``direct``: our `DmocProblem` (τ = cay, midpoint rule) with SNOPT, from the quadratic guess. It
  succeeds when SNOPT reports an optimum, every constraint holds to 1e-6, and the vehicle's
  integrator, re-simulating the returned controls, lands on the goal to 1e-6.
- ``indirect``: Prop. 2 by Newton (`solve_indirect_with_refinement`: at N first, for up to 12
  Newton steps, then coarse-to-fine from N/8 if that fails; every attempt's time counts). This
  is the nodal-rule discretisation, whose optimum differs from the midpoint rule's by O(h²).
- ``hybrid``: ``indirect``, but a stage that fails is retried from the direct method's
  solution of that problem (`seed_with_direct`; its time counts).
- ``casadi``: the same discrete problem as ``direct``, in CasADi with IPOPT and an exact Hessian
  (`programs/_so3_peers.py`), from the same guess. The solver is built once per N; its build time is
  reported separately.
- ``refined`` (sweep only): ``direct`` coarse-to-fine from N = 8 (`solve_with_refinement`): does
  refinement save time against solving at N directly?
- ``galerkin`` (sweep only): our `DmocProblem` with ``force_rule="galerkin"`` (the 3-stage Galerkin
  variational discretisation, order 6; node torques under a first-order hold) with SNOPT, from the
  quadratic guess; it succeeds like ``direct`` (its re-simulation is `GalerkinIntegrator`'s).
- ``dircol`` (sweep only): Drake's `DirectCollocation` on a quaternion rigid body, with SNOPT.
- ``galerkin`` and ``dircol`` are solved to SNOPT feasibility 1e-11 (`ACCURACY_SNOPT_OPTIONS`), so the
  sweep's accuracy column measures the discretisations rather than the solvers' stopping points.

What is reported:

- The Monte Carlo at one N (default 100): success rate and median solve time per method, and the
  time ratios against CasADi.
- The sweep over N:
  - the objective convergence ratio J_N / J_{N_max} − 1 (Fig. 2.2), for ``direct`` and ``galerkin``;
  - the median solve time per method (Fig. 2.3);
  - the terminal orientation error of each method's controls, re-simulated on the continuous body by
    `solve_ivp` with tolerance 1e-12. The midpoint rule's are held per segment; the Galerkin rule's
    and DirectCollocation's are their first-order holds. The row's ``error_ratio_galerkin_vs_dircol``
    is the ratio of the two medians.

Times are for the solver call only; problem construction (once per N and process, then `set_goal`)
is timed separately (``build_s``). The measured tables (500 goals at N = 100, and the sweep) are in
docs/cli.md.

Every (goal, method) pair of the Monte Carlo and of the sweep is one run of a `dgmc_drake.batch`
batch (`run_task`): on the local cores by default (``--workers N``), or on Dask (``--scheduler local``
for a `LocalCluster`, ``--scheduler tcp://host:8786`` for a cluster). ``--stream FILE.jsonl`` records each
run as it finishes and ``--resume`` continues such a file, skipping the runs it holds; the tables are
computed from the records, so a resumed batch reports what one uninterrupted batch would. Each worker
process builds its own CasADi solvers (one per N, cached in the process). A run that fails in the
batch (it raises past `_attempt`, times out with ``--timeout S``, or kills its worker) counts as a
failed run of its method, with the batch's error as its status, and is counted under "unmeasured".
A method with no successful run has no median time (null in the file, "n/a" in the log), never a NaN
shown as a time. When no run returned at all (e.g. every run timed out because ``--timeout S`` is
shorter than a solve), nothing was measured: the benchmark says so and exits with code 1, writing no
table (`dgmc_drake.programs._options.require_measured`).
"""

import time

import numpy as np
from scipy.spatial.transform import Rotation

from dgmc_drake import batch
from dgmc_drake.limits import MAX_SEGMENTS
from dgmc_drake.optimization import solve_indirect_with_refinement, solve_with_refinement
from dgmc_drake.programs import _so3_peers as peers
from dgmc_drake.programs._options import bounded_int, count, nonnegative_int, number_list, require_measured
from dgmc_drake.vehicles import RigidBody

SUMMARY = "SO(3) reorientation Monte Carlo and N sweep: ours (direct, indirect) vs CasADi+IPOPT and DirectCollocation"
INERTIA = np.diag([1.0, 2.0, 3.0])
DURATION = 1.0
GOAL_TOLERANCE = 1e-6


def add_arguments(parser):
    parser.add_argument("--runs", type=count, default=500, help="Monte Carlo goals (default 500)")
    parser.add_argument(
        "--N", type=bounded_int(4, MAX_SEGMENTS), default=100, help="Monte Carlo resolution (default 100)"
    )
    parser.add_argument(
        "--sweep",
        type=number_list(bounded_int(4, MAX_SEGMENTS)),
        default="8,16,32,64,128,256",
        help="resolutions of the sweep",
    )
    parser.add_argument("--sweep-runs", type=count, default=10, help="goals per resolution in the sweep (default 10)")
    parser.add_argument("--seed", type=nonnegative_int, default=1, help="seed of the random goals (default 1)")
    batch.add_arguments(parser)


def goals(count, seed):
    return Rotation.random(count, random_state=np.random.default_rng(seed)).as_matrix().reshape(count, 3, 3)


_PROBLEMS = {}
"""(N, `DmocProblem` options) → the program, built once per worker process and re-posed for each goal."""


def _direct(goal, N, solver_options=None, **options):
    """Our direct method (``options`` to `DmocProblem`), re-checked by re-simulating its controls. The
    program of each N is built once per process and re-posed for each goal (`DmocProblem.set_goal`);
    ``build_s`` is the time of that build or re-posing."""
    began = time.perf_counter()
    key = (N, tuple(sorted(options.items())))
    problem = _PROBLEMS.get(key)
    if problem is None:
        problem = _PROBLEMS[key] = peers.dmoc_problem(INERTIA, goal, N, DURATION, **options)
    else:
        problem.set_goal((goal, np.zeros(3)))
    build = time.perf_counter() - began
    solution = problem.solve("snopt", solver_options=solver_options)
    miss = problem.resimulation_error(solution)
    return {
        "success": bool(solution.success and miss <= GOAL_TOLERANCE),
        "time_s": solution.solve_time_s,
        "build_s": build,
        "iterations": solution.iterations,
        "cost": solution.cost,
        "status": solution.status,
        "goal_error": miss,
        "controls": solution.trajectory.controls,
    }


ACCURACY_SNOPT_OPTIONS = {"Major feasibility tolerance": 1e-11}
"""The sweep solves the Galerkin rule and DirectCollocation to this feasibility, so that their re-simulated
errors are closer to the discretisations' than to the solvers' stopping points, at no measurable cost in
time (measured: docs/cli.md, "The sweep's tolerance")."""


def _galerkin(goal, N):
    """The direct method under the 3-stage Galerkin rule (order 6), re-checked by `GalerkinIntegrator`."""
    return _direct(goal, N, ACCURACY_SNOPT_OPTIONS, force_rule="galerkin", stages=3)


def _refined(goal, N):
    """The direct method coarse-to-fine (Sec. 2.9.2): time is the sum of the stages' solves."""
    began = time.perf_counter()
    final, stages = solve_with_refinement(
        lambda n: peers.dmoc_problem(INERTIA, goal, n, DURATION), N, coarsest=8, solver="snopt"
    )
    total = time.perf_counter() - began
    miss = final.problem.resimulation_error(final)
    solve = float(sum(s.solve_time_s for s in stages))
    return {
        "success": bool(final.success and miss <= GOAL_TOLERANCE),
        "time_s": solve,
        "build_s": total - solve,
        "iterations": int(sum(s.iterations for s in stages)),
        "cost": final.cost,
        "status": final.status,
        "goal_error": miss,
        "stages": [s.problem.N for s in stages],
    }


def _indirect(goal, N, seed_with_direct=False):
    body = RigidBody(inertia=INERTIA, h=DURATION / N, map="cay")
    final, stages = solve_indirect_with_refinement(
        body,
        N,
        (np.eye(3), np.zeros(3)),
        (goal, np.zeros(3)),
        DURATION,
        coarsest=max(8, N // 8),
        seed_with_direct=seed_with_direct,
    )
    miss = final.trajectory.endpoint_error(body, np.zeros(3), (goal, np.zeros(3))) if final.success else np.inf
    return {
        "success": bool(final.success and miss <= GOAL_TOLERANCE),
        "time_s": float(sum(s.solve_time_s for s in stages)),
        "iterations": int(sum(s.iterations for s in stages)),
        "cost": final.cost,
        "status": final.status,
        "goal_error": miss,
        "stages": [s.N for s in stages],
        "seeded": any(s.seeded_by_direct for s in stages),
    }


def _hybrid(goal, N):
    return _indirect(goal, N, seed_with_direct=True)


def _casadi(goal, N):
    guess = peers.dmoc_guess(INERTIA, goal, N, DURATION)
    solution = peers.casadi_dmoc(INERTIA, goal, N, DURATION, guess)
    return {
        "success": solution.success,
        "time_s": solution.solve_time_s,
        "build_s": solution.build_time_s,
        "iterations": solution.iterations,
        "cost": solution.cost,
        "status": solution.status,
    }


def _dircol(goal, N):
    solution = peers.direct_collocation_quaternion(INERTIA, goal, N, DURATION, solver_options=ACCURACY_SNOPT_OPTIONS)
    return {
        "success": solution.success,
        "time_s": solution.solve_time_s,
        "build_s": solution.build_time_s,
        "iterations": solution.iterations,
        "cost": solution.cost,
        "status": solution.status,
        "control": solution.details["control"],
    }


METHODS = {
    "direct": _direct,
    "refined": _refined,
    "indirect": _indirect,
    "hybrid": _hybrid,
    "casadi": _casadi,
    "galerkin": _galerkin,
    "dircol": _dircol,
}
MONTE_CARLO_METHODS = ("direct", "indirect", "hybrid", "casadi")
SWEEP_METHODS = ("direct", "refined", "indirect", "hybrid", "casadi", "galerkin", "dircol")
ACCURACY_METHODS = ("direct", "galerkin", "dircol")


def _attempt(method, goal, N):
    try:
        return METHODS[method](goal, N)
    except Exception as error:  # a crash is a failed run, recorded with its message
        return {"success": False, "time_s": float("nan"), "status": f"{type(error).__name__}: {error}"}


def _summary(runs):
    ok = [r for r in runs if r["success"]]
    times = np.array([r["time_s"] for r in ok]) if ok else np.array([np.nan])
    return {
        "runs": len(runs),
        "successes": len(ok),
        "success_rate": len(ok) / max(len(runs), 1),
        "median_time_s": float(np.median(times)),
        "mean_time_s": float(np.mean(times)),
        "p90_time_s": float(np.percentile(times, 90)),
        "failures": [r["status"] for r in runs if not r["success"]][:10],
        "unmeasured": sum(bool(r.get("unmeasured")) for r in runs),
    }


def run_task(task):
    """One batch run: ``task["method"]`` on one goal at ``task["N"]`` (`_attempt`), without the controls.
    Sweep runs of ``direct``, ``galerkin`` and ``dircol`` carry their controls' terminal orientation error
    instead."""
    goal = np.asarray(task["goal"], dtype=float).reshape(3, 3)
    result = _attempt(task["method"], goal, task["N"])
    controls, control = result.pop("controls", None), result.pop("control", None)
    if task["phase"] == "sweep" and result["success"] and task["method"] in ACCURACY_METHODS:
        if task["method"] == "direct":
            hold = peers.zero_order_hold(controls, DURATION)
        elif task["method"] == "galerkin":
            hold = peers.first_order_hold(np.linspace(0.0, DURATION, len(controls)), controls)
        else:
            hold = control
        result["terminal_error_rad"] = peers.terminal_orientation_error(INERTIA, goal, hold, DURATION)[0]
    return result


def _key(task):
    return f"{task['phase']}/N={task['N']}/goal={task['goal_index']}/{task['method']}"


def _tasks(options, count, N, resolutions, sweep_count):
    tasks = [
        {"phase": "monte_carlo", "N": N, "goal_index": index, "method": method, "goal": goal.tolist()}
        for index, goal in enumerate(goals(count, options.seed))
        for method in MONTE_CARLO_METHODS
    ]
    sweep_goals = goals(sweep_count, options.seed + 1000)
    tasks += [
        {"phase": "sweep", "N": n, "goal_index": index, "method": method, "goal": goal.tolist()}
        for n in resolutions
        for method in SWEEP_METHODS
        for index, goal in enumerate(sweep_goals)
    ]
    return tasks


def _outcome(record):
    """The run's result, or a failed run carrying the batch's error (raised, timed out or crashed)."""
    if record["status"] == "ok":
        return record["result"]  # JSON: a non-finite float is null; the tables read only successful runs' numbers
    error = record["error"]
    return {
        "success": False,
        "time_s": float("nan"),
        "status": f"{error['type']}: {error['message']}",
        "unmeasured": True,
    }


def _milliseconds(seconds):
    """A median time for the progress lines: "no successful run" instead of NaN."""
    return f"{1e3 * seconds:.1f} ms" if np.isfinite(seconds) else "n/a (no successful run)"


def _figure(value, spec):
    """A figure for the progress lines, "n/a" where there was nothing to measure (NaN)."""
    return format(value, spec) if np.isfinite(value) else "n/a"


class _Progress:
    """The Monte Carlo's progress lines (every tenth of the goals done), fed with the batch's records."""

    def __init__(self, count, N):
        self.count, self.N, self.step, self.began = count, N, max(1, count // 10), time.perf_counter()
        self.methods_done, self.goals_done = {}, 0
        self.tally = {method: [0, 0] for method in MONTE_CARLO_METHODS}

    def __call__(self, record):
        phase, _, goal, method = record["key"].split("/")
        if phase != "monte_carlo":
            return
        self.tally[method][0] += bool(record["status"] == "ok" and record["result"]["success"])
        self.tally[method][1] += 1
        self.methods_done[goal] = self.methods_done.get(goal, 0) + 1
        if self.methods_done[goal] < len(MONTE_CARLO_METHODS):
            return
        self.goals_done += 1
        if self.goals_done % self.step == 0 or self.goals_done == self.count:
            rates = ", ".join(f"{m} {ok}/{runs}" for m, (ok, runs) in self.tally.items())
            print(
                f"  Monte Carlo N={self.N}: {self.goals_done}/{self.count} goals "
                f"({time.perf_counter() - self.began:.0f} s): {rates}",
                flush=True,
            )


def _monte_carlo(outcomes, count, N):
    table = {
        method: [outcomes[f"monte_carlo/N={N}/goal={index}/{method}"] for index in range(count)]
        for method in MONTE_CARLO_METHODS
    }
    summary = {method: _summary(runs) for method, runs in table.items()}
    for method in ("direct", "indirect", "hybrid"):
        summary[method]["time_ratio_vs_casadi"] = summary[method]["median_time_s"] / summary["casadi"]["median_time_s"]
    return summary


def _sweep(outcomes, resolutions, count):
    rows, costs = [], {}
    for N in resolutions:
        row = {"N": N}
        for method in SWEEP_METHODS:
            results = [outcomes[f"sweep/N={N}/goal={index}/{method}"] for index in range(count)]
            ok = [r for r in results if r["success"]]
            row[method] = {
                "success_rate": len(ok) / count,
                "median_time_s": float(np.median([r["time_s"] for r in ok])) if ok else float("nan"),
                "median_build_s": float(np.median([r.get("build_s", 0.0) for r in ok])) if ok else float("nan"),
                "median_iterations": float(np.median([r["iterations"] for r in ok])) if ok else float("nan"),
            }
            if method in ("direct", "galerkin"):
                costs[N, method] = [r.get("cost", np.nan) if r["success"] else np.nan for r in results]
            if method in ACCURACY_METHODS:
                errors = [r["terminal_error_rad"] for r in ok]
                row[method]["median_terminal_error_rad"] = float(np.median(errors)) if errors else float("nan")
        row["error_ratio_galerkin_vs_dircol"] = (
            row["galerkin"]["median_terminal_error_rad"] / row["dircol"]["median_terminal_error_rad"]
        )
        rows.append(row)
        print(
            f"  sweep N={N}: "
            + ", ".join(
                f"{m} {row[m]['success_rate']:.0%} {_milliseconds(row[m]['median_time_s'])}" for m in SWEEP_METHODS
            )
            + "; terminal error "
            + ", ".join(f"{m} {_figure(row[m]['median_terminal_error_rad'], '.2e')}" for m in ACCURACY_METHODS)
            + f" rad (galerkin/dircol {_figure(row['error_ratio_galerkin_vs_dircol'], '.2g')})",
            flush=True,
        )
    for method in ("direct", "galerkin"):
        finest = np.array(costs[resolutions[-1], method])
        for row in rows:
            ratio = np.array(costs[row["N"], method]) / finest - 1
            measured = ratio[np.isfinite(ratio)]  # goals solved at both N; none: no ratio (NaN, null in the file)
            row[method]["objective_convergence_ratio"] = float(np.mean(measured)) if len(measured) else float("nan")
    return rows


def plot(record, directory):
    """Fig. 2.2/2.3-style panels of the N sweep: objective convergence, runtime, terminal error."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dgmc_drake.viz.plots import save_png

    rows = record["sweep"]
    N = [row["N"] for row in rows]
    figure, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for method in ("direct", "galerkin"):
        axes[0].loglog(
            N[:-1], [abs(row[method]["objective_convergence_ratio"]) for row in rows[:-1]], "o-", label=method
        )
    axes[0].legend()
    axes[0].set(xlabel="N", ylabel="|J_N / J_Nmax − 1|", title="objective convergence (Fig. 2.2)")
    for method in SWEEP_METHODS:
        axes[1].loglog(N, [1e3 * row[method]["median_time_s"] for row in rows], "o-", label=method)
    axes[1].set(xlabel="N", ylabel="median solve time, ms", title="runtime (Fig. 2.3)")
    axes[1].legend()
    for method in ACCURACY_METHODS:
        axes[2].loglog(N, [row[method]["median_terminal_error_rad"] for row in rows], "o-", label=method)
    axes[2].set(xlabel="N", ylabel="terminal orientation error, rad", title="re-simulated on the continuous body")
    axes[2].legend()
    figure.tight_layout()
    path = save_png(figure, Path(directory) / "so3_monte_carlo.png", dpi=110)
    plt.close(figure)
    return path


def bench(options):
    runs, N, sweep_runs = options.runs, options.N, options.sweep_runs
    resolutions = sorted(set(options.sweep))
    if options.quick:
        runs, N, sweep_runs, resolutions = 4, 16, 2, [8, 16, 32]
    print(f"so3-monte-carlo: {runs} random goals at N = {N}, then {sweep_runs} goals at N = {resolutions}")
    tasks = _tasks(options, runs, N, resolutions, sweep_runs)
    parameters = {
        "runs": runs,
        "N": N,
        "sweep": resolutions,
        "sweep_runs": sweep_runs,
        "seed": options.seed,
        "inertia": INERTIA,
        "duration_s": DURATION,
        "goal_tolerance": GOAL_TOLERANCE,
    }
    records = batch.run_batch(
        run_task,
        tasks,
        keys=[_key(task) for task in tasks],
        name="so3-monte-carlo",
        parameters=parameters,
        on_record=_Progress(runs, N),
        **batch.options_of(options),
    )
    require_measured("so3-monte-carlo", records)
    outcomes = {record["key"]: _outcome(record) for record in records}
    monte_carlo = _monte_carlo(outcomes, runs, N)
    for method, row in monte_carlo.items():
        ratio = row.get("time_ratio_vs_casadi")
        ratio = f", {ratio:.2f}x CasADi's median" if ratio is not None and np.isfinite(ratio) else ""
        unmeasured = f", {row['unmeasured']} without a result (timeout, error or crash)" if row["unmeasured"] else ""
        print(
            f"  {method:>8}: success {row['successes']}/{row['runs']} ({100 * row['success_rate']:.1f} %), "
            f"median {_milliseconds(row['median_time_s'])}{ratio}{unmeasured}"
        )
    rows = _sweep(outcomes, resolutions, sweep_runs)
    record = {
        "benchmark": "so3-monte-carlo",
        "inertia": INERTIA,
        "duration_s": DURATION,
        "seed": options.seed,
        "monte_carlo": {"N": N, **monte_carlo},
        "sweep": rows,
    }
    return record
