# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 2. Variational against Runge–Kutta integration
#
# The free rigid body, 𝕀ω̇ = (𝕀ω) × ω and Ṙ = Rω̂ (2.3), conserves its kinetic energy E = ½ωᵀ𝕀ω and its
# spatial angular momentum m = R𝕀ω, and R stays a rotation. A general-purpose integrator such as RK4
# works in the ambient coordinates: each step makes a small error in all three, and over a long run
# the errors add up.
#
# The discrete Euler–Poincaré integrator of Sec. 2.3 (the Lagrange–d'Alembert–Pontryagin principle,
# (2.7)–(2.9) with τ = cay, (2.15)) comes from a discrete variational principle instead:
#
# - it moves on the group, R_{k+1} = R_k cay(hξ_k), so R is a rotation to rounding, whatever h;
# - its discrete Noether theorem makes the spatial momentum an exact invariant (to the Newton
#   tolerance of the implicit step);
# - the energy is not exactly conserved, but its error stays bounded, without secular drift, for
#   exponentially long times: the behaviour of symplectic integrators (Sec. 2.2).
#
# This tutorial measures all three over a long run, for our integrator (`dgmc_drake.mechanics`
# `LieGroupIntegrator`, the update of the `RigidBody` vehicle) and for RK4 at the same step, with the
# body's own continuous equations (`RigidBody.continuous_dynamics`) and the RK4 step of the
# `integrators` benchmark (`dgmc bench integrators` runs the full comparison).
#
# `DGMC_TUTORIAL_SHORT=1` runs a short horizon and exits.

# %%
import time

import numpy as np
from pydrake.geometry import Rgba, Sphere

from dgmc_drake.lie import SO3
from dgmc_drake.programs.integrators import INERTIA, RIGID_START, rk_step
from dgmc_drake.vehicles import RigidBody
from dgmc_drake.viz.interactive import Controls, short_run
from dgmc_drake.viz.meshcat_draw import start_meshcat

SHORT = short_run()

# %% [markdown]
# ## One long run of each
#
# `run(method, h, horizon)` steps the body from the same start (the benchmark's: a tumbling body with
# 𝕀 = diag(1, 2, 3.5)) and records, at every step, the relative energy error, the spatial momentum and
# the body momentum Π = 𝕀ω (for the picture below). The energy *drift* is the least-squares slope of
# the relative energy error over time, per 1000 s, as in the benchmark.


# %%
def run(method, h, horizon, start_velocity=RIGID_START[1]):
    """(record of arrays, statistics) of the free body under ``method`` ("variational" or "rk4")."""
    body = RigidBody(inertia=INERTIA, h=h, map="cay")
    steps = int(round(horizon / h))
    R, w = SO3.exp(RIGID_START[0]), np.asarray(start_velocity, float)
    energy0, momentum0 = 0.5 * w @ INERTIA @ w, R @ INERTIA @ w
    none = np.zeros(3)

    def rhs(t, y):
        R_dot, w_dot = body.continuous_dynamics(y[:9].reshape(3, 3), y[9:], none)
        return np.concatenate([R_dot.ravel(), w_dot])

    energy, momentum, body_momentum = [0.0], [0.0], [INERTIA @ w]
    began = time.perf_counter()
    for k in range(steps):
        if method == "variational":
            R, w, _ = body.integrator.step(R, w)
        else:
            y = rk_step(4, rhs, k * h, np.concatenate([R.ravel(), w]), h)
            R, w = y[:9].reshape(3, 3), y[9:]
        energy.append(0.5 * w @ INERTIA @ w / energy0 - 1)
        momentum.append(np.abs(R @ INERTIA @ w - momentum0).max() / np.abs(momentum0).max())
        body_momentum.append(INERTIA @ w)
    elapsed = time.perf_counter() - began
    times = h * np.arange(steps + 1)
    energy = np.array(energy)
    stats = {
        "drift_per_1000s": float(np.polyfit(times, energy, 1)[0] * 1000),
        "max_energy_error": float(np.abs(energy).max()),
        "momentum_error": float(max(momentum)),
        "orthogonality_error": float(np.abs(R.T @ R - np.eye(3)).max()),
        "us_per_step": 1e6 * elapsed / steps,
    }
    return {"time": times, "energy": energy, "body_momentum": np.array(body_momentum)}, stats


h, horizon = (0.2, 200.0) if SHORT else (0.2, 1000.0)
results = {method: run(method, h, horizon) for method in ("variational", "rk4")}
for method, (_, stats) in results.items():
    print(
        f"  {method:<12} h = {h:g} s over {horizon:g} s: energy drift per 1000 s {stats['drift_per_1000s']:+.2e}, "
        f"max |ΔE/E| {stats['max_energy_error']:.1e}, momentum error {stats['momentum_error']:.1e}, "
        f"|RᵀR − I| {stats['orthogonality_error']:.1e}, {stats['us_per_step']:.0f} µs/step"
    )
variational, rk4 = results["variational"][1], results["rk4"][1]
print(
    f"energy drift: variational {variational['drift_per_1000s']:.1e}, RK4 {rk4['drift_per_1000s']:.1e} "
    f"(per 1000 s, h = {h:g} s)"
)

# %% [markdown]
# What to expect (and what is asserted): the variational integrator's momentum error is at rounding
# level and R stays orthogonal; RK4's momentum and orthogonality errors grow with time. RK4's energy
# drifts steadily (its slope is the drift); the variational integrator's energy error oscillates, and
# its slope is orders of magnitude smaller. RK4 is the more accurate method over a *short* run (it is
# fourth order, ours second); the point is the long run. Each variational step solves an implicit
# equation by Newton's method, so it costs more per step than RK4 here.

# %%
assert variational["momentum_error"] < 1e-9 and variational["orthogonality_error"] < 1e-12
assert rk4["momentum_error"] > 1e3 * variational["momentum_error"]
assert abs(rk4["drift_per_1000s"]) > 100 * abs(variational["drift_per_1000s"])

# %% [markdown]
# ## The picture: body momentum on its sphere
#
# In the body frame, Π = 𝕀ω moves on the sphere |Π| = |m| (momentum conservation) and on the energy
# ellipsoid Πᵀ𝕀⁻¹Π = 2E: along their intersection, a closed curve (a polhode). The Meshcat page draws
# the sphere and the two traces: the variational one (blue) stays on its closed curve; RK4's (orange)
# leaves the sphere and spirals away as energy and momentum drift. Change the step h, the horizon or
# the starting angular velocity ω₀ and click "Run". Bigger steps make RK4's drift plain; the variational
# trace stays closed. A spin mostly about the middle (y) axis, the unstable one, sends Π round the
# separatrix: try ω₀ = (0.1, 1.5, 0.1).

# %%
meshcat = start_meshcat()
meshcat.SetProperty("/Grid", "visible", False)
controls = Controls(meshcat)
controls.slider("h [s]", 0.02, 0.5, 0.01, h)
controls.slider("horizon [s]", 20.0, 5000.0, 10.0, horizon)
spin_names = ["ω₀ x [rad/s]", "ω₀ y [rad/s]", "ω₀ z [rad/s]"]
for name, value in zip(spin_names, RIGID_START[1]):
    controls.slider(name, -3.0, 3.0, 0.05, value)
controls.button("Run")
drifts, view = [], {}


def draw(record, path, colour):
    points = record["body_momentum"]
    if len(points) > 4000:
        points = points[:: len(points) // 4000 + 1]
    meshcat.SetLine(path, np.asfortranarray(points.T), 2.0, colour)


def update(values, events):
    if not events & {"start", "Run"}:
        return
    spin = np.array([values[name] for name in spin_names])
    step, span = values["h [s]"], values["horizon [s]"]
    runs = results if "start" in events else {m: run(m, step, span, spin) for m in ("variational", "rk4")}
    radius = np.linalg.norm(INERTIA @ spin)
    if not drifts or not 0.7 < radius / view["radius"] < 1.4:  # frame the sphere when its size changes much
        meshcat.SetCameraPose(radius * np.array([1.6, -1.6, 1.1]), [0.0, 0.0, 0.0])
        view["radius"] = radius
    meshcat.SetObject("/tutorial/sphere", Sphere(radius), Rgba(0.6, 0.6, 0.6, 0.1))
    draw(runs["variational"][0], "/tutorial/variational", Rgba(0.1, 0.3, 0.9, 1))
    draw(runs["rk4"][0], "/tutorial/rk4", Rgba(0.95, 0.5, 0.0, 1))
    ours, theirs = runs["variational"][1], runs["rk4"][1]
    print(
        f"  h = {step:g} s, {span:g} s, ω₀ = {np.round(spin, 2).tolist()}: energy drift per 1000 s variational "
        f"{ours['drift_per_1000s']:+.1e}, RK4 {theirs['drift_per_1000s']:+.1e}; "
        f"momentum error {ours['momentum_error']:.0e} "
        f"against {theirs['momentum_error']:.0e}"
    )
    assert ours["momentum_error"] < 1e-9
    drifts.append((ours["drift_per_1000s"], theirs["drift_per_1000s"]))


controls.loop(
    update, script=[{"ω₀ x [rad/s]": 0.1, "ω₀ y [rad/s]": 1.5, "ω₀ z [rad/s]": 0.1, "h [s]": 0.25, "Run": None}]
)
print(f"integrators: runs drawn: {len(drifts)}; the variational integrator conserved momentum to < 1e-9 in each")
