"""Benchmark: the structure-preserving integrators against Runge–Kutta methods, side by side.

1. Car and snakeboard (thesis Fig. 3.4, 3.6): 60 s trajectories under sinusoidal inputs (random
   amplitudes, frequencies and phases, random initial states; fixed seeds), position error at the end
   against a tight reference (solve_ivp DOP853, rtol 1e-11, on the continuous equations, which the tests
   check against the unreduced Lagrange–d'Alembert equations) versus wall time, for the vehicle's
   integrator and for explicit RK2 (midpoint) and RK4 on the same continuous equations, all written as
   per-step numpy code in the same style. Error at equal wall time is read off the log–log
   work–precision curves by interpolation.
2. Free rigid body on SO(3) over a long horizon (10⁴ s): energy, spatial angular momentum and
   orthogonality of R for the discrete Euler–Poincaré integrator (cay and exp) and RK2/RK4 on
   Ṙ = Rω̂, 𝕀ω̇ = (𝕀ω) × ω at equal step; secular drift is the least-squares slope of the energy error.
"""

import functools
import io
import math
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from dgmc_drake import results
from dgmc_drake.lie import SO3
from dgmc_drake.programs._options import count, positive_float
from dgmc_drake.results import write_bytes_atomic
from dgmc_drake.vehicles import Car, RigidBody, Snakeboard

SUMMARY = "structure-preserving integrators vs RK2/RK4: car/snakeboard work-precision, rigid-body drift (bench only)"

INERTIA = np.diag([1.0, 2.0, 3.5])
RIGID_START = (np.array([0.3, -0.2, 0.9]), np.array([1.0, 0.3, -2.0]))
STEPS = (0.2, 0.1, 0.05, 0.025, 0.0125)


def add_arguments(parser):
    parser.add_argument("--runs", type=count, default=50, help="trajectories per vehicle (default 50)")
    parser.add_argument(
        "--duration", type=positive_float, default=60.0, help="car/snakeboard trajectory length, s (default 60)"
    )
    parser.add_argument("--horizon", type=positive_float, default=1e4, help="rigid-body horizon, s (default 1e4)")
    parser.add_argument(
        "--plot", metavar="FILE.png", default=None, help="work-precision plot (default: next to --out, or none)"
    )


# ---------------------------------------------------------------------- explicit Runge–Kutta
def _axpy(y, h, k):
    return y + h * k if isinstance(y, np.ndarray) else [a + h * b for a, b in zip(y, k)]


def rk_step(order, rhs, t, y, h):
    """One explicit RK2 (midpoint) or RK4 step of y' = rhs(t, y); y a numpy array or a list of floats
    (the car and snakeboard run on floats, like their integrators' `advance`)."""
    k1 = rhs(t, y)
    if order == 2:
        return _axpy(y, h, rhs(t + h / 2, _axpy(y, h / 2, k1)))
    k2 = rhs(t + h / 2, _axpy(y, h / 2, k1))
    k3 = rhs(t + h / 2, _axpy(y, h / 2, k2))
    k4 = rhs(t + h, _axpy(y, h, k3))
    if isinstance(y, np.ndarray):
        return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]


# ---------------------------------------------------------------------- car and snakeboard cases
def _sinusoid(rng, amplitudes):
    (a0, a1), (w0, w1), (p0, p1) = (
        rng.uniform(0.3, 1.0, 2) * amplitudes,
        rng.uniform(0.2, 1.5, 2),
        rng.uniform(0, 2 * np.pi, 2),
    )
    return lambda t: (a0 * math.sin(w0 * t + p0), a1 * math.sin(w1 * t + p1))


def car_case(rng):
    """(initial reduced state y0 = (θ, x, y, ψ, σ, ψ̇), control(t)): parking, turns and winding."""
    y0 = [rng.uniform(-np.pi, np.pi), *rng.uniform(-5, 5, 2), 0.0, rng.uniform(-0.5, 0.5), rng.uniform(-5, 5)]
    return [float(v) for v in y0], _sinusoid(rng, np.array([0.05, 0.5]))


def snakeboard_case(rng):
    """(y0 = (x, y, θ, ψ, φ, μ₁, ψ̇, φ̇), control(t)). The steering torque is the open-loop one that makes
    φ(t) = A sin(wt + p) exactly (φ̈ = f_φ/2J), A ≤ 0.7 rad: steering that spun freely would cross the
    constraint singularity at φ = ±π/2, where no method (nor the reference) is meaningful."""
    J = Snakeboard().steering_inertia
    amplitude, frequency, phase = rng.uniform(0.2, 0.7), rng.uniform(0.2, 1.5), rng.uniform(0, 2 * np.pi)
    rotor, rotor_frequency, rotor_phase = rng.uniform(0.015, 0.05), rng.uniform(0.2, 1.5), rng.uniform(0, 2 * np.pi)
    y0 = [
        *rng.uniform(-5, 5, 2),
        rng.uniform(-np.pi, np.pi),
        0.0,
        amplitude * math.sin(phase),
        rng.uniform(-0.5, 0.5),
        rng.uniform(-2, 2),
        amplitude * frequency * math.cos(phase),
    ]

    def control(t):
        return (
            rotor * math.sin(rotor_frequency * t + rotor_phase),
            -2 * J * amplitude * frequency**2 * math.sin(frequency * t + phase),
        )

    return [float(v) for v in y0], control


def _car_run(car, y0, control, count):
    theta, x, y, psi, sigma, psi_dot = y0
    state = (math.cos(theta), math.sin(theta), x, y, psi, sigma, psi_dot)
    h, a = car.h, car.alpha
    for k in range(count):
        state = car.advance(state, control((k + a) * h))
    return state[2:4]


def _board_run(board, y0, control, count):
    x, y, theta, psi, phi, mu, psi_dot, phi_dot = y0
    state = (math.cos(theta), math.sin(theta), x, y, psi, phi, psi_dot, phi_dot, board.speed(mu, phi, psi_dot))
    h, a = board.h, board.alpha
    for k in range(count):
        state = board.advance(state, control((k + a) * h))
    return state[2:4]


VEHICLES = {  # name: (constructor, random case, position slice of the reduced state, run of our integrator)
    "car": (Car, car_case, slice(1, 3), _car_run),
    "snakeboard": (Snakeboard, snakeboard_case, slice(0, 2), _board_run),
}


def _rhs(vehicle, control):
    """The reduced continuous equations under control(t); the car's steering rate is integrated as
    σ̇ = u^σ(t), the input the discrete car samples at t_k + αh."""
    return lambda t, y: vehicle.reduced_dynamics(y, control(t))


def _rk_run(order, rhs, h, y0, count, position):
    """``count`` explicit Runge–Kutta steps of the given order; inf where the run blows up."""
    y = list(y0)
    with np.errstate(all="ignore"):
        try:
            for k in range(count):
                y = rk_step(order, rhs, k * h, y, h)
        except (OverflowError, ValueError):
            return [math.inf, math.inf]
    return y[position]


def _timed(function):
    began = time.perf_counter()
    value = function()
    return value, time.perf_counter() - began


def work_precision(name, runs, duration, steps, seed=0):
    """Mean final position error and mean wall time per run, per method and step."""
    constructor, case, position, ours = VEHICLES[name]
    rng = np.random.default_rng(seed)
    cases = [case(rng) for _ in range(runs)]
    references = []
    for y0, control in cases:
        solution = solve_ivp(_rhs(constructor(), control), (0, duration), y0, method="DOP853", rtol=1e-11, atol=1e-12)
        references.append(solution.y[position, -1])
    rows = []
    for h in steps:
        vehicle = constructor(h=h)
        count = int(round(duration / h))
        for method in ("variational", "rk2", "rk4"):
            errors, times = [], []
            for (y0, control), reference in zip(cases, references):
                if method == "variational":
                    run = functools.partial(ours, vehicle, y0, control, count)
                else:
                    run = functools.partial(_rk_run, int(method[2]), _rhs(vehicle, control), h, y0, count, position)

                final, elapsed = _timed(run)
                final = np.asarray(final, dtype=float)
                errors.append(np.linalg.norm(final - reference) if np.all(np.isfinite(final)) else np.inf)
                times.append(elapsed)
            rows.append(
                {
                    "vehicle": name,
                    "method": method,
                    "h": h,
                    "mean_position_error": float(np.mean(errors)),
                    "median_position_error": float(np.median(errors)),
                    "mean_wall_time_s": float(np.mean(times)),
                }
            )
    return rows


def error_at_equal_time(rows, method, baseline):
    """Ratio baseline error / method error at the method's wall times (log–log interpolation)."""
    ours = sorted((r["mean_wall_time_s"], r["mean_position_error"]) for r in rows if r["method"] == method)
    other = sorted((r["mean_wall_time_s"], r["mean_position_error"]) for r in rows if r["method"] == baseline)
    ot, oe = np.log([t for t, _ in other]), np.log([e for _, e in other])
    ratios = {}
    for t, e in ours:
        if ot[0] <= np.log(t) <= ot[-1] and np.all(np.isfinite(oe)):
            ratios[f"{t:.4g}s"] = float(np.exp(np.interp(np.log(t), ot, oe)) / e)
    return ratios


# ---------------------------------------------------------------------- free rigid body
def rigid_body_drift(method, horizon, h, samples=2000):
    steps = int(round(horizon / h))
    every = max(1, steps // samples)
    R, w = SO3.exp(RIGID_START[0]), RIGID_START[1].copy()
    energy0, momentum0 = 0.5 * w @ INERTIA @ w, R @ INERTIA @ w
    times, energy_errors, diverged_at = [], [], None
    body = RigidBody(inertia=INERTIA, h=h, map=method.split("-")[1] if method.startswith("variational") else "cay")
    if method.startswith("variational"):
        advance = lambda k, R, w: body.integrator.step(R, w)[:2]  # noqa: E731
    else:
        order, torque = int(method[2]), np.zeros(3)

        def rhs(t, y):  # the body's own continuous equations (2.3), on the flattened state
            R_dot, w_dot = body.continuous_dynamics(y[:9].reshape(3, 3), y[9:], torque)
            return np.concatenate([R_dot.ravel(), w_dot])

        def advance(k, R, w):
            y = rk_step(order, rhs, k * h, np.concatenate([R.ravel(), w]), h)
            return y[:9].reshape(3, 3), y[9:]

    began = time.perf_counter()
    with np.errstate(all="ignore"):
        for k in range(1, steps + 1):
            R, w = advance(k, R, w)
            if not np.all(np.isfinite(w)) or np.abs(w).max() > 1e6:
                diverged_at = k * h
                break
            if k % every == 0:
                times.append(k * h)
                energy_errors.append((0.5 * w @ INERTIA @ w) / energy0 - 1)
    elapsed = time.perf_counter() - began
    row = {"method": method, "h": h, "steps": k, "time_per_step_us": 1e6 * elapsed / k, "diverged_at_s": diverged_at}
    if diverged_at is None:
        times, energy_errors = np.array(times), np.array(energy_errors)
        row.update(
            {
                "max_abs_energy_error": float(np.abs(energy_errors).max()),
                "energy_drift_per_1000s": float(np.polyfit(times, energy_errors, 1)[0] * 1000),
                "momentum_error": float(np.abs(R @ INERTIA @ w - momentum0).max() / np.abs(momentum0).max()),
                "orthogonality_error": float(np.abs(R.T @ R - np.eye(3)).max()),
            }
        )
    return row


# ---------------------------------------------------------------------- the benchmark
def _plot(path, tables, duration):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(tables), figsize=(6 * len(tables), 4.5))
    for axis, (name, rows) in zip(np.atleast_1d(axes), tables.items()):
        for method, style in (("variational", "o-"), ("rk2", "s--"), ("rk4", "^:")):
            points = [(r["mean_wall_time_s"], r["mean_position_error"]) for r in rows if r["method"] == method]
            axis.loglog(*zip(*points), style, label=method)
        axis.set_xlabel(f"wall time per {duration:g} s trajectory [s]")
        axis.set_ylabel("mean final position error [m]")
        axis.set_title(f"{name}: work–precision")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend()
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    plt.close(figure)
    write_bytes_atomic(path, buffer.getvalue())


def bench(options):
    plot = options.plot or (str(Path(options.out).with_suffix(".png")) if options.out else None)
    if plot and not options.plot:  # --plot itself is checked by the CLI; its default beside --out here, before the work
        results.check_output_path(plot, "--plot (beside --out)")
    runs, duration, horizon = (3, 10.0, 20.0) if options.quick else (options.runs, options.duration, options.horizon)
    steps = STEPS[1:3] if options.quick else STEPS
    tables, summary = {}, {}
    for name in VEHICLES:
        rows = work_precision(name, runs, duration, steps)
        tables[name] = rows
        summary[name] = {
            "rk2_error_over_ours_at_equal_time": error_at_equal_time(rows, "variational", "rk2"),
            "rk4_error_over_ours_at_equal_time": error_at_equal_time(rows, "variational", "rk4"),
        }
        print(f"{name}: {runs} runs of {duration:g} s")
        print(f"  {'method':<12} {'h':>7} {'mean error [m]':>15} {'wall [ms]':>10}")
        for row in rows:
            print(
                f"  {row['method']:<12} {row['h']:>7.4f} {row['mean_position_error']:>15.3e} "
                f"{1e3 * row['mean_wall_time_s']:>10.2f}"
            )
        for baseline in ("rk2", "rk4"):
            ratios = summary[name][f"{baseline}_error_over_ours_at_equal_time"]
            print(
                f"  {baseline} error / ours at equal wall time: "
                + ", ".join(f"{k}: {v:.2f}" for k, v in ratios.items())
            )
    rigid = [rigid_body_drift(m, horizon, 0.05) for m in ("variational-cay", "variational-exp", "rk2", "rk4")]
    print(f"free rigid body, I = diag(1, 2, 3.5), h = 0.05 s, horizon {horizon:g} s")
    for row in rigid:
        if row["diverged_at_s"] is not None:
            print(f"  {row['method']:<16} diverged at t = {row['diverged_at_s']:.1f} s")
            continue
        print(
            f"  {row['method']:<16} {row['time_per_step_us']:>7.1f} us/step  "
            f"max |dE/E| {row['max_abs_energy_error']:.2e}  "
            f"drift/1000 s {row['energy_drift_per_1000s']:+.2e}  momentum {row['momentum_error']:.1e}  "
            f"|RᵀR−I| {row['orthogonality_error']:.1e}"
        )
    if plot:
        _plot(plot, tables, duration)
        print(f"wrote {plot}")
    return {
        "benchmark": "integrators",
        "quick": bool(options.quick),
        "runs": runs,
        "duration_s": duration,
        "work_precision": tables,
        "equal_time_ratios": summary,
        "rigid_body": {"horizon_s": horizon, "rows": rigid},
        "plot": plot,
    }


def plot(record, directory):
    """The work–precision panels (``--plot``'s figure) as ``integrators.png`` in ``directory``."""
    path = Path(directory) / "integrators.png"
    _plot(path, record["work_precision"], record["duration_s"])
    return str(path)
