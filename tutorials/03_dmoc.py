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
# # 3. DMOC: optimal control on SO(3) and the boat
#
# Discrete Mechanics and Optimal Control (Sec. 2.4) turns an optimal control problem into a finite
# nonlinear program. Its unknowns are the configurations g_1..g_N, the segment velocities ξ_0..ξ_{N−1},
# the controls and, when the final time is free, the step h. Its constraints are the discrete
# equations of motion of Sec. 2.3:
#
#     g_{k+1} = g_k τ(hξ_k)                                              (2.9)
#     (dτ⁻¹_{hξ_k})* μ_k − (dτ⁻¹_{−hξ_{k−1}})* μ_{k−1} = f̃_k,  μ_k = 𝕀ξ_k     (2.7)
#
# with the boundary conditions (2.11)–(2.12) joining the given start and goal velocities. The cost is
# the control effort Σ (h/2)|u_k|². This is problem (2.16). `DmocProblem` poses it as a Drake
# `MathematicalProgram` (with τ = cay its constraints are symbolic, evaluated in C++) and SNOPT solves it.
#
# Two ingredients make it work in practice (Sec. 2.9):
#
# - **initial guesses (2.9.1)**: a curve on the group that meets both ends exactly (a quadratic in the
#   algebra), with forces fitted to it;
# - **refinement (2.9.2)**: solve at N = 8, resample the solution on the group to 16 segments, re-solve,
#   and so on up to N. Each stage starts next to its answer.
#
# Part 1 reorients an asymmetric rigid body (Sec. 2.10.1). Part 2 steers the boat with two thrusters
# under wind (Sec. 2.10.3, Fig. 2.11). Both use the problems of the programs `so3-reorientation` and
# `boat-wind`. Every solution is re-checked independently: the vehicle's own integrator re-simulates
# the optimal controls from the start, and the end must land on the goal.
#
# `DGMC_TUTORIAL_SHORT=1` solves small versions and exits.

# %%
import numpy as np
from pydrake.geometry import Rgba
from pydrake.math import RigidTransform, RotationMatrix

from dgmc_drake.geometry.world import embed
from dgmc_drake.lie import SO3
from dgmc_drake.optimization import RESIMULATION_TOLERANCE, solve_with_refinement
from dgmc_drake.programs import boat_wind, so3_reorientation
from dgmc_drake.viz.interactive import Controls, plots_dir, short_run
from dgmc_drake.viz.meshcat_draw import start_meshcat
from dgmc_drake.viz.plots import plot_trajectory
from dgmc_drake.viz.scene_draw import draw_path, replay_vehicle

SHORT = short_run()
BLUE, ORANGE, GREY = Rgba(0.1, 0.3, 0.9, 1), Rgba(0.95, 0.5, 0.0, 1), Rgba(0.5, 0.5, 0.5, 0.35)

# %% [markdown]
# ## Part 1: reorienting a rigid body
#
# The body has 𝕀 = diag(1, 2, 3), starts at rest at the identity and must be at rest at the goal
# rotation after T = 1 s. `so3_reorientation.make_problem(goal, T)` returns the problem as a function
# of N, which is what refinement needs.

# %%
goal = so3_reorientation.goal_rotation(0)  # 2.06 rad about a tilted axis
make = so3_reorientation.make_problem(goal, 1.0)
N = 32
problem = make(N)
solution = problem.solve("snopt")
error = problem.resimulation_error(solution)
print(
    f"SO(3), N = {N}: {solution.status}; {solution.iterations} iterations, {solution.solve_time_s:.2f} s, "
    f"cost {solution.cost:.4f}; the body's integrator re-simulates the controls to the goal within {error:.1e}"
)
assert solution.success and error < RESIMULATION_TOLERANCE

# %% [markdown]
# **Refinement, and convergence in N.** The discrete optimum converges to the continuous one at second
# order: each doubling of N should shrink the change in the optimal cost about four-fold.

# %%
final, stages = solve_with_refinement(make, 64 if SHORT else 128, coarsest=4)
for stage in stages:
    print(
        f"  N = {stage.problem.N:3d}: {stage.iterations:3d} iterations, {stage.solve_time_s:.2f} s, "
        f"cost {stage.cost:.6f}"
    )
costs = [stage.cost for stage in stages]
ratios = [(a - b) / (b - c) for a, b, c in zip(costs, costs[1:], costs[2:])]
print(
    "refinement: the cost changes shrink by "
    + ", ".join(f"{r:.2f}" for r in ratios)
    + " per doubling of N (second order: 4)"
)
assert final.success and all(3.0 < r < 5.0 for r in ratios)

# %% [markdown]
# **Drag the goal, change N.** The Meshcat page shows the body (an ellipsoid with its inertia's
# proportions) flying the optimal reorientation, a grey ghost at the goal, and the paths traced by the
# tips of its body axes (red x, green y, blue z). The goal is a rotation vector (axis × angle): move its
# sliders and the problem is re-solved at once: the program of each N is built once, and a new goal
# only changes its goal constraint and momentum (`set_goal`). "Refine" solves the same problem coarse
# to fine, drawing each stage (light = coarse) so you can watch the paths converge.

# %%
meshcat = start_meshcat()


def as_pose(R):
    g = np.eye(4)
    g[:3, :3] = R
    return g


def draw_axes(path, g, width=3.0, alpha=1.0):
    for axis, colour in enumerate(((0.85, 0.1, 0.1), (0.1, 0.7, 0.1), (0.1, 0.2, 0.85))):
        tips = g[:, :, axis] * 0.8
        meshcat.SetLine(f"{path}/{axis}", np.asfortranarray(tips.T), width, Rgba(*colour, alpha))


def show_rotation(trajectory, vehicle):
    meshcat.Delete("/so3/stages")
    draw_axes("/so3/axes", trajectory.g)
    replay_vehicle(meshcat, "/so3/body", vehicle, [as_pose(R) for R in trajectory.g], trajectory.time)


meshcat.SetCameraPose([1.6, -2.2, 1.2], [0.0, 0.0, 0.0])
meshcat.SetObject("/so3/goal", problem.vehicle.default_shape(), GREY)
meshcat.SetTransform("/so3/goal", RigidTransform(as_pose(goal)))
show_rotation(solution.trajectory, problem.vehicle)

controls = Controls(meshcat, stop="Next: the boat")
axis_names = ["goal ω_x [rad]", "goal ω_y [rad]", "goal ω_z [rad]"]
for name, value in zip(axis_names, so3_reorientation.DEFAULT_GOAL):
    controls.slider(name, -2.5, 2.5, 0.05, value)
controls.slider("N", 8, 128, 8, N)
controls.button("Refine")
solved = []
programs = {}  # N → the program of that N, built once and re-posed for each new goal (`set_goal`)


def update(values, events):
    if "start" in events:
        return
    target = SO3.exp(np.array([values[name] for name in axis_names]))
    n = int(values["N"])
    maker = so3_reorientation.make_problem(target, 1.0)
    meshcat.SetTransform("/so3/goal", RigidTransform(as_pose(target)))
    levels = []
    if "Refine" in events:
        result, levels = solve_with_refinement(maker, n, coarsest=4)
        current = result.problem
        print("  refinement: " + ", ".join(f"N = {s.problem.N}: {s.iterations} it, cost {s.cost:.4f}" for s in levels))
    else:
        current = programs.get(n)
        if current is None:
            current = programs[n] = maker(n)
        else:
            current.set_goal((target, np.zeros(3)))
        result = current.solve("snopt")
    miss = current.resimulation_error(result)
    print(
        f"  goal {np.round([values[name] for name in axis_names], 2).tolist()}, N = {n}: {result.status}; "
        f"{result.iterations} iterations, {result.solve_time_s:.2f} s, cost {result.cost:.4f}, "
        f"re-simulated goal error {miss:.1e}"
    )
    if result.success:
        show_rotation(result.trajectory, current.vehicle)
    for i, stage in enumerate(levels[:-1]):  # the coarser stages, light to dark
        draw_axes(f"/so3/stages/{stage.problem.N}", stage.trajectory.g, 1.5, 0.25 + 0.5 * i / len(levels))
    solved.append(result.success and miss < RESIMULATION_TOLERANCE)


controls.loop(update, script=[{"goal ω_z [rad]": 0.5, "N": 16}, {"N": 64, "Refine": None}])
assert all(solved), "a re-solve of the reorientation failed its re-check"

# %% [markdown]
# ## Part 2: the boat under wind (Fig. 2.11)
#
# The boat lives on SE(2). It has two thrusters ±0.5 m off its long axis, |u| ≤ 10 N each, and no
# sideways thrust: it is underactuated and must turn to move sideways. The wind is a constant force
# in the world frame. Scenario 1 of `boat-wind`: from rest at the origin to rest at (x, y, θ) =
# (12, 6, 0) in 20 s against a crosswind of (0, −1) N. The thesis calls N = 32 "real-time". Here is
# the solve time against the 20 s of the plan.

# %%
scenario = boat_wind.SCENARIOS["1"]
rest = np.zeros(3)


def boat_maker(x, y, theta, wind):
    """The boat's problem to (x, y, θ) under ``wind``, as a function of N."""
    return boat_wind.make_problem((np.eye(3), rest), (boat_wind.pose(theta, x, y), rest), wind, scenario["duration"])


N_boat = 16 if SHORT else 32
boat = boat_maker(*scenario["goal"][1:], scenario["goal"][0], scenario["wind"])(N_boat)
boat_solution = boat.solve("snopt")
miss = boat.resimulation_error(boat_solution)
thrust = np.abs(boat_solution.trajectory.controls).max()
print(
    f"boat, N = {N_boat}: {boat_solution.status}; {boat_solution.iterations} iterations "
    f"in {boat_solution.solve_time_s:.2f} s "
    f"for a {boat_solution.trajectory.duration:g} s plan "
    f"({boat_solution.trajectory.duration / boat_solution.solve_time_s:.0f}x real time); "
    f"cost {boat_solution.cost:.3f}, largest thrust {thrust:.2f} N, re-simulated goal error {miss:.1e}"
)
assert boat_solution.success and miss < RESIMULATION_TOLERANCE and thrust <= boat_wind.THRUST_LIMIT + 1e-6
png = plots_dir() / "03_boat.png"
plot_trajectory(
    boat_solution.trajectory, png, vehicle=boat.vehicle, title="boat under a crosswind (Fig. 2.11, scenario 1)"
)
print(f"wrote {png}")

# %% [markdown]
# The plot has Fig. 2.11's panels: the configuration (θ, x, y), the body velocity and the two thrusts
# over time. In Meshcat: drag the goal and the wind; the problem is re-solved coarse to fine from N = 8
# and the boat replays the new plan; the grey line is the wind's direction and strength. The boat's
# solves are sensitive to the guess. For the goal (10, 4, 0) at N = 32, SNOPT failed from the quadratic
# guess (1056 iterations) and took 987 iterations from the last solution; refinement took 99 + 263 +
# 274 iterations, about 4 s (measured on 2 busy cores).

# %%
meshcat.Delete("/so3")
meshcat.SetCameraPose([6.0, -14.0, 16.0], [6.0, 4.0, 0.0])
controls = Controls(meshcat)
for name, lower, upper, value in (
    ("goal x [m]", -5.0, 20.0, scenario["goal"][1]),
    ("goal y [m]", -5.0, 15.0, scenario["goal"][2]),
    ("goal θ [rad]", -3.0, 3.0, scenario["goal"][0]),
    ("wind x [N]", -2.0, 2.0, scenario["wind"][0]),
    ("wind y [N]", -2.0, 2.0, scenario["wind"][1]),
):
    controls.slider(name, lower, upper, 0.1 if "wind" in name else 0.25, value)
controls.slider("N", 8, 64, 4, N_boat)
last = {"solution": boat_solution}
boats = []


def show_boat(problem, trajectory, values):
    draw_path(meshcat, "/boat/path", trajectory.g, planar=True, plane_height=0.1)
    meshcat.SetObject("/boat/goal", problem.vehicle.default_shape(), GREY)
    R, p = embed(boat_wind.pose(values["goal θ [rad]"], values["goal x [m]"], values["goal y [m]"]), True, 0.1)
    meshcat.SetTransform("/boat/goal", RigidTransform(RotationMatrix(R), p))
    wind = 3 * np.array([values["wind x [N]"], values["wind y [N]"]])
    meshcat.SetLine(
        "/boat/wind", np.array([[0.0, wind[0]], [-2.0, -2.0 + wind[1]], [0.1, 0.1]]), 3.0, Rgba(0.4, 0.4, 0.4, 1)
    )
    replay_vehicle(
        meshcat,
        "/boat/hull",
        problem.vehicle,
        trajectory.g,
        trajectory.time,
        color=(0.9, 0.3, 0.2, 1),
        planar=True,
        plane_height=0.1,
    )


def update_boat(values, events):
    n = int(values["N"])
    wind = (values["wind x [N]"], values["wind y [N]"])
    make = boat_maker(values["goal x [m]"], values["goal y [m]"], values["goal θ [rad]"], wind)
    current = make(n)
    if "start" in events:
        result = last["solution"]
    else:
        result, stages = solve_with_refinement(make, n, coarsest=4)
        current = result.problem
        print("  coarse to fine: " + ", ".join(f"N = {s.problem.N}: {s.iterations} it" for s in stages))
    error = current.resimulation_error(result)
    print(
        f"  boat to ({values['goal x [m]']:g}, {values['goal y [m]']:g}, {values['goal θ [rad]']:g}), "
        f"wind {wind}, N = {n}: "
        f"{result.status}; {result.iterations} iterations, {result.solve_time_s:.2f} s, cost {result.cost:.3f}, "
        f"re-simulated goal error {error:.1e}"
    )
    if result.success:
        last["solution"] = result
        show_boat(current, result.trajectory, values)
    boats.append(result.success and error < RESIMULATION_TOLERANCE)


controls.loop(update_boat, script=[{"goal x [m]": 10.0, "goal y [m]": 4.0}])
assert all(boats), "a re-solve of the boat failed its re-check"
print(
    f"dmoc: reorientation re-solved {len(solved)} times, the boat {len(boats)} times; "
    "every solution re-simulated onto its goal"
)
