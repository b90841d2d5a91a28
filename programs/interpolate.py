"""Initial-guess trajectories between two rest states by geodesic or Lie-algebra quadratic
interpolation (thesis Sec. 2.9.1), re-checked by an independent reconstruction."""

import time

import numpy as np
import scipy.linalg

from dgmc_drake.lie import SE2, SE3, SO3, MatrixGroup, geodesic, quadratic
from dgmc_drake.programs._options import positive_float

SUMMARY = "geodesic / Lie-algebra quadratic initial trajectories on SO(3), SE(2), SE(3) (Sec. 2.9.1)"
COMMON_OPTIONS = ("N", "seed", "out", "html", "meshcat")

GROUPS = {"so3": SO3, "se2": SE2, "se3": SE3}
DEFAULT_GOALS = {
    # (rotation vector or angle, translation): a 120° turn about a tilted axis and a displacement.
    "so3": np.array([1.2, -0.8, 1.5]),
    "se2": np.array([2.0, 8.0, 4.0]),
    "se3": np.array([1.2, -0.8, 1.5, 10.0, 5.0, 3.0]),
}


def add_arguments(parser):
    parser.add_argument("--group", choices=sorted(GROUPS), default="se3", help="configuration group (default se3)")
    parser.add_argument("--method", choices=("geodesic", "quadratic"), default="quadratic")
    parser.add_argument("--map", choices=("cay", "exp"), default="exp", dest="tau", help="τ (default exp)")
    parser.add_argument("--duration", type=positive_float, default=10.0, help="final time T in seconds (default 10)")


def _goal(group_name, seed):
    if seed == 0:
        return DEFAULT_GOALS[group_name]
    rng = np.random.default_rng(seed)
    goal = rng.uniform(-1.0, 1.0, size=DEFAULT_GOALS[group_name].shape) * np.abs(DEFAULT_GOALS[group_name])
    return goal


def _independent_endpoint(group, g0, xi, h, tau):
    """g_N by a second method: scipy's expm, or the generic Cayley map of `MatrixGroup`."""
    generic = MatrixGroup(group.basis, name=f"generic {group.name}")
    g = g0.copy()
    for x in xi:
        step = scipy.linalg.expm(generic.hat(h * x)) if tau == "exp" else generic.cay(h * x)
        g = g @ step
    return g


def run(options):
    group = GROUPS[options.group]
    N = options.N or 40
    h = options.duration / N
    start, goal = group.identity(), group.exp(_goal(options.group, options.seed))
    rest = np.zeros(group.dim)
    began = time.perf_counter()
    interpolate = geodesic if options.method == "geodesic" else quadratic
    g, xi = interpolate(group, start, rest, goal, rest, N, h, options.tau)
    elapsed = time.perf_counter() - began
    violation = float(np.max(np.abs(_independent_endpoint(group, start, xi, h, options.tau) - goal)))
    violation = max(violation, float(np.max(np.abs(xi[0]))), float(np.max(np.abs(xi[-1]))))
    success = violation < 1e-9
    if options.meshcat or options.html:
        from dgmc_drake.viz.meshcat_draw import draw_trajectory, hold, start_meshcat, write_html

        meshcat = start_meshcat()
        draw_trajectory(meshcat, "/interpolation", g)
        if options.html:
            write_html(meshcat, options.html)
            print(f"wrote {options.html}")
        if options.meshcat:
            hold(meshcat)
    return {
        "vehicle": "kinematic rigid body",
        "group": group.name,
        "map": options.tau,
        "force_rule": "none",
        "solver": "none",
        "success": success,
        "status": f"boundary conditions met to {violation:.2e} (independent reconstruction)",
        "iterations": 0,
        "solve_time_s": elapsed,
        "N": N,
        "time": h * np.arange(N + 1),
        "configurations": g,
        "velocities": xi,
        "controls": [],
        # Squared discrete acceleration Σ h |(ξ_{k+1} − ξ_k)/h|²: what the quadratic interpolant keeps small.
        "cost": float(np.sum(np.diff(xi, axis=0) ** 2) / h),
        "max_constraint_violation": violation,
        "min_clearance": None,
        "parameters": {
            "method": options.method,
            "duration": options.duration,
            "h": h,
            "goal": _goal(options.group, options.seed),
        },
        "scene": None,
    }
