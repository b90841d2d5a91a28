"""The nonholonomic relaxation homotopy on a unicycle (thesis Sec. 5.3.2, Fig. 5.5).

    dgmc run unicycle-homotopy [--N 30] [--duration 6] [--goal X Y THETA] [--solver snopt|ipopt]
                               [--out FILE] [--html FILE] [--meshcat]

The unicycle on SE(2) moves along its distribution 𝒟 = span{f₁ = turn, f₂ = forward}; f₃ = sideways is
orthogonal to it. Its velocities are driven by u = v̇ (a double integrator), minimum effort
Σ (h/2)|u_k|², from rest at the origin to rest at the goal (default (0, 1, 0): a parallel-parking
sidestep, which a unicycle can only make by manoeuvring).

The homotopy (Sec. 5.3.2): "continuously deform the holonomic solution by gradually removing the
degrees of freedom corresponding to f_j (j > c), keeping the boundary conditions fixed".
- The vehicle at λ is g_{k+1} = g_k cay(h ξ_k) with ξ = (v_turn, v_forward, v_side). All three
  velocities are actuated and bounded (|v| ≤ 3).
- The sideways one is priced by a penalty Σ (h/2) w(λ) v_side², w = (1 − λ)/λ.
- At λ = 1 the vehicle is fully holonomic (w = 0) and the problem is easy from the geodesic guess.
- As λ → 0 the sideways degree of freedom grows dearer without bound.
- The last stage, λ = 0, pins v_side = 0: the unicycle.
- λ sets cost coefficients and bounds per stage, so one program serves the whole chain
  (`solve_by_continuation`, adaptive steps).

The thesis prints the deformed system as q̇ = (1 − λ)Σ_{i≤c} v^i f_i + λ Σ_{i≤n} v̄^i f_i, with v̄ the
fixed holonomic solution. That form cannot leave λ = 1 from rest: there the path is v̄'s whatever v does,
so the first stage's optimum is v = 0, where the unicycle's linearisation has no sideways direction. The
sideways velocity scaled by λ (ξ = (v_turn, v_forward, λ v_side)) never trades the sidestep for a
manoeuvre. The penalty does (what was tried, and the measured chains: docs/homotopy.md).

For comparison, the unicycle problem (λ = 0) is solved directly from the same geodesic guess. The
result (the λ = 0 solution) is re-checked by replaying the unicycle's own velocities independently of
the program's configuration variables (g_{k+1} = g_k cay(h (v_turn, v_forward, 0)_k)). The record adds
the stages and the direct solve's outcome.
"""

import numpy as np
from pydrake.math import eq
from pydrake.solvers import MathematicalProgram

from dgmc_drake.homotopy import HomotopyFailure, relaxation_weight, solve_by_continuation
from dgmc_drake.lie import SE2, geodesic
from dgmc_drake.optimization.direct import run_solver
from dgmc_drake.programs import _dmoc, _scenes
from dgmc_drake.programs._options import finite_float, positive_float

SUMMARY = "a unicycle's optimal sidestep by relaxing its nonholonomic constraint (Sec. 5.3.2, Fig. 5.5)"
COMMON_OPTIONS = ("solver", "N", "out", "html", "meshcat")
SPEED_LIMIT = 3.0


def add_arguments(parser):
    parser.add_argument("--duration", type=positive_float, default=6.0, help="final time T, s (default 6)")
    parser.add_argument(
        "--goal",
        type=finite_float,
        nargs=3,
        default=(0.0, 1.0, 0.0),
        metavar=("X", "Y", "THETA"),
        help="goal pose, m and rad (default 0 1 0: a sidestep)",
    )


class UnicycleProgram:
    """Minimum-effort control of the relaxed unicycle as a MathematicalProgram: ξ = (v_turn, v_forward,
    v_side) with the sideways velocity penalised by (1 − λ)/λ, pinned to 0 at λ = 0 (module docstring);
    λ is set per stage with `set_lambda`."""

    def __init__(self, N, h, goal):
        self.N, self.h = N, h
        self.prog = prog = MathematicalProgram()
        self.g = prog.NewContinuousVariables(N, 4, "g")  # (cos θ, sin θ, x, y) of g_1..g_N
        self.v = prog.NewContinuousVariables(N + 1, 3, "v")
        self.u = prog.NewContinuousVariables(N, 3, "u")
        self.lam = prog.NewContinuousVariables(1, "lam")[0]
        self.lam_bound = prog.AddBoundingBoxConstraint(0.0, 0.0, self.lam)
        prog.AddBoundingBoxConstraint(np.zeros(3), np.zeros(3), self.v[0])
        prog.AddBoundingBoxConstraint(np.zeros(3), np.zeros(3), self.v[N])
        for row in self.v:
            prog.AddBoundingBoxConstraint(-SPEED_LIMIT, SPEED_LIMIT, row)
        self.side_bounds = [prog.AddBoundingBoxConstraint(-SPEED_LIMIT, SPEED_LIMIT, row[2]) for row in self.v[1:N]]
        self.side_costs = [
            prog.AddQuadraticCost(np.zeros((1, 1)), np.zeros(1), [v[2]], is_convex=True) for v in self.v[1:N]
        ]
        previous = np.eye(3)
        # numpy's object loops over Drake expressions leave the FPU's invalid flag set (no value is NaN)
        with np.errstate(invalid="ignore"):
            for i in range(N):
                c, s, x, y = self.g[i]
                current = np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]], dtype=object)
                step = SE2.unchecked.tau("cay").tau(h * self.body_velocity(i))
                # (cos θ, sin θ, x, y) of g_{i+1} = g_i cay(h ξ_i): the rotation's first column and the
                # translation. Its second column (−sin θ, cos θ) repeats the first; stated too, the rows
                # are linearly dependent and SNOPT's chain stalls (measured: docs/homotopy.md).
                residual = current - previous @ step
                prog.AddConstraint(
                    eq(np.array([residual[0, 0], residual[1, 0], residual[0, 2], residual[1, 2]]), np.zeros(4))
                )
                prog.AddConstraint(eq(self.v[i + 1] - self.v[i] - h * self.u[i], np.zeros(3)))
                prog.AddQuadraticCost(h * np.eye(3), np.zeros(3), self.u[i], is_convex=True)
                previous = current
        gx, gy, theta = goal
        prog.AddBoundingBoxConstraint(
            [np.cos(theta), np.sin(theta), gx, gy], [np.cos(theta), np.sin(theta), gx, gy], self.g[N - 1]
        )

    def body_velocity(self, i):
        """ξ_i: the segment's mean node velocity (the trapezoid of the double integrator)."""
        return (self.v[i] + self.v[i + 1]) / 2

    def set_lambda(self, lam):
        """The stage at λ: penalty w = (1 − λ)/λ on v_side (λ > 0), or v_side pinned to 0 (λ = 0)."""
        self.lam_bound.evaluator().set_bounds([lam], [lam])
        weight = relaxation_weight(lam)
        limit = 0.0 if lam == 0 else SPEED_LIMIT
        for cost, bound in zip(self.side_costs, self.side_bounds):
            cost.evaluator().UpdateCoefficients(np.array([[self.h * weight]]), np.zeros(1))
            bound.evaluator().set_bounds([-limit], [limit])

    def set_guess(self, g, v, u):
        self.prog.SetInitialGuess(self.g, np.array([[G[0, 0], G[1, 0], G[0, 2], G[1, 2]] for G in g[1:]]))
        self.prog.SetInitialGuess(self.v, v)
        self.prog.SetInitialGuess(self.u, u)
        self.prog.SetInitialGuess(self.lam, 0.0)

    def solve(self, solver="snopt", initial_guess=None, solver_options=None, tolerance=1e-6):
        if initial_guess is not None:
            self.set_guess(*initial_guess)
        result, elapsed, iterations, violation, success, status = run_solver(
            self.prog, solver, solver_options, tolerance
        )
        return _Solution(
            success, status, iterations, elapsed, float(result.get_optimal_cost()), violation, result, self
        )

    def configurations(self, result):
        g = [np.eye(3)]
        for c, s, x, y in result.GetSolution(self.g):
            g.append(np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]]))
        return np.array(g)


class _Solution:
    def __init__(self, success, status, iterations, solve_time_s, cost, violation, result, program):
        self.success, self.status, self.iterations, self.solve_time_s = success, status, iterations, solve_time_s
        self.cost, self.max_constraint_violation, self.result, self.program = cost, violation, result, program


def geodesic_guess(N, h, goal, wiggle=0.2):
    """Configurations along the geodesic to the goal, node velocities from its body velocities plus a
    small turn rate ``wiggle``·sin(πt/T) that breaks the left–right symmetry of a sidestep (on the
    symmetric branch the gradient toward turning either way is zero, and the solver never leaves it),
    controls by differences."""
    g, xi = geodesic(SE2, np.eye(3), np.zeros(3), _pose(*goal), np.zeros(3), N, h, "cay")
    v = np.zeros((N + 1, 3))
    v[1:N] = (xi[:-1] + xi[1:]) / 2
    v[:, 0] += wiggle * np.sin(np.pi * np.arange(N + 1) / N)
    g = [np.eye(3)]  # the configurations these velocities reach (they miss the goal by the wiggle)
    for a, b in zip(v[:-1], v[1:]):
        g.append(g[-1] @ SE2.cay(h * (a + b) / 2))
    return np.array(g), v, np.diff(v, axis=0) / h


def _pose(x, y, theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def replay(v, h):
    """The unicycle's own path from its node velocities (turn, forward): g_{k+1} = g_k cay(h ξ_k) with
    ξ_k = the segment's mean (turn, forward, 0). Independent of the program's variables."""
    g = [np.eye(3)]
    for a, b in zip(v[:-1], v[1:]):
        w = (a + b) / 2
        g.append(g[-1] @ SE2.cay(h * np.array([w[0], w[1], 0.0])))
    return np.array(g)


def run(options):
    program = "unicycle-homotopy"
    N = options.N or 30
    h = options.duration / N
    goal = tuple(options.goal)
    unicycle = UnicycleProgram(N, h, goal)

    try:
        chain = solve_by_continuation(
            unicycle,
            unicycle.set_lambda,
            options.solver,
            initial_guess=geodesic_guess(N, h, goal),
            progress=_scenes.log_stage,
            step=0.2,
        )
        solution, stages, failure = chain.solution, chain.stages, None
    except HomotopyFailure as error:
        stages, failure = error.stages, str(error)
        accepted = [s for s in stages if s.success]
        if not accepted:  # a request the relaxed vehicle cannot meet either (e.g. out of its speed limits)
            raise ValueError(
                f"the holonomic problem (λ = 1) has no solution from the geodesic guess: {stages[0].status}"
            ) from None
        solution = accepted[-1].solution
    stages_g = [(s.lam, unicycle.configurations(s.solution.result)) for s in stages if s.success]
    g_bar = stages_g[0][1]
    # the direct solve for comparison: λ = 0 from the same guess
    direct_program = UnicycleProgram(N, h, goal)
    direct_program.set_lambda(0.0)
    direct = direct_program.solve(options.solver, initial_guess=geodesic_guess(N, h, goal))
    v = solution.result.GetSolution(unicycle.v)
    g = replay(v[:, :2], h)
    miss = float(np.abs(g[-1] - _pose(*goal)).max())
    success = bool(failure is None and solution.success and miss <= _dmoc.GOAL_TOLERANCE)
    status = solution.status if failure is None else f"homotopy failed: {failure}"
    if failure is None and not miss <= _dmoc.GOAL_TOLERANCE:
        status += f"; the unicycle's replay misses the goal by {miss:.3g}"
    total = sum(s.solve_time_s for s in stages)
    print(
        f"{program}: N={N} {options.solver}: {status}; {len(stages)} stages, {total:.2f} s in all, "
        f"cost {solution.cost:.5g}, "
        f"replay goal error {miss:.2e}"
    )
    direct_replay = replay(direct.result.GetSolution(direct_program.v)[:, :2], h)
    direct_miss = float(np.abs(direct_replay[-1] - _pose(*goal)).max())
    print(
        f"{program}: the direct solve from the geodesic guess: {direct.status}; {direct.iterations} iterations, "
        f"{direct.solve_time_s:.2f} s, cost {direct.cost:.5g}, replay goal error {direct_miss:.2e}"
    )
    result = {
        "vehicle": "unicycle",
        "group": "SE2",
        "map": "cay",
        "force_rule": "trapezoid",
        "solver": options.solver,
        "success": success,
        "status": status,
        "iterations": int(sum(max(s.iterations, 0) for s in stages)),
        "solve_time_s": total,
        "N": N,
        "time": h * np.arange(N + 1),
        "configurations": g.reshape(N + 1, 9),
        "velocities": v[:, :2],
        "controls": solution.result.GetSolution(unicycle.u)[:, :2],
        "cost": solution.cost,
        "max_constraint_violation": solution.max_constraint_violation,
        "min_clearance": None,
        "parameters": {"speed_limit": SPEED_LIMIT, "h": h},
        "scene": None,
        "goal": list(goal),
        "resimulation_error": miss,
        "goal_tolerance": _dmoc.GOAL_TOLERANCE,
        "holonomic_configurations": g_bar.reshape(N + 1, 9),
        "homotopy": [s.record() for s in stages],
        "direct": {
            "success": bool(direct.success and direct_miss <= _dmoc.GOAL_TOLERANCE),
            "status": direct.status,
            "iterations": direct.iterations,
            "solve_time_s": direct.solve_time_s,
            "cost": direct.cost,
            "replay_goal_error": direct_miss,
        },
    }
    _show(options, stages_g, g)
    return result


def _show(options, stages, g):
    if not (options.meshcat or options.html):
        return
    from dgmc_drake.viz.meshcat_draw import publish, start_meshcat
    from dgmc_drake.viz.scene_draw import draw_path

    meshcat = start_meshcat()
    for i, (lam, configurations) in enumerate(stages):
        shade = 0.2 + 0.6 * lam
        draw_path(
            meshcat,
            f"/unicycle/stage_{i}",
            configurations,
            planar=True,
            color=(shade, shade, 1.0 - 0.5 * lam, 1.0),
            width=2.0,
        )
    draw_path(meshcat, "/unicycle/solution", g, planar=True, color=(0.9, 0.2, 0.1, 1.0), width=4.0)
    publish(meshcat, options.html, options.meshcat)
