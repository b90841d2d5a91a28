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
# # 5. Nonholonomic integrators: the car and the snakeboard
#
# Wheels constrain velocities, not positions: a car cannot slide sideways, yet it can park anywhere.
# Chapter 3 treats such systems on Q = M × G, with shape r ∈ M (wheel angle, steering) and the pose
# g ∈ G = SE(2) as the symmetry. The constraints fix part of the body velocity through a connection,
# ξ = −𝒜(r)u + Ω (Sec. 3.2). The discrete Lagrange–d'Alembert–Pontryagin principle gives the *reduced
# nonholonomic integrator* (3.36)/(3.40), with g_{k+1} = g_k exp(hξ_k) and a quadrature point α for
# the shape.
#
# - **The car** (Sec. 3.4.1): rear-wheel torque f^ψ and steering rate u^σ. Its integrator (3.39) is
#   fully explicit. Each step is an exponential arc with no side velocity, so the no-slip constraint
#   holds exactly along every segment, not only at the nodes.
# - **The snakeboard** (Sec. 3.4.2) has no propulsion. Twisting the rotor while steering the wheels
#   builds up speed through the momentum μ₁ about the instantaneous centre of rotation (3.44).
#
# The thesis' claim (Fig. 3.4, 3.6): over one-minute trajectories under sinusoidal inputs the
# integrator is "as accurate as RK2, at a fraction of the computational complexity". Part 1 measures
# that with the `integrators` benchmark's own cases and methods (`dgmc bench integrators` runs the full
# study). Part 2 uses the snakeboard's integrator as the constraint of an optimal control problem
# (Sec. 3.5) and lets you pick where the board must go.
#
# `DGMC_TUTORIAL_SHORT=1` runs fewer and shorter trajectories and exits.

# %%
import math

import numpy as np
from pydrake.geometry import Rgba
from scipy.integrate import solve_ivp

from dgmc_drake.optimization import RESIMULATION_TOLERANCE
from dgmc_drake.programs import integrators, snakeboard_gait
from dgmc_drake.vehicles import Car
from dgmc_drake.viz.interactive import Controls, short_run
from dgmc_drake.viz.meshcat_draw import start_meshcat
from dgmc_drake.viz.scene_draw import animate, draw_vehicle
from dgmc_drake.viz.vehicle_geometry import vehicle_visual

SHORT = short_run()
BLUE, ORANGE, GREEN = Rgba(0.1, 0.3, 0.9, 1), Rgba(0.95, 0.5, 0.0, 1), Rgba(0.1, 0.6, 0.2, 1)

# %% [markdown]
# ## Part 1: accuracy against Runge–Kutta
#
# Random initial states and sinusoidal inputs (the benchmark's `car_case` and `snakeboard_case`);
# the final position error against a tight reference (DOP853, rtol 1e-11) on the continuous equations,
# for our integrator and for RK2 and RK4 on the same equations, at each step h.

# %%
runs, duration, steps = (3, 10.0, (0.1, 0.05)) if SHORT else (20, 60.0, (0.1, 0.05, 0.025))
orders = {}
for name in ("car", "snakeboard"):
    rows = integrators.work_precision(name, runs, duration, steps)
    print(f"{name}: {runs} runs of {duration:g} s; mean final position error [m] (wall time per run [ms])")
    for h in steps:
        cells = {r["method"]: r for r in rows if r["h"] == h}
        print(
            f"  h = {h:<6g}"
            + "".join(
                f"  {m}: {cells[m]['mean_position_error']:.2e} ({1e3 * cells[m]['mean_wall_time_s']:.2f})"
                for m in ("variational", "rk2", "rk4")
            )
        )
    ours = [r["mean_position_error"] for r in rows if r["method"] == "variational"]
    rk2 = [r["mean_position_error"] for r in rows if r["method"] == "rk2"]
    orders[name] = ours[0] / ours[1]
    print(
        f"{name}: halving h divides our error by {orders[name]:.2f} (second order: 4); "
        f"at h = {steps[0]:g} our error is "
        f"{ours[0] / rk2[0]:.2f}x RK2's"
    )
    assert 3.0 < orders[name] < 5.0 and ours[0] < 2.0 * rk2[0]

# %% [markdown]
# What this shows (and asserts): our integrator is second order, and its error is within a factor 2 of
# RK2's at the same step (on the car it is smaller). RK4, fourth order, is far more accurate at the
# same step on these short, smooth runs. The wall times are printed, not asserted. They come from
# per-step Python code written in the same style for all methods, and the shared machine makes them
# noisy. Ours needs one evaluation per step, RK2 two and RK4 four.
#
# ## Drive the car
#
# Sinusoidal inputs: wheel torque A_f sin(w_f t) and steering rate A_σ sin(w_σ t). The car is stepped by
# its integrator (blue) and by RK4 at the same step (orange), against the reference (green). Move the
# sliders: the paths are recomputed at once. At large steps the difference shows.

# %%
meshcat = start_meshcat()
meshcat.SetCameraPose([0.0, -6.0, 9.0], [0.0, 1.0, 0.0])
controls = Controls(meshcat, stop="Next: the snakeboard")
for name, lower, upper, step, value in (
    ("torque amplitude [N·m]", 0.0, 0.3, 0.01, 0.05),
    ("torque frequency [rad/s]", 0.1, 2.0, 0.05, 0.5),
    ("steering amplitude [1/s]", 0.0, 1.5, 0.05, 0.5),
    ("steering frequency [rad/s]", 0.1, 2.0, 0.05, 0.7),
    ("h [s]", 0.01, 0.5, 0.01, 0.1),
    ("duration [s]", 5.0, 60.0, 1.0, 20.0 if SHORT else 40.0),
):
    controls.slider(name, lower, upper, step, value)
drives = []


def drive(values):
    """Positions of the car's integrator, RK4 and the reference under the sliders' inputs (start: at rest
    pointing along x, wheel rate 5 rad/s)."""
    a_f, w_f = values["torque amplitude [N·m]"], values["torque frequency [rad/s]"]
    a_s, w_s = values["steering amplitude [1/s]"], values["steering frequency [rad/s]"]
    h, T = values["h [s]"], values["duration [s]"]
    car, count = Car(h=h), int(round(T / h))

    def control(t):
        return (a_f * math.sin(w_f * t), a_s * math.sin(w_s * t))

    y0 = [0.0, 0.0, 0.0, 0.0, 0.0, 5.0]  # (θ, x, y, ψ, σ, ψ̇)
    state, ours = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0), [(0.0, 0.0)]
    for k in range(count):
        state = car.advance(state, control((k + car.alpha) * h))
        ours.append(state[2:4])
    rhs = lambda t, y: car.reduced_dynamics(y, control(t))  # noqa: E731
    y, rk4 = np.array(y0), [(0.0, 0.0)]
    for k in range(count):
        y = integrators.rk_step(4, lambda t, z: np.array(rhs(t, z)), k * h, y, h)
        rk4.append(tuple(y[1:3]))
    times = h * np.arange(count + 1)
    reference = solve_ivp(rhs, (0.0, times[-1]), y0, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=times).y[1:3].T
    return np.array(ours), np.array(rk4), reference


def update_car(values, events):
    ours, rk4, reference = drive(values)
    for path, points, colour in (("ours", ours, BLUE), ("rk4", rk4, ORANGE), ("reference", reference, GREEN)):
        xyz = np.column_stack([points, np.full(len(points), 0.05)])
        meshcat.SetLine(f"/car/{path}", np.asfortranarray(xyz.T), 3.0, colour)
    errors = (np.linalg.norm(ours[-1] - reference[-1]), np.linalg.norm(rk4[-1] - reference[-1]))
    print(
        f"  h = {values['h [s]']:g} s over {values['duration [s]']:g} s: final position error ours {errors[0]:.2e} m, "
        f"RK4 {errors[1]:.2e} m"
    )
    drives.append(errors)


controls.loop(update_car, script=[{"steering amplitude [1/s]": 1.0, "h [s]": 0.25}])

# %% [markdown]
# ## Part 2: an optimal snakeboard gait (Sec. 3.5)
#
# The board starts at rest and must come to rest at (x, y, θ) in T seconds with minimum torque. The
# constraints of the program are the board's own integrator steps, x_{k+1} = step(x_k, u_k)
# (`DiscreteUpdateProblem`, the same update the Drake `LeafSystem` runs). The initial guess is a
# sinusoidal rotor/steering gait; SNOPT shapes it into a maneuver that ends on the goal.
# `snakeboard_gait.pose_problem` is the `snakeboard-gait` program's posing of it.


# %%
def solve_gait(x, y, theta, T, N):
    board, problem, guess = snakeboard_gait.pose_problem(N, T, snakeboard_gait.goal_pose(x, y, theta))
    solution = problem.solve("snopt", initial_guess=guess)
    states = board.simulate(board.initial_state(), solution.trajectory.controls)  # the independent re-check
    end = states[-1]
    goal = snakeboard_gait.goal_pose(x, y, theta)
    miss = max(
        float(np.abs(board.configuration(end) - goal).max()),
        *(abs(end[i] - v) for i, v in snakeboard_gait.REST.items()),
    )
    print(
        f"  snakeboard to ({x:g}, {y:g}, {theta:g}) in {T:g} s, N = {N}: {solution.status}; "
        f"{solution.iterations} iterations, "
        f"{solution.solve_time_s:.2f} s, cost {solution.cost:.6f}, re-simulated goal error {miss:.1e}"
    )
    return board, solution, states, miss


board, gait, states, miss = solve_gait(0.5, 0.0, 0.0, 6.0, 30)
assert gait.success and miss <= RESIMULATION_TOLERANCE

# %% [markdown]
# **In Meshcat**: the board (yellow), its two wheel trucks steered by ∓φ (black: the truck at the
# board's +x end along −φ, the other along +φ, as the constraints of Sec. 3.4.2 say) and the rotor
# turning by ψ (red) replay the maneuver; the blue line is the board's path. Set the goal and the
# time, and click "Solve". Sideways goals need more twisting: watch the gait change.


# %%
def show_board(board, states):
    meshcat.Delete("/board")
    g = states[:, :9].reshape(-1, 3, 3)
    visual = vehicle_visual(board)
    plane = visual.dimensions["wheel_radius"]  # the wheels on the ground
    draw_vehicle(meshcat, "/board", (), (0.9, 0.75, 0.1, 1), visual=visual, shape=states[0, 12:14])
    xy = g[:, :2, 2]
    meshcat.SetLine("/board/path", np.asfortranarray(np.column_stack([xy, np.full(len(xy), 0.02)]).T), 3.0, BLUE)
    animate(
        meshcat,
        "/board",
        g,
        board.h * np.arange(len(g)),
        planar=True,
        plane_height=plane,
        visual=visual,
        shape=states[:, 12:14],
    )


meshcat.Delete("/car")
meshcat.SetCameraPose([0.3, -2.5, 2.5], [0.3, 0.0, 0.0])
show_board(board, states)
controls = Controls(meshcat)
for name, lower, upper, step, value in (
    ("goal x [m]", -1.0, 1.5, 0.05, 0.5),
    ("goal y [m]", -1.0, 1.0, 0.05, 0.0),
    ("goal θ [rad]", -1.5, 1.5, 0.05, 0.0),
    ("T [s]", 3.0, 12.0, 0.5, 6.0),
    ("N", 16, 60, 2, 30),
):
    controls.slider(name, lower, upper, step, value)
controls.button("Solve")
gaits = []


def update_board(values, events):
    if "Solve" not in events:
        return
    board, solution, states, miss = solve_gait(
        values["goal x [m]"], values["goal y [m]"], values["goal θ [rad]"], values["T [s]"], int(values["N"])
    )
    ok = solution.success and miss <= RESIMULATION_TOLERANCE
    if ok:
        show_board(board, states)
    gaits.append(ok)


controls.loop(update_board, script=[{"goal y [m]": 0.2, "Solve": None}])
assert all(gaits), "a snakeboard gait failed its re-check"
print(
    f"nonholonomic: second order on the car ({orders['car']:.2f}) and the snakeboard ({orders['snakeboard']:.2f}); "
    f"car drives: {len(drives)}; gaits solved and re-simulated onto their goals: {1 + len(gaits)}"
)
