"""Benchmark: plans flown closed loop in gusts: open loop against TVLQR against DMOC model-predictive control.

    dgmc bench closed-loop [--seeds 50] [--gust 0.3] [--current 2.0] [--horizon 8] [--boat-horizon 20]
                           [--deadline S] [--cases canyon boat fhlqr] [--html FILE.html] [--meshcat]
                           [--out FILE.json] [--plots DIR] [--quick]

(``--quick``: one seed; the canyon's stored optimum (tutorials/data/canyon.json); the boat for 3 s with a
10-step MPC: a smoke run, not a measurement.)

The canyon. `helicopter-canyon`'s DMOC optimum (N = 30, free final time, d_s = 0.5 m guaranteed along the
path, M = 4) is the nominal, flown by the plant (`Helicopter` at the solution's h) in an Ornstein–Uhlenbeck
gust of ``--gust`` σ (m/s² per axis, correlation time 1 s, `OrnsteinUhlenbeckForce` on its ``disturbance``
port), per seed, by:
- open loop: the optimum's controls (a `TrajectorySource` of their zero-order hold);
- TVLQR: `Tvlqr` along them, Q = diag(10·1₆, 1₆) on (δ_g, δν), R = I, Q_f = 10 Q, its output clipped to the
  program's control bounds (the actuators' range, which the MPC's plans keep); and "TVLQR unclipped", the
  same law unbounded, with how far it leaves the bounds;
- MPC: `DmocMpc` on a DmocProblem of ``--horizon`` steps at the same h with the program's rate and control
  bounds and the terrain's clearance constraints (d_s between the knots too, M = 4), tracking the TVLQR's
  nominal and weights, every step (period h), offset-free (the last step's gust estimated and planned with,
  `estimate_disturbance`), no deadline unless ``--deadline``.
Per seed: the goal miss |p_N − p_goal| at the nominal's final time; the minimum clearance along the flown
path g_k τ(s ζ_k), ζ_k = τ⁻¹(g_k⁻¹ g_{k+1}), at 20 samples per step (the independent re-check,
`_scenes.path_min_clearance`), and whether it is below 0 (a collision); the MPC's solve times, fallbacks
and the solves longer than its period.

Drake's own (``fhlqr``). The canyon's two linear trackers of the same nominal and weights, both unclipped, on
the same seeds: our TVLQR (the Riccati recursion on the variational integrator's tangent linearisation) and
Drake's `FiniteHorizonLinearQuadraticRegulator` on the continuous model (`ContinuousVehicle`: its raw state
of g's entries and ξ, Q mapped onto them by `raw_weights`; x0 the nominal's first-order hold, u0 its
controls' zero-order hold): the goal miss, the path clearance, and the time each takes to build. Drake's law is
flown both as its gain K alone about the nominal and with its affine term k0 (`AffineLaw`).

The boat. Station keeping at the origin for 10 s (`Boat` at h = 0.1 s, thrust within ±10 N) in a current of
``--current`` σ (N per axis, correlation time 2 s): open loop (no thrust), TVLQR along rest (Q = diag(10·1₃,
1₃), R = 0.1 I), and the MPC with ``--boat-horizon`` steps (2 s at the default 20) every 0.1 s: the largest
and final distance from the station, and the MPC's solve times against its 0.1 s period.

``--html``/``--meshcat``: a replay of the canyon's first seed with the four flights (open loop red, TVLQR
unclipped purple, TVLQR blue, MPC green). The record's "targets": TVLQR and the MPC without a collision on
every seed, the MPC's miss ≤ 0.2 m and path clearance ≥ 0.8 d_s on every seed, open loop failing on most
seeds (the gust is strong enough to matter), and the boat's MPC solving within its period.
"""

import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import TrajectorySource

from dgmc_drake.control import DmocMpc, OrnsteinUhlenbeckForce, Tvlqr
from dgmc_drake.geometry import add_clearance_constraints, segment_twists
from dgmc_drake.geometry.constraints import BETWEEN_KNOTS
from dgmc_drake.lie import SE3
from dgmc_drake.mechanics.lie_group import ConvergenceError
from dgmc_drake.optimization import DmocProblem
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.optimization.trajectory import DiscreteTrajectory
from dgmc_drake.programs import _scenes, helicopter_canyon
from dgmc_drake.programs._options import bounded_int, positive_float
from dgmc_drake.vehicles import Boat

SUMMARY = "closed loop in gusts: open loop, TVLQR and DMOC MPC on the canyon flight and the boat's station keeping"
CANYON_CONTROLLERS = ("open loop", "TVLQR unclipped", "TVLQR", "MPC")
BOAT_CONTROLLERS = ("open loop", "TVLQR", "MPC")
CASES = ("canyon", "boat", "fhlqr")
SAFETY_DISTANCE = 0.5
CANYON_Q = np.r_[np.full(6, 10.0), np.ones(6)]
GUST_CORRELATION_TIME = 1.0
BOAT_H = 0.1
BOAT_Q = np.r_[np.full(3, 10.0), np.ones(3)]
BOAT_R = 0.1
BOAT_THRUST = 10.0
CURRENT_CORRELATION_TIME = 2.0
MPC_OPTIONS = {"Major optimality tolerance": 1e-4}
"""SNOPT for the MPC's solves: each is warm-started and re-solved a step later, so optimality to 1e-4; feasibility
stays at our 1e-9, since SNOPT scales it by the variables and the plans are re-checked at 1e-6 absolute."""
MPC_ITERATIONS = 100
"""Major iterations an MPC solve may take; a feasible plan at the limit is used (`DmocMpc(max_iterations=…)`)."""
MISS_TARGET = 0.2
CLEARANCE_TARGET = 0.8


def add_arguments(parser):
    parser.add_argument("--seeds", type=bounded_int(1, 1000), default=50, help="gust seeds 0..S−1 (default 50)")
    parser.add_argument(
        "--gust", type=positive_float, default=0.3, help="the canyon's gust σ, m/s² per axis (default 0.3)"
    )
    parser.add_argument(
        "--current", type=positive_float, default=2.0, help="the boat's current σ, N per axis (default 2)"
    )
    parser.add_argument(
        "--horizon", type=bounded_int(2, 30), default=8, help="the canyon MPC's horizon, steps (default 8)"
    )
    parser.add_argument(
        "--boat-horizon", type=bounded_int(2, 100), default=20, help="the boat MPC's horizon, steps (default 20: 2 s)"
    )
    parser.add_argument(
        "--deadline",
        type=positive_float,
        default=None,
        help="discard MPC plans that take longer than this, s (default: none; the solve times are reported)",
    )
    parser.add_argument(
        "--cases", nargs="+", choices=CASES, default=list(CASES), help="any of canyon, boat, fhlqr (default all)"
    )
    parser.add_argument(
        "--html", metavar="FILE.html", default=None, help="write a Meshcat replay of the canyon's first seed"
    )
    parser.add_argument("--meshcat", action="store_true", help="show that replay in a live Meshcat")


def fly(vehicle, controller, start, steps, gust):
    """States x_0..x_steps of a copy of ``vehicle`` in a Diagram, its ``control`` from ``controller`` (a
    feedback LeafSystem with a ``state`` input, or a source), its ``disturbance`` from ``gust``; and the
    controller's context after the flight. A flight whose step fails to converge (the vehicle tumbling, open
    loop) ends there: fewer states."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(type(vehicle)(**vehicle.parameters()))
    builder.AddSystem(controller)
    builder.Connect(builder.AddSystem(gust).get_output_port(0), plant.GetInputPort("disturbance"))
    if controller.num_input_ports():
        builder.Connect(plant.GetOutputPort("state"), controller.get_input_port(0))
    builder.Connect(controller.get_output_port(0), plant.GetInputPort("control"))
    simulator = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    context.SetDiscreteState(start)
    states = [np.asarray(start, float)]
    try:
        for k in range(1, steps + 1):
            simulator.AdvanceTo(k * vehicle.h)
            states.append(context.get_discrete_state_vector().CopyToVector())
    except ConvergenceError:  # the vehicle tumbles faster than its step resolves: the flight is lost
        pass
    return np.array(states), controller.GetMyContextFromRoot(simulator.get_context())


def _mpc_figures(mpc, context, period):
    solves = mpc.solves(context)
    times = [s.solve_time_s for s in solves]
    return {
        "solve_times_s": times,
        "iterations": [s.iterations for s in solves],
        "fallbacks": sum(not s.used for s in solves),
        "failed": sum(not s.success for s in solves),
        "over_period": sum(t > period for t in times),
        "deadline_missed": sum(s.deadline_missed for s in solves),
        "reasons": sorted({s.reason.split(":")[0] for s in solves if not s.used}),
    }


# ---------------------------------------------------------------------- the canyon
def canyon_nominal(quick):
    """(scene, world, the canyon's DMOC optimum (N = 30, the path guarantee) as a `DiscreteTrajectory`, the
    helicopter at its h, its cost): solved here, or with ``quick`` read from the stored optimum
    (tutorials/data/canyon.json, the same program's result file, checked by `read_result`)."""
    scene, world = _scenes.load_world("closed-loop", "canyon")
    if quick:
        from dgmc_drake.cli import TUTORIALS_DIR
        from dgmc_drake.results import read_result
        from dgmc_drake.vehicles import Helicopter

        stored = read_result(TUTORIALS_DIR / "data" / "canyon.json")
        N, h = stored["N"], float(stored["time"][1] - stored["time"][0])
        controls = np.hstack([np.asarray(stored["controls"]), np.asarray(stored["control_parameters"])[:N]])
        g = np.asarray(stored["configurations"]).reshape(N + 1, 4, 4)
        vehicle = Helicopter(**{**stored["parameters"], "h": h})
        xi = segment_twists(SE3, vehicle.map, g) / h
        return scene, world, DiscreteTrajectory(g, xi, controls, h), vehicle, float(stored["cost"])
    problem = helicopter_canyon.make_problem(scene, 30, (4.0, 20.0), 1.0)
    add_clearance_constraints(problem, world, SAFETY_DISTANCE, between_knots=BETWEEN_KNOTS)
    solution = problem.solve(
        "snopt", initial_guess=through_points(problem, scene.guide), solver_options=helicopter_canyon.SNOPT_OPTIONS
    )
    if not solution.success:
        from dgmc_drake.cli import Failure

        raise Failure(f"closed-loop: the canyon's nominal DMOC failed: {solution.status}")
    return scene, world, solution.trajectory, solution.vehicle(), solution.cost


def canyon_tracker(vehicle, start, controls, clipped=True):
    """The canyon's `Tvlqr` along the nominal's controls from ``start`` (module docstring), its output clipped to the
    program's control bounds unless not ``clipped``."""
    return Tvlqr(
        vehicle,
        start,
        controls,
        CANYON_Q,
        np.ones(4),
        Qf=10 * np.diag(CANYON_Q),
        control_bounds=helicopter_canyon.CONTROL_BOUNDS if clipped else None,
    )


def canyon_mpc_problem(vehicle, trajectory, world, horizon):
    """The canyon MPC's `DmocProblem`: ``horizon`` steps at the nominal's h from its start hover, the program's rate
    and control bounds, the terrain's clearance between the knots; on a vehicle object of its own, whose wind
    carries the disturbance estimate."""
    model = type(vehicle)(**vehicle.parameters())
    problem = DmocProblem(
        model,
        horizon,
        (trajectory.g[0], np.zeros(6)),
        None,
        h=trajectory.h,
        effort_weight=0.0,
        velocity_bounds=helicopter_canyon.rate_bounds(1.0),
        control_bounds=helicopter_canyon.CONTROL_BOUNDS,
    )
    add_clearance_constraints(problem, world, SAFETY_DISTANCE, between_knots=BETWEEN_KNOTS)
    return problem


def mpc(problem, tracker, deadline=None):
    """The benchmark's `DmocMpc` on ``problem`` tracking ``tracker``: `MPC_OPTIONS`, `MPC_ITERATIONS`, offset-free."""
    return DmocMpc(
        problem,
        tracker,
        deadline=deadline,
        solver_options=MPC_OPTIONS,
        max_iterations=MPC_ITERATIONS,
        estimate_disturbance=True,
    )


def flight_figures(world, states, trajectory):
    """The canyon flight's configurations and its figures: "lost" (fewer states than the nominal's), "miss_m" (None
    when lost), "min_clearance_path_m" along g_k τ(s ζ_k) (`_scenes.path_min_clearance`) and "collision"."""
    G, h, N = states[:, :16].reshape(-1, 4, 4), trajectory.h, trajectory.N
    lost = len(G) < N + 1
    clearance = _scenes.path_min_clearance(world, SE3.unchecked.tau("cay"), G, segment_twists(SE3, "cay", G), h)
    return G, {
        "lost": lost,
        "miss_m": None if lost else float(np.linalg.norm(G[-1, :3, 3] - trajectory.g[-1][:3, 3])),
        "min_clearance_path_m": clearance,
        "collision": clearance < 0,
    }


def canyon(options, seeds, quick):
    """The canyon's per-seed figures for the three controllers (module docstring), and the flights of seed 0."""
    began = time.perf_counter()
    scene, world, trajectory, vehicle, cost = canyon_nominal(quick)
    h, N = trajectory.h, trajectory.N
    start = np.concatenate([trajectory.g[0].ravel(), np.zeros(6)])  # the scene's start hover
    print(
        f"  canyon: nominal N = {N}, h = {h:.4f} s, cost {cost:.2f} ({time.perf_counter() - began:.0f} s)", flush=True
    )
    tvlqr = canyon_tracker(vehicle, start, trajectory.controls, clipped=False)
    horizon = options.horizon
    problem = canyon_mpc_problem(vehicle, trajectory, world, horizon)
    rows, flights = [], {}
    for seed in range(seeds):
        row = {"seed": seed}
        for name in CANYON_CONTROLLERS:
            if name == "open loop":
                controller = TrajectorySource(trajectory.controls_piecewise(vehicle))
            elif name.startswith("TVLQR"):
                controller = canyon_tracker(vehicle, start, trajectory.controls, clipped=not name.endswith("unclipped"))
            else:
                controller = mpc(problem, tvlqr, options.deadline)
            gust = OrnsteinUhlenbeckForce(3, options.gust, GUST_CORRELATION_TIME, h, seed=seed)
            states, context = fly(vehicle, controller, start, N, gust)
            G, figures = flight_figures(world, states, trajectory)
            figures["clearance_knots_m"] = [world.clearance(g, k * h) for k, g in enumerate(G)]
            if name == "MPC":
                figures.update(_mpc_figures(controller, context, h))
            if name == "TVLQR unclipped":  # how far its law leaves the actuators' range
                lower, upper = helicopter_canyon.CONTROL_BOUNDS
                applied = np.array([controller.control(x, k * h) for k, x in enumerate(states[:-1])])
                figures["max_bound_excess"] = float(np.max(np.maximum(lower - applied, applied - upper), initial=0.0))
                figures["steps_out_of_bounds"] = int(np.sum(np.any((applied < lower) | (applied > upper), axis=1)))
            row[name] = figures
            if seed == 0:
                flights[name] = G
        rows.append(row)
        print(
            f"  canyon seed {seed}: "
            + "; ".join(
                f"{name} "
                + ("lost (tumbling)" if row[name]["lost"] else f"miss {row[name]['miss_m']:.3f} m")
                + f", clearance {row[name]['min_clearance_path_m']:.3f} m"
                for name in CANYON_CONTROLLERS
            )
            + f"; MPC median solve {np.median(row['MPC']['solve_times_s']):.3f} s, {row['MPC']['fallbacks']} fallbacks",
            flush=True,
        )
    summary = _summary(rows, CANYON_CONTROLLERS)
    summary["TVLQR unclipped"]["max_bound_excess"] = max(row["TVLQR unclipped"]["max_bound_excess"] for row in rows)
    for name in CANYON_CONTROLLERS:
        summary[name]["collisions"] = sum(row[name]["collision"] for row in rows)
        summary[name]["lost"] = sum(row[name]["lost"] for row in rows)
    times = np.concatenate([row["MPC"]["solve_times_s"] for row in rows])
    summary["MPC"].update(_timing(times, h))
    record = {
        "controllers": list(CANYON_CONTROLLERS),
        "N": N,
        "h": h,
        "duration": h * N,
        "nominal_cost": cost,
        "gust_sigma": options.gust,
        "gust_correlation_time": GUST_CORRELATION_TIME,
        "safety_distance": SAFETY_DISTANCE,
        "horizon": horizon,
        "horizon_s": horizon * h,
        "period_s": h,
        "deadline_s": options.deadline,
        "summary": summary,
        "seeds": rows,
    }
    return record, (scene, world, vehicle, trajectory, flights, h)


def _summary(rows, names):
    """Per controller over the canyon's seeds: failures (a collision or a lost flight), the median and largest goal
    miss (None when a flight was lost) and the smallest path clearance."""
    out = {}
    for name in names:
        values = [row[name] for row in rows]
        misses = [
            np.inf if v["miss_m"] is None else v["miss_m"] for v in values
        ]  # a lost flight misses by any distance
        out[name] = {
            "failures": sum(bool(v["collision"] or v["lost"]) for v in values),
            "seeds": len(values),
            "median_miss_m": _finite_or_none(np.median(misses)),
            "max_miss_m": _finite_or_none(np.max(misses)),
            "min_clearance_m": float(min(v["min_clearance_path_m"] for v in values)),
        }
    return out


def _finite_or_none(value):
    return float(value) if np.isfinite(value) else None


def _timing(times, period):
    return {
        "solves": int(len(times)),
        "median_solve_s": float(np.median(times)),
        "p95_solve_s": float(np.percentile(times, 95)),
        "max_solve_s": float(np.max(times)),
        "period_s": period,
        "within_period": float(np.mean(times <= period)),
        "real_time_factor": float(np.median(times) / period),
    }


# ---------------------------------------------------------------------- Drake's finite-horizon LQR
class AffineLaw(LeafSystem):
    """u = u0(t) − K(t)(x − x0(t)) − affine·k0(t) of a Drake `FiniteHorizonLinearQuadraticRegulatorResult`, rebuilt per
    flight from the one result. ``affine=True`` is `MakeFiniteHorizonLinearQuadraticRegulator`'s controller; its k0
    corrects for the nominal not being a solution of the continuous model, which it is not at the plan's step, so
    the benchmark flies K alone about the nominal (``affine=False``), under which the plant without gusts flies the
    nominal exactly."""

    def __init__(self, result, size, inputs, affine=False):
        LeafSystem.__init__(self)
        self.result, self.affine = result, bool(affine)
        self.DeclareVectorInputPort("state", size)
        self.DeclareVectorOutputPort("control", inputs, self._calc)

    def _calc(self, context, output):
        t, x, r = context.get_time(), self.get_input_port(0).Eval(context), self.result
        u = r.u0.value(t).ravel() - r.K.value(t) @ (x - r.x0.value(t).ravel())
        output.SetFromVector(u - r.k0.value(t).ravel() if self.affine else u)


def raw_weights(vehicle, Q):
    """The diagonal of Q on (δ_g, δν) as weights on the raw state (g's entries, ξ) of a vehicle on SE(3): for
    x − x̄ ≈ (vec(ḡ δ̂_g), δν), ‖ḡ ω̂‖_F² = 2|ω|² and the positions move by Rv, so the rotation entries weigh half
    the rotation's weight, the positions the translation's, g's constant row nothing."""
    q = np.zeros(16 + 6)
    weights = np.diag(Q)
    for a in range(3):
        q[4 * a : 4 * a + 3] = np.mean(weights[:3]) / 2
        q[4 * a + 3] = weights[3 + a]
    q[16:] = weights[6:]
    return np.diag(q)


def fhlqr(options, seeds, quick):
    """The canyon flown by the two linear trackers of the same nominal and weights, unclipped: our discrete TVLQR
    on the tangent linearisation of the variational integrator, and Drake's `FiniteHorizonLinearQuadraticRegulator`
    on the continuous model (`ContinuousVehicle`, its raw state), x0 the nominal's first-order hold, u0 its
    controls' zero-order hold."""
    from pydrake.systems.controllers import (
        FiniteHorizonLinearQuadraticRegulator,
        FiniteHorizonLinearQuadraticRegulatorOptions,
    )
    from pydrake.trajectories import PiecewisePolynomial

    from dgmc_drake.control.continuous import ContinuousVehicle

    scene, world, trajectory, vehicle, cost = canyon_nominal(quick)
    h, N = trajectory.h, trajectory.N
    start = np.concatenate([trajectory.g[0].ravel(), np.zeros(6)])
    Qf = 10 * np.diag(CANYON_Q)
    began = time.perf_counter()
    tvlqr = canyon_tracker(vehicle, start, trajectory.controls, clipped=False)
    tvlqr_build = time.perf_counter() - began
    plant = ContinuousVehicle(vehicle)
    t = h * np.arange(N + 1)
    settings = FiniteHorizonLinearQuadraticRegulatorOptions()
    settings.x0 = PiecewisePolynomial.FirstOrderHold(t, tvlqr.states.T)
    settings.u0 = PiecewisePolynomial.ZeroOrderHold(t, np.vstack([trajectory.controls, trajectory.controls[-1:]]).T)
    settings.Qf = raw_weights(vehicle, Qf)
    began = time.perf_counter()
    result = FiniteHorizonLinearQuadraticRegulator(
        plant, plant.CreateDefaultContext(), 0.0, t[-1], raw_weights(vehicle, np.diag(CANYON_Q)), np.eye(4), settings
    )
    fhlqr_build = time.perf_counter() - began
    print(f"  fhlqr: TVLQR built in {tvlqr_build:.2f} s, Drake's FHLQR in {fhlqr_build:.1f} s", flush=True)
    names = ("TVLQR unclipped", "Drake FHLQR", "Drake FHLQR with k0")
    rows = []
    for seed in range(seeds):
        row = {"seed": seed}
        for name in names:
            controller = (
                canyon_tracker(vehicle, start, trajectory.controls, clipped=False)
                if name.startswith("TVLQR")
                else AffineLaw(result, vehicle.state_size, 4, affine=name.endswith("k0"))
            )
            states, _ = fly(
                vehicle,
                controller,
                start,
                N,
                OrnsteinUhlenbeckForce(3, options.gust, GUST_CORRELATION_TIME, h, seed=seed),
            )
            row[name] = flight_figures(world, states, trajectory)[1]
        rows.append(row)
        print(
            f"  fhlqr seed {seed}: "
            + "; ".join(
                f"{name} "
                + ("lost" if row[name]["lost"] else f"miss {row[name]['miss_m']:.3f} m")
                + f", clearance {row[name]['min_clearance_path_m']:.3f} m"
                for name in names
            ),
            flush=True,
        )
    summary = _summary(rows, names)
    summary["TVLQR unclipped"]["build_s"], summary["Drake FHLQR"]["build_s"] = tvlqr_build, fhlqr_build
    return {
        "controllers": list(names),
        "N": N,
        "h": h,
        "gust_sigma": options.gust,
        "gust_correlation_time": GUST_CORRELATION_TIME,
        "safety_distance": SAFETY_DISTANCE,
        "summary": summary,
        "seeds": rows,
    }


# ---------------------------------------------------------------------- the boat
def boat(options, seeds, steps, horizon):
    """The boat's station keeping per seed for the three controllers (module docstring)."""
    vehicle = Boat(h=BOAT_H)
    rest = vehicle.initial_state()
    bounds = (np.full(2, -BOAT_THRUST), np.full(2, BOAT_THRUST))
    tracker = Tvlqr(
        vehicle, rest, np.zeros((steps + horizon, 2)), BOAT_Q, BOAT_R, Qf=10 * np.diag(BOAT_Q), control_bounds=bounds
    )
    problem = DmocProblem(
        Boat(h=BOAT_H), horizon, (np.eye(3), np.zeros(3)), None, h=BOAT_H, effort_weight=0.0, control_bounds=bounds
    )
    hold = DiscreteTrajectory(
        np.repeat(np.eye(3)[None], steps + 1, axis=0), np.zeros((steps, 3)), np.zeros((steps, 2)), BOAT_H
    )
    rows = []
    for seed in range(seeds):
        row = {"seed": seed}
        for name in BOAT_CONTROLLERS:
            if name == "open loop":
                controller = TrajectorySource(hold.controls_piecewise(vehicle))
            elif name == "TVLQR":
                controller = Tvlqr(
                    vehicle,
                    rest,
                    np.zeros((steps + horizon, 2)),
                    BOAT_Q,
                    BOAT_R,
                    Qf=10 * np.diag(BOAT_Q),
                    control_bounds=bounds,
                )
            else:
                controller = mpc(problem, tracker, options.deadline)
            current = OrnsteinUhlenbeckForce(2, options.current, CURRENT_CORRELATION_TIME, BOAT_H, seed=seed)
            states, context = fly(vehicle, controller, rest, steps, current)
            distance = np.linalg.norm(states[:, [2, 5]], axis=1)
            figures = {
                "max_distance_m": float(distance.max()),
                "final_distance_m": float(distance[-1]),
                "rms_distance_m": float(np.sqrt(np.mean(distance**2))),
                "distance_m": distance.tolist(),
            }
            if name == "MPC":
                figures.update(_mpc_figures(controller, context, BOAT_H))
            row[name] = figures
        rows.append(row)
        print(
            f"  boat seed {seed}: "
            + "; ".join(
                f"{name} max {row[name]['max_distance_m']:.3f} m, final {row[name]['final_distance_m']:.3f} m"
                for name in BOAT_CONTROLLERS
            )
            + f"; MPC median solve {np.median(row['MPC']['solve_times_s']):.3f} s",
            flush=True,
        )
    summary = {}
    for name in BOAT_CONTROLLERS:
        final, largest = ([row[name][key] for row in rows] for key in ("final_distance_m", "max_distance_m"))
        summary[name] = {
            "seeds": len(rows),
            "median_miss_m": float(np.median(final)),
            "max_miss_m": float(np.max(final)),
            "max_distance_m": float(np.max(largest)),
            "median_max_distance_m": float(np.median(largest)),
            "median_rms_distance_m": float(np.median([row[name]["rms_distance_m"] for row in rows])),
        }
    summary["MPC"].update(_timing(np.concatenate([row["MPC"]["solve_times_s"] for row in rows]), BOAT_H))
    return {
        "controllers": list(BOAT_CONTROLLERS),
        "h": BOAT_H,
        "steps": steps,
        "duration": steps * BOAT_H,
        "current_sigma": options.current,
        "current_correlation_time": CURRENT_CORRELATION_TIME,
        "horizon": horizon,
        "horizon_s": horizon * BOAT_H,
        "period_s": BOAT_H,
        "thrust_limit": BOAT_THRUST,
        "deadline_s": options.deadline,
        "summary": summary,
        "seeds": rows,
    }


# ---------------------------------------------------------------------- the benchmark
def targets(record):
    """The targets (module docstring) against the measured figures."""
    out = {}
    if "canyon" in record:
        s, d_s = record["canyon"]["summary"], record["canyon"]["safety_distance"]
        seeds = record["canyon"]["seeds"]
        for name in ("TVLQR unclipped", "TVLQR"):
            out[f"{name}: seeds with a collision or lost"] = {
                "value": s[name]["failures"],
                "target": 0,
                "met": s[name]["failures"] == 0,
            }
        out["MPC: seeds with a collision or lost"] = {
            "value": s["MPC"]["failures"],
            "target": 0,
            "met": s["MPC"]["failures"] == 0,
        }
        worst = s["MPC"]["max_miss_m"]
        out["MPC: largest goal miss, m"] = {
            "value": worst,
            "target": MISS_TARGET,
            "met": worst is not None and worst <= MISS_TARGET,
        }
        low = min(row["MPC"]["min_clearance_path_m"] for row in seeds)
        out["MPC: smallest path clearance / d_s"] = {
            "value": low / d_s,
            "target": CLEARANCE_TARGET,
            "met": low >= CLEARANCE_TARGET * d_s,
        }
        out["open loop: seeds with a collision or lost (more than half)"] = {
            "value": s["open loop"]["failures"],
            "target": len(seeds) / 2,
            "met": s["open loop"]["failures"] > len(seeds) / 2,
        }
    if "boat" in record:
        timing = record["boat"]["summary"]["MPC"]
        out["boat MPC: median solve / period"] = {
            "value": timing["real_time_factor"],
            "target": 1.0,
            "met": timing["real_time_factor"] <= 1.0,
        }
    return out


def bench(options):
    seeds = 1 if options.quick else options.seeds
    record = {"benchmark": "closed-loop", "quick": bool(options.quick), "seeds": seeds}
    flights = None
    if "canyon" in options.cases:
        record["canyon"], flights = canyon(options, seeds, options.quick)
    if "fhlqr" in options.cases:
        record["fhlqr"] = fhlqr(options, seeds, options.quick)
    if "boat" in options.cases:
        record["boat"] = boat(
            options,
            seeds,
            30 if options.quick else 100,
            min(options.boat_horizon, 10) if options.quick else options.boat_horizon,
        )
    record["targets"] = targets(record)
    for name, target in record["targets"].items():
        value = "a flight lost" if target["value"] is None else f"{target['value']:.3g}"
        print(f"  {'met ' if target['met'] else 'MISS'} {name}: {value} (target {target['target']:g})")
    if flights is not None and (options.html or options.meshcat):
        replay(options, *flights)
    return record


REPLAY_COLORS = {
    "open loop": (0.85, 0.2, 0.2, 1.0),
    "TVLQR unclipped": (0.6, 0.3, 0.8, 1.0),
    "TVLQR": (0.2, 0.4, 0.9, 1.0),
    "MPC": (0.1, 0.7, 0.3, 1.0),
}


def replay(options, scene, world, vehicle, trajectory, flights, h):
    """The canyon's flights of the first seed in one Meshcat replay, with the nominal path."""
    from dgmc_drake.viz.meshcat_draw import publish, start_meshcat
    from dgmc_drake.viz.scene_draw import draw_path, draw_scene, replay_vehicle

    meshcat = start_meshcat()
    draw_scene(meshcat, scene)
    draw_path(meshcat, "/nominal", trajectory.g, color=(0.3, 0.3, 0.3, 1.0))
    animation = None
    for name, G in flights.items():
        key = name.replace(" ", "_")
        draw_path(meshcat, f"/{key}/path", G, color=REPLAY_COLORS[name])
        animation = replay_vehicle(
            meshcat,
            f"/{key}/vehicle",
            vehicle,
            G,
            h * np.arange(len(G)),
            world.vehicle_geometry,
            REPLAY_COLORS[name],
            controls=trajectory.controls,
            animation=animation,
        )
    publish(meshcat, options.html, options.meshcat)


def plot(record, directory):
    """closed_loop_clearance.png (the canyon's clearance at the knots over time, every seed, per controller),
    closed_loop_solve_times.png (the MPCs' solve-time histograms against their periods) and
    closed_loop_boat.png (the boat's distance from its station over time)."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dgmc_drake.viz.plots import save_png

    paths = []
    colors = {name: color[:3] for name, color in REPLAY_COLORS.items()}
    if "canyon" in record:
        canyon = record["canyon"]
        figure, axes = plt.subplots(
            1, len(canyon["controllers"]), figsize=(4.6 * len(canyon["controllers"]), 4), sharey=True
        )
        for axis, name in zip(axes, canyon["controllers"]):
            for row in canyon["seeds"]:
                values = row[name]["clearance_knots_m"]
                axis.plot(canyon["h"] * np.arange(len(values)), values, color=colors[name], alpha=0.3, lw=0.8)
            axis.axhline(canyon["safety_distance"], color="k", ls="--", lw=0.8, label="d_s")
            axis.axhline(0.0, color="k", lw=0.8)
            axis.set(
                title=f"{name}: {canyon['summary'][name]['failures']}/{len(canyon['seeds'])} collisions", xlabel="t, s"
            )
        axes[0].set(ylabel="clearance at the knots, m", ylim=(-2, 6))
        axes[0].legend(fontsize=8)
        figure.suptitle(f"canyon in gusts (σ = {canyon['gust_sigma']:g} m/s², {len(canyon['seeds'])} seeds)")
        figure.tight_layout()
        paths.append(save_png(figure, Path(directory) / "closed_loop_clearance.png", dpi=110))
        plt.close(figure)
    timed = [(case, record[case]) for case in ("canyon", "boat") if case in record]
    if timed:
        figure, axes = plt.subplots(1, len(timed), figsize=(6 * len(timed), 4))
        for axis, (case, data) in zip(np.atleast_1d(axes), timed):
            times = np.concatenate([row["MPC"]["solve_times_s"] for row in data["seeds"]])
            axis.hist(times, bins=40, color=colors["MPC"])
            axis.axvline(data["period_s"], color="k", ls="--", label=f"period {data['period_s']:.3g} s")
            axis.set(title=f"{case}: MPC solve times (horizon {data['horizon']} steps)", xlabel="s", ylabel="solves")
            axis.legend(fontsize=8)
        figure.tight_layout()
        paths.append(save_png(figure, Path(directory) / "closed_loop_solve_times.png", dpi=110))
        plt.close(figure)
    if "boat" in record:
        boat_record = record["boat"]
        figure, axis = plt.subplots(figsize=(7, 4))
        for name in boat_record["controllers"]:
            for i, row in enumerate(boat_record["seeds"]):
                values = row[name]["distance_m"]
                axis.plot(
                    boat_record["h"] * np.arange(len(values)),
                    values,
                    color=colors[name],
                    alpha=0.3,
                    lw=0.8,
                    label=name if i == 0 else None,
                )
        axis.set(
            xlabel="t, s",
            ylabel="distance from the station, m",
            yscale="log",
            title=f"boat station keeping in a current (σ = {boat_record['current_sigma']:g} N)",
        )
        axis.legend(fontsize=8)
        figure.tight_layout()
        paths.append(save_png(figure, Path(directory) / "closed_loop_boat.png", dpi=110))
        plt.close(figure)
    return paths
