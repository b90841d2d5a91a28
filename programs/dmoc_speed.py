"""Benchmark: how fast DMOC solves, side by side with its peers and with an earlier revision of itself.

    dgmc bench dmoc-speed [--goals 10] [--N 64] [--canyon-runs 2] [--monte-carlo 500]
                          [--sweep 8,16,32,64,128] [--sweep-goals 5] [--reference REV | --no-reference]
                          [--plots DIR] [--out FILE.json] [--quick]

Every section interleaves its methods case by case in one run, so that load on the machine falls on all
of them alike; ratios are what to read, absolute times on a shared 2-core machine mean little.

- ``so3``: the rest-to-rest reorientation of the rigid body 𝕀 = diag(1, 2, 3) in T = 1 s at N = ``--N``
  (default 64), ``--goals`` seeded uniformly random goals (seed 1):
  - ours: `DmocProblem` (τ = cay, midpoint rule) built and solved with its default settings (SNOPT):
    build (the constructor), solve (`solve`: initial guess and solver call), their sum;
  - the reference: the same calls on the revision ``--reference`` (default `REFERENCE`, the last one
    before the transcription core), checked out from git into a temporary folder and run in a child
    process (`_dmoc_cases` serves the cases there; the package it imports is checked to be that tree's);
  - CasADi + IPOPT with its exact Hessian, the same discrete problem from the same guess, its solver
    built once per N (`_so3_peers.casadi_dmoc`);
  - Crocoddyl's FDDP on RK4 with a soft terminal cost (`_so3_peers.crocoddyl_fddp`), when Crocoddyl
    imports (``pip install crocoddyl``; it is not a dependency).
  Every solve is re-checked: ours and the reference's controls re-simulated by the vehicle's integrator
  onto the goal (1e-6), CasADi's constraints in numpy, Crocoddyl's terminal state.
- ``canyon``: the main job (`helicopter-canyon` at its defaults), ours and the reference in turn,
  ``--canyon-runs`` times each: solve time, cost, clearance, re-simulated goal error, and the cost of one
  evaluation (with gradients) of the dynamics constraints against the clearance constraints.
- Where SNOPT's time goes (``snopt_split``: the first SO(3) goal and the first canyon run solved once
  more with SNOPT's timers): its own time (the active-set QP subproblems, factorisations, quasi-Newton
  updates) against the function evaluations, and how many of each.
- ``monte_carlo``: the Monte Carlo of `so3-monte-carlo` at N = 100 over ``--monte-carlo`` goals (seed 1),
  serially in this process: our direct method, the hybrid (indirect, failures seeded by the direct
  method) and CasADi; solver-call times, as that benchmark reports them.
- ``sweep``: over the resolutions ``--sweep``, ``--sweep-goals`` goals each: the solve time and the
  terminal orientation error of each method's controls re-simulated on the continuous body
  (`_so3_peers.terminal_orientation_error`): ours under the midpoint rule and the Galerkin rule (s = 2
  and 3, solved to feasibility 1e-11 as in `so3-monte-carlo`), CasADi, Drake's DirectCollocation (also at
  1e-11) and Crocoddyl. It gives the Galerkin rule's time per knot against DirectCollocation's, and the
  work-precision table: at each accuracy 1e-2..1e-8 rad, the fastest method to reach it (the fastest of
  its resolutions whose median error is at most that).

The record's ``targets`` compares the measurements with the targets of the speed work (docs/cli.md).
``--quick`` runs a small version of every section (for tests), not a measurement.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dgmc_drake.limits import MAX_SEGMENTS
from dgmc_drake.programs import _dmoc_cases as cases
from dgmc_drake.programs import _so3_peers as peers
from dgmc_drake.programs import so3_monte_carlo
from dgmc_drake.programs._options import bounded_int, count, number_list, optional_count

SUMMARY = "DMOC speed: ours vs CasADi, Crocoddyl and an earlier revision; the canyon; Galerkin vs DirectCollocation"
REFERENCE = "2b1a10c"
"""The last revision whose DMOC constraints were symbolic expressions (before the transcription core)."""
ACCURACY_LEVELS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
SWEEP_METHODS = ("midpoint", "galerkin2", "galerkin3", "casadi", "dircol", "crocoddyl")
OURS = ("midpoint", "galerkin2", "galerkin3")


def add_arguments(parser):
    parser.add_argument("--goals", type=count, default=10, help="SO(3) goals at --N (default 10)")
    parser.add_argument(
        "--N", type=bounded_int(4, MAX_SEGMENTS), default=64, help="resolution of the SO(3) section (default 64)"
    )
    parser.add_argument(
        "--canyon-runs", type=optional_count, default=2, help="canyon solves per implementation (default 2; 0 skips)"
    )
    parser.add_argument(
        "--monte-carlo", type=optional_count, default=500, help="Monte Carlo goals at N = 100 (default 500; 0 skips)"
    )
    parser.add_argument(
        "--sweep",
        type=number_list(bounded_int(4, MAX_SEGMENTS)),
        default="8,16,32,64,128",
        help="resolutions of the sweep (default 8,16,32,64,128)",
    )
    parser.add_argument(
        "--sweep-goals", type=optional_count, default=5, help="goals per resolution in the sweep (default 5; 0 skips)"
    )
    parser.add_argument(
        "--reference",
        default=None,
        help=f"git revision of the reference implementation (default {REFERENCE}; "
        "without a git checkout the default is skipped, an explicit one is an error)",
    )
    parser.add_argument("--no-reference", action="store_true", help="skip the reference implementation")


# ---------------------------------------------------------------------- the reference implementation
class Reference:
    """The cases of `_dmoc_cases` served by a child process that imports the toolkit of one git revision,
    checked out into a temporary folder laid out as an installed package."""

    def __init__(self, revision):
        root = Path(__file__).resolve().parent.parent
        if not (root / ".git").exists():
            raise RuntimeError(f"no git checkout at {root}: the reference needs the repository (or --no-reference)")
        self.folder = Path(tempfile.mkdtemp(prefix="dgmc-reference-"))
        try:
            archive = subprocess.run(
                ["git", "-C", str(root), "archive", revision, "dgmc_drake", "programs", "scenes"],
                check=True,
                capture_output=True,
            ).stdout
            subprocess.run(["tar", "-x", "-C", str(self.folder)], input=archive, check=True)
        except subprocess.CalledProcessError as error:
            shutil.rmtree(self.folder, ignore_errors=True)
            raise RuntimeError(f"git archive {revision}: {error.stderr.decode(errors='replace').strip()}") from None
        package = self.folder / "dgmc_drake"
        for name in ("programs", "scenes"):  # the layout pyproject.toml's package-dir gives an install
            shutil.move(str(self.folder / name), str(package / name))
        self.revision = revision
        environment = {**os.environ, "PYTHONPATH": str(self.folder)}
        self.process = subprocess.Popen(
            [sys.executable, str(Path(cases.__file__))],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env=environment,
            cwd=str(self.folder),
        )
        ready = json.loads(self.process.stdout.readline() or "{}")
        if not str(ready.get("package", "")).startswith(str(package)):
            self.close()
            raise RuntimeError(f"the reference process imported {ready.get('package')!r}, not the tree of {revision}")

    def __call__(self, case, **arguments):
        self.process.stdin.write(json.dumps({"case": case, **arguments}) + "\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"the reference process ({self.revision}) ended")
        return json.loads(line)

    def close(self):
        if self.process.poll() is None:
            self.process.stdin.close()
            self.process.wait(timeout=60)
        shutil.rmtree(self.folder, ignore_errors=True)


# ---------------------------------------------------------------------- sections
def _median(values):
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(values)) if values else None


def _ratio(a, b):
    return None if a is None or b is None or not b else a / b


def _casadi(goal, N):
    solution = peers.casadi_dmoc(cases.INERTIA, goal, N, cases.DURATION)
    return {
        "solve_ms": 1e3 * solution.solve_time_s,
        "cost": solution.cost,
        "success": solution.success,
        "iterations": solution.iterations,
        "status": solution.status,
    }


def _crocoddyl(goal, N):
    solution = peers.crocoddyl_fddp(cases.INERTIA, goal, N, cases.DURATION)
    return {
        "solve_ms": 1e3 * solution.solve_time_s,
        "cost": solution.cost,
        "success": solution.success,
        "iterations": solution.iterations,
        "status": solution.status,
        "u": solution.details["u"],
    }


def so3_section(goals, N, reference, crocoddyl):
    runs = {"ours": [], "reference": [], "casadi": [], "crocoddyl": []}
    peers.casadi_dmoc(cases.INERTIA, goals[0], N, cases.DURATION)  # builds CasADi's solver for N once
    cases.so3(goals[0], N)  # imports and first-call costs, not measured
    if reference is not None:
        reference("so3", goal=goals[0].tolist(), N=N)
    for index, goal in enumerate(goals):
        runs["ours"].append(cases.so3(goal, N))
        if reference is not None:
            runs["reference"].append(reference("so3", goal=goal.tolist(), N=N))
        runs["casadi"].append(_casadi(goal, N))
        if crocoddyl:
            run = _crocoddyl(goal, N)
            run.pop("u")
            runs["crocoddyl"].append(run)
        line = ", ".join(
            f"{name} {run[-1].get('build_ms', 0) + run[-1]['solve_ms']:.0f} ms" for name, run in runs.items() if run
        )
        print(f"  so3 goal {index}: {line}", flush=True)
    splits = {"ours": cases.so3(goals[0], N, split=True)["snopt"]}  # where SNOPT's time goes, on the first goal
    if reference is not None:
        splits["reference"] = reference("so3", goal=goals[0].tolist(), N=N, split=True)["snopt"]
    summary = {}
    for name, rows in runs.items():
        if not rows:
            continue
        row = {
            "runs": len(rows),
            "successes": sum(bool(r.get("success")) for r in rows),
            "median_solve_ms": _median([r["solve_ms"] for r in rows]),
        }
        if name in splits:
            row["snopt_split_first_goal"] = splits[name]
        if "build_ms" in rows[0]:
            row["median_build_ms"] = _median([r["build_ms"] for r in rows])
            row["median_total_ms"] = _median([r["build_ms"] + r["solve_ms"] for r in rows])
            row["median_solver_ms"] = _median([r["solver_ms"] for r in rows])
            row["median_build_over_solve"] = _median([r["build_ms"] / r["solve_ms"] for r in rows])
            row["median_iterations"] = _median([r["iterations"] for r in rows])
        else:
            row["median_total_ms"] = row["median_solve_ms"]
        summary[name] = row
    casadi = summary["casadi"]["median_solve_ms"]
    for row in summary.values():
        row["total_vs_casadi"] = _ratio(row["median_total_ms"], casadi)
    if runs["reference"]:
        summary["ours"]["speedup_vs_reference"] = (
            _median([r["build_ms"] + r["solve_ms"] for r in runs["reference"]]) / summary["ours"]["median_total_ms"]
        )
        summary["ours"]["max_relative_cost_difference_vs_reference"] = max(
            abs(a["cost"] - b["cost"]) / abs(b["cost"]) for a, b in zip(runs["ours"], runs["reference"])
        )
    summary["ours"]["max_relative_cost_difference_vs_casadi"] = max(
        abs(a["cost"] - b["cost"]) / abs(b["cost"]) for a, b in zip(runs["ours"], runs["casadi"])
    )
    return {"N": N, "goals": len(goals), "methods": summary, "runs": runs}


def canyon_section(runs, reference):
    rows = {"ours": [], "reference": []}
    for index in range(runs):
        rows["ours"].append(cases.canyon(split=index == 0))
        if reference is not None:
            rows["reference"].append(reference("canyon", split=index == 0))
        print(
            "  canyon run {}: {}".format(
                index,
                ", ".join(
                    f"{name} {r[-1]['solve_ms'] / 1e3:.1f} s (cost {r[-1].get('cost', float('nan')):.4f})"
                    for name, r in rows.items()
                    if r
                ),
            ),
            flush=True,
        )
    summary = {}
    for name, items in rows.items():
        if not items:
            continue
        evaluation = [r["evaluation"] for r in items if "evaluation" in r]
        summary[name] = {
            "runs": len(items),
            "successes": sum(bool(r.get("success")) for r in items),
            "median_solve_s": _median([r["solve_ms"] / 1e3 for r in items]),
            "median_iterations": _median([r["iterations"] for r in items]),
            "cost": items[-1].get("cost"),
            "min_clearance": items[-1].get("min_clearance"),
            "goal_error": items[-1].get("goal_error"),
            "dynamics_ms": _median([e["dynamics_ms"] for e in evaluation]),
            "clearance_ms": _median([e["clearance_ms"] for e in evaluation]),
        }
        summary[name]["dynamics_over_clearance"] = _ratio(summary[name]["dynamics_ms"], summary[name]["clearance_ms"])
        summary[name]["snopt_split_first_run"] = items[0].get("snopt")
    if rows["reference"]:
        summary["ours"]["speedup_vs_reference"] = _ratio(
            summary["reference"]["median_solve_s"], summary["ours"]["median_solve_s"]
        )
        summary["ours"]["relative_cost_difference_vs_reference"] = abs(
            summary["ours"]["cost"] - summary["reference"]["cost"]
        ) / abs(summary["reference"]["cost"])
    return {"summary": summary, "runs": rows}


def monte_carlo_section(goals):
    methods = {"direct": so3_monte_carlo._direct, "hybrid": so3_monte_carlo._hybrid, "casadi": so3_monte_carlo._casadi}
    runs = {name: [] for name in methods}
    for index, goal in enumerate(goals):
        for name, method in methods.items():
            try:
                result = method(goal, 100)
            except Exception as error:  # a crash is a failed run
                result = {"success": False, "time_s": float("nan"), "status": f"{type(error).__name__}: {error}"}
            result.pop("controls", None)
            runs[name].append(result)
        if (index + 1) % 50 == 0 or index + 1 == len(goals):
            print(f"  monte carlo: {index + 1}/{len(goals)} goals", flush=True)
    summary = {}
    for name, rows in runs.items():
        ok = [r["time_s"] for r in rows if r["success"]]
        failures = [
            {"goal": index, "status": r["status"], "goal_error": r.get("goal_error")}
            for index, r in enumerate(rows)
            if not r["success"]
        ]
        summary[name] = {
            "runs": len(rows),
            "successes": len(ok),
            "median_ms": 1e3 * float(np.median(ok)) if ok else None,
            "p90_ms": 1e3 * float(np.percentile(ok, 90)) if ok else None,
            "failures": failures[:10],
        }
    for row in summary.values():
        row["median_vs_casadi"] = _ratio(row["median_ms"], summary["casadi"]["median_ms"])
        row["p90_vs_casadi"] = _ratio(row["p90_ms"], summary["casadi"]["p90_ms"])
    return {"N": 100, "goals": len(goals), "methods": summary}


def _sweep_run(method, goal, N):
    """(solve time in ms, terminal error in rad, success) of one method at one goal and N."""
    if method in OURS:
        options = {} if method == "midpoint" else {"force_rule": "galerkin", "stages": int(method[-1])}
        solver_options = None if method == "midpoint" else so3_monte_carlo.ACCURACY_SNOPT_OPTIONS
        result = so3_monte_carlo._direct(goal, N, solver_options, **options)
        controls = result["controls"]
        hold = (
            peers.zero_order_hold(controls)
            if method == "midpoint"
            else peers.first_order_hold(np.linspace(0, 1, len(controls)), controls)
        )
        time_s, success = result["time_s"], result["success"]
    elif method == "casadi":
        solution = peers.casadi_dmoc(cases.INERTIA, goal, N, cases.DURATION)
        hold, time_s, success = peers.zero_order_hold(solution.details["u"]), solution.solve_time_s, solution.success
    elif method == "dircol":
        result = so3_monte_carlo._dircol(goal, N)
        hold, time_s, success = result["control"], result["time_s"], result["success"]
    else:
        solution = peers.crocoddyl_fddp(cases.INERTIA, goal, N, cases.DURATION)
        hold, time_s, success = peers.zero_order_hold(solution.details["u"]), solution.solve_time_s, solution.success
    error = peers.terminal_orientation_error(cases.INERTIA, goal, hold, cases.DURATION)[0] if success else None
    return 1e3 * time_s, error, success


def sweep_section(resolutions, goals, crocoddyl):
    methods = [m for m in SWEEP_METHODS if crocoddyl or m != "crocoddyl"]
    table = []
    for N in resolutions:
        runs = {m: [] for m in methods}
        for goal in goals:
            for method in methods:
                runs[method].append(_sweep_run(method, goal, N))
        row = {"N": N}
        for method, items in runs.items():
            row[method] = {
                "median_ms": _median([t for t, _, ok in items if ok]),
                "median_error_rad": _median([e for _, e, ok in items if ok]),
                "successes": sum(ok for _, _, ok in items),
                "runs": len(items),
            }
        row["galerkin3_over_dircol_time"] = _ratio(row["galerkin3"]["median_ms"], row["dircol"]["median_ms"])
        table.append(row)
        print(
            f"  sweep N={N}: "
            + ", ".join(
                f"{m} {row[m]['median_ms']:.0f} ms / {row[m]['median_error_rad'] or float('nan'):.1e} rad"
                for m in methods
                if row[m]["median_ms"] is not None
            ),
            flush=True,
        )
    fastest = []
    for level in ACCURACY_LEVELS:
        best = {}
        for method in methods:
            times = [
                row[method]["median_ms"]
                for row in table
                if row[method]["median_error_rad"] is not None and row[method]["median_error_rad"] <= level
            ]
            if times:
                best[method] = min(times)
        winner = min(best, key=best.get) if best else None
        fastest.append({"accuracy_rad": level, "fastest": winner, "times_ms": best, "ours_fastest": winner in OURS})
    return {"goals": len(goals), "rows": table, "work_precision": fastest}


def targets(record):
    """The measured values against the speed targets (docs/cli.md); a target whose section did not run is absent."""
    found = {}

    def add(name, value, limit, better="below"):
        if value is not None:
            found[name] = {
                "value": value,
                "target": limit,
                "met": bool(value <= limit if better == "below" else value >= limit),
            }

    so3 = record.get("so3", {}).get("methods", {})
    if "ours" in so3:
        add("so3 build+solve / CasADi solve", so3["ours"]["total_vs_casadi"], 2.0)
        add("so3 build / solve", so3["ours"]["median_build_over_solve"], 0.10)
        add("so3 goals solved", so3["ours"]["successes"] / so3["ours"]["runs"], 1.0, "above")
    monte_carlo = record.get("monte_carlo", {}).get("methods", {})
    if monte_carlo:
        add("monte carlo direct median / CasADi", monte_carlo["direct"]["median_vs_casadi"], 3.0)
        add(
            "monte carlo hybrid success",
            monte_carlo["hybrid"]["successes"] / max(monte_carlo["hybrid"]["runs"], 1),
            1.0,
            "above",
        )
        add("monte carlo hybrid median / CasADi", monte_carlo["hybrid"]["median_vs_casadi"], 0.5)
        add("monte carlo hybrid p90 / CasADi p90", monte_carlo["hybrid"]["p90_vs_casadi"], 1.0)
    canyon = record.get("canyon", {}).get("summary", {})
    if "ours" in canyon:
        add("canyon speed-up over the reference", canyon["ours"].get("speedup_vs_reference"), 8.0, "above")
        add("canyon dynamics / clearance evaluation", canyon["ours"]["dynamics_over_clearance"], 0.5)
        add("canyon cost vs reference (relative)", canyon["ours"].get("relative_cost_difference_vs_reference"), 1e-4)
        add("canyon re-simulated goal error", canyon["ours"]["goal_error"], 1e-4)
    sweep = record.get("sweep", {})
    if sweep:
        ratios = [
            row["galerkin3_over_dircol_time"] for row in sweep["rows"] if row["galerkin3_over_dircol_time"] is not None
        ]
        add("Galerkin (s = 3) / DirectCollocation time per knot, worst N", max(ratios) if ratios else None, 2.0)
        wins = [level["ours_fastest"] for level in sweep["work_precision"] if level["fastest"] is not None]
        add("accuracies where one of ours is fastest (fraction)", sum(wins) / len(wins) if wins else None, 1.0, "above")
    return found


def bench(options):
    N, goal_count, canyon_runs, monte_carlo_goals = options.N, options.goals, options.canyon_runs, options.monte_carlo
    resolutions = sorted(set(options.sweep))
    sweep_goals = options.sweep_goals
    if options.quick:
        N, goal_count, canyon_runs, monte_carlo_goals, resolutions, sweep_goals = 16, 2, 0, 2, [8, 16], 1
    crocoddyl = peers.crocoddyl_available()
    reference, revision = None, options.reference or REFERENCE
    if not options.no_reference:
        try:
            reference = Reference(revision)
        except RuntimeError as error:
            if options.reference is not None:
                raise ValueError(f"--reference {options.reference!r}: {error}") from None
            print(f"dmoc-speed: no reference implementation: {error}")
    record = {
        "benchmark": "dmoc-speed",
        "reference": None if reference is None else revision,
        "crocoddyl": crocoddyl,
        "date": time.strftime("%Y-%m-%d"),
        "cpus": os.cpu_count(),
    }
    try:
        goals = so3_monte_carlo.goals(goal_count, 1)
        print(
            f"dmoc-speed: SO(3) at N = {N}, {goal_count} goals" + ("" if reference is None else f", against {revision}")
        )
        record["so3"] = so3_section(goals, N, reference, crocoddyl)
        if canyon_runs:
            print(f"dmoc-speed: the canyon, {canyon_runs} run(s) each")
            record["canyon"] = canyon_section(canyon_runs, reference)
    finally:
        if reference is not None:
            reference.close()
    if monte_carlo_goals:
        print(f"dmoc-speed: the Monte Carlo at N = 100, {monte_carlo_goals} goals")
        record["monte_carlo"] = monte_carlo_section(so3_monte_carlo.goals(monte_carlo_goals, 1))
    if sweep_goals and resolutions:
        print(f"dmoc-speed: the sweep over N = {resolutions}, {sweep_goals} goal(s) each")
        record["sweep"] = sweep_section(resolutions, so3_monte_carlo.goals(sweep_goals, 1), crocoddyl)
    record["targets"] = targets(record)
    for name, target in record["targets"].items():
        print(f"  {'met ' if target['met'] else 'MISS'} {name}: {target['value']:.3g} (target {target['target']:g})")
    return record


def plot(record, directory):
    """dmoc_speed.png: median solve time against N per method, and time against terminal error (the
    work-precision diagram), from the sweep."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dgmc_drake.viz.plots import save_png

    sweep = record.get("sweep")
    if not sweep:
        return []
    rows = sweep["rows"]
    methods = [m for m in SWEEP_METHODS if m in rows[0]]
    figure, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for method in methods:
        N = [row["N"] for row in rows if row[method]["median_ms"] is not None]
        times = [row[method]["median_ms"] for row in rows if row[method]["median_ms"] is not None]
        axes[0].loglog(N, times, "o-", label=method)
        pairs = [
            (row[method]["median_error_rad"], row[method]["median_ms"])
            for row in rows
            if row[method]["median_ms"] is not None and row[method]["median_error_rad"]
        ]
        if pairs:
            axes[1].loglog(*zip(*pairs), "o-", label=method)
    axes[0].set(xlabel="N", ylabel="median solve time, ms", title="SO(3) reorientation: time against N")
    axes[1].set(
        xlabel="terminal orientation error, rad (re-simulated on the continuous body)",
        ylabel="median solve time, ms",
        title="work-precision",
    )
    axes[1].invert_xaxis()
    for axis in axes:
        axis.legend(fontsize=8)
    figure.tight_layout()
    path = save_png(figure, Path(directory) / "dmoc_speed.png", dpi=110)
    plt.close(figure)
    return [path]
