"""Benchmark: the variational Lie-group integrator against Runge–Kutta methods, side by side.

Free rigid body on SO(3) over a long horizon (10⁴ s by default): energy, spatial angular momentum and
orthogonality of R for the discrete Euler–Poincaré integrator (cay and exp) and for explicit RK2
(midpoint) and RK4 on the same ODE Ṙ = Rω̂, 𝕀ω̇ = (𝕀ω) × ω, written in the same numpy style, at equal
step h. Secular drift is the least-squares slope of the relative energy error against time.
"""

import time

import numpy as np

from dgmc_drake.lie import SO3
from dgmc_drake.mechanics import LieGroupIntegrator

SUMMARY = "variational integrators vs RK2/RK4: free rigid body energy/momentum drift over 1e4 s (bench only)"

INERTIA = np.diag([1.0, 2.0, 3.5])
START = (np.array([0.3, -0.2, 0.9]), np.array([1.0, 0.3, -2.0]))


def add_arguments(parser):
    parser.add_argument("--horizon", type=float, default=1e4, help="simulated time, s (default 1e4)")
    parser.add_argument("--h", type=float, default=0.05, help="time step, s (default 0.05)")


def _rigid_body_rhs(R, w, inertia, inertia_inv):
    return R @ SO3._hat(w), inertia_inv @ np.cross(inertia @ w, w)


def _rk_step(order, R, w, h, inertia, inertia_inv):
    if order == 2:
        dR1, dw1 = _rigid_body_rhs(R, w, inertia, inertia_inv)
        dR2, dw2 = _rigid_body_rhs(R + h / 2 * dR1, w + h / 2 * dw1, inertia, inertia_inv)
        return R + h * dR2, w + h * dw2
    dR1, dw1 = _rigid_body_rhs(R, w, inertia, inertia_inv)
    dR2, dw2 = _rigid_body_rhs(R + h / 2 * dR1, w + h / 2 * dw1, inertia, inertia_inv)
    dR3, dw3 = _rigid_body_rhs(R + h / 2 * dR2, w + h / 2 * dw2, inertia, inertia_inv)
    dR4, dw4 = _rigid_body_rhs(R + h * dR3, w + h * dw3, inertia, inertia_inv)
    return R + h / 6 * (dR1 + 2 * dR2 + 2 * dR3 + dR4), w + h / 6 * (dw1 + 2 * dw2 + 2 * dw3 + dw4)


def _run(method, horizon, h, samples=2000):
    steps = int(round(horizon / h))
    every = max(1, steps // samples)
    R, w = SO3.exp(START[0]), START[1].copy()
    inertia_inv = np.linalg.inv(INERTIA)
    energy0 = 0.5 * w @ INERTIA @ w
    momentum0 = R @ INERTIA @ w
    times, energy_errors = [], []
    if method.startswith("variational"):
        integrator = LieGroupIntegrator(SO3, INERTIA, h, method.split("-")[1])
        advance = lambda R, w: integrator.step(R, w)[:2]  # noqa: E731
    else:
        order = int(method[2])
        advance = lambda R, w: _rk_step(order, R, w, h, INERTIA, inertia_inv)  # noqa: E731
    began = time.perf_counter()
    for k in range(1, steps + 1):
        R, w = advance(R, w)
        if k % every == 0:
            times.append(k * h)
            energy_errors.append((0.5 * w @ INERTIA @ w) / energy0 - 1)
    elapsed = time.perf_counter() - began
    times, energy_errors = np.array(times), np.array(energy_errors)
    slope = np.polyfit(times, energy_errors, 1)[0]
    return {
        "method": method, "h": h, "steps": steps, "wall_time_s": elapsed, "time_per_step_us": 1e6 * elapsed / steps,
        "max_abs_energy_error": float(np.abs(energy_errors).max()),
        "final_energy_error": float(energy_errors[-1]),
        "energy_drift_per_1000s": float(slope * 1000),
        "momentum_error": float(np.abs(R @ INERTIA @ w - momentum0).max() / np.abs(momentum0).max()),
        "orthogonality_error": float(np.abs(R.T @ R - np.eye(3)).max()),
    }


def bench(options):
    horizon = 20.0 if options.quick else options.horizon
    rows = [_run(method, horizon, options.h) for method in ("variational-cay", "variational-exp", "rk2", "rk4")]
    print(f"free rigid body, I = diag(1, 2, 3.5), h = {options.h} s, horizon {horizon:g} s")
    print(f"{'method':<16} {'us/step':>8} {'max |dE/E|':>11} {'drift/1000s':>12} {'momentum':>9} {'|RᵀR−I|':>9}")
    for row in rows:
        print(f"{row['method']:<16} {row['time_per_step_us']:>8.1f} {row['max_abs_energy_error']:>11.2e} "
              f"{row['energy_drift_per_1000s']:>12.2e} {row['momentum_error']:>9.1e} {row['orthogonality_error']:>9.1e}")
    by = {row["method"]: row for row in rows}
    ratios = {
        "rk4_over_cay_time_per_step": by["rk4"]["time_per_step_us"] / by["variational-cay"]["time_per_step_us"],
        "rk4_over_cay_max_energy_error": by["rk4"]["max_abs_energy_error"] / by["variational-cay"]["max_abs_energy_error"],
    }
    print(f"RK4/cay: time per step {ratios['rk4_over_cay_time_per_step']:.2f}, "
          f"max energy error {ratios['rk4_over_cay_max_energy_error']:.2e}")
    return {"benchmark": "integrators", "section": "free rigid body", "quick": bool(options.quick),
            "horizon_s": horizon, "rows": rows, "ratios": ratios,
            "missing": "car and snakeboard work-precision comparison (Fig. 3.4, 3.6): not yet implemented"}
