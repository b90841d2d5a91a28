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
# # 4. The helicopter in the canyon; obstacles and homotopy
#
# **Part 1** flies the simple helicopter of Sec. 2.10.2 through a canyon (Fig. 2.5–2.8). The helicopter
# lives on SE(3). It is underactuated: collective thrust along its rotor axis and a yaw torque are its
# inputs, and the main rotor's blade pitch and roll angles are *control parameters* (Sec. 2.7). They tilt
# the thrust and cost nothing in the effort Σ (h/2)|u|². The DMOC problem (2.16) gets a free final time
# and one obstacle constraint per knot: the signed distance from the fuselage box and the rotor disk to
# the terrain is at least d_s. Drake's SceneGraph computes these distances against the terrain split into
# 1440 convex prisms (`dgmc_drake.geometry`). The initial guess flies through the scene's guide point,
# the northern passage round the mountain.
#
# **Part 2** is homotopy continuation (Ch. 5). When a good guess is hard to find, solve an easy problem
# first and deform it into the real one: the embedding method (5.1) solves H(x, λ) = 0 at λ = 1 (easy),
# then at smaller λ, each stage from the last solution, until λ = 0 (the real problem). The step in λ
# adapts: a failed stage halves it. Sec. 5.3.1 grows obstacles from points (Fig. 5.1) or smooths rough
# terrain.
#
# Part 2 runs `car-tunnel --homotopy` live: the car of Sec. 3.4.1 through a tunnel whose disks and
# polygons grow from points (seconds per chain).
#
# **Part 3** replays the canyon's own homotopy (`dgmc run helicopter-canyon --homotopy`, Sec. 5.3.1.1,
# how the thesis computed Fig. 2.5): no guide point, the straight guess through the mountain, and the
# terrain's distance blended into ρ^λ = λ|q − q₁| + (1 − λ)ρ with q₁ at the mountain's centre. That chain
# takes about 25 s, so the tutorial replays a stored one (`tutorials/data/canyon_homotopy.json`).
#
# **Part 4** flies the canyon's optimum closed loop in gusts: open loop, TVLQR and DMOC model-predictive
# control (`dgmc_drake.control`), with a slider for the gust's strength.
#
# The full solves take seconds to tens of seconds. The short run (`DGMC_TUTORIAL_SHORT=1`) starts from the stored
# solutions in `tutorials/data/` instead (`python -m dgmc_drake.tutorials.make_data` writes them). It
# re-solves the canyon from the stored optimum, which must still be an optimum of today's problem, and
# re-solves the tunnel chain's last stage from its stored previous stage. Then it re-checks both.

# %%

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from dgmc_drake import results
from dgmc_drake.cli import TUTORIALS_DIR
from dgmc_drake.geometry import SceneWorld, add_clearance_constraints, load_scene
from dgmc_drake.geometry.constraints import BETWEEN_KNOTS, segment_configurations
from dgmc_drake.geometry.world import embed
from dgmc_drake.homotopy import shrunk
from dgmc_drake.optimization import RESIMULATION_TOLERANCE, DiscreteTrajectory
from dgmc_drake.optimization.initialization import through_points
from dgmc_drake.optimization.solvers import print_progress
from dgmc_drake.programs import car_tunnel, helicopter_canyon
from dgmc_drake.viz.interactive import Controls, plots_dir, short_run
from dgmc_drake.viz.meshcat_draw import start_meshcat
from dgmc_drake.viz.plots import plot_trajectory
from dgmc_drake.viz.scene_draw import draw_scene, draw_tube, draw_vehicle, replay_vehicle
from dgmc_drake.viz.vehicle_geometry import vehicle_visual

SHORT = short_run()
DATA = TUTORIALS_DIR / "data"

# %% [markdown]
# ## Part 1: the canyon
#
# `helicopter_canyon.make_problem` poses the flight between the scene's two hover states (free final
# time in 4–20 s, body rates ≤ 1 rad/s). `add_clearance_constraints` adds the terrain, along the whole
# path: with `between_knots=M` every segment g_k τ(s h ξ_k) is sampled at M + 1 points, each kept d_s plus
# a bound on how far the helicopter can move to the next half-way point, so no point of the path comes
# closer than d_s (knots alone let the path between them dip to half of d_s here).

# %%
scene = load_scene("canyon")
world = SceneWorld(scene)
SAFETY, MAX_RATE, N = 0.5, 1.0, 30
# A warm start at (or next to) an optimum gives SNOPT no Hessian estimate; it certifies the optimum of the
# sampled path constraints at an optimality tolerance of 1e-5, not 1e-6.
WARM = {**helicopter_canyon.SNOPT_OPTIONS, **helicopter_canyon.HOMOTOPY_POLISH["snopt"]}


def canyon_problem(safety, max_rate, n):
    """(problem, its clearance constraints)."""
    problem = helicopter_canyon.make_problem(scene, n, (4.0, 20.0), max_rate)
    return problem, add_clearance_constraints(problem, world, safety, between_knots=BETWEEN_KNOTS)


def from_record(record, problem):
    """The `DiscreteTrajectory` of a result file (inputs and control parameters back in one array)."""
    controls = np.zeros((record["N"], problem.control_size))
    controls[:, problem.input_indices] = record["controls"]
    controls[:, problem.parameter_indices] = record["control_parameters"]
    g = np.array(record["configurations"], dtype=float).reshape(-1, 4, 4)
    return DiscreteTrajectory(
        g, np.array(record["velocities"], dtype=float), controls, record["time"][1] - record["time"][0]
    )


def check_flight(problem, solution, safety):
    """(re-simulated goal error, clearance along the path sampled 20 times per segment): the two
    independent re-checks."""
    trajectory = solution.trajectory
    miss = problem.resimulation_error(solution)
    path = segment_configurations(problem.maps, trajectory.g, trajectory.xi, trajectory.h, 20)
    clearance = world.min_clearance(path.reshape(-1, 4, 4))
    print(
        f"  {solution.status}; {solution.iterations} iterations, {solution.solve_time_s:.1f} s; "
        f"cost {solution.cost:.3f}, "
        f"T = {trajectory.duration:.2f} s; re-simulated goal error {miss:.1e} "
        f"(≤ {helicopter_canyon.GOAL_TOLERANCE:g}), "
        f"clearance along the path {clearance:.4f} m (≥ d_s = {safety:g} m; "
        f"at the knots {world.min_clearance(trajectory.g):.4f} m)"
    )
    return miss, clearance


problem, clearance_constraints = canyon_problem(SAFETY, MAX_RATE, N)
stored = results.read_result(DATA / "canyon.json")
if SHORT:
    print("canyon: re-solving from the stored optimum (tutorials/data/canyon.json) ...")
    flight = problem.solve("snopt", initial_guess=from_record(stored, problem), solver_options=WARM)
else:
    print("canyon: solving from the guess through the guide point (about 40 s on 2 cores) ...")
    print_progress(problem.prog)
    flight = problem.solve(
        "snopt", initial_guess=through_points(problem, scene.guide), solver_options=helicopter_canyon.SNOPT_OPTIONS
    )
miss, clearance = check_flight(problem, flight, SAFETY)
print(
    f"canyon: cost {flight.cost:.3f} (stored {stored['cost']:.3f}), goal error {miss:.1e}, clearance {clearance:.4f} m"
)
assert flight.success and miss <= helicopter_canyon.GOAL_TOLERANCE and clearance >= SAFETY - 1e-6
assert abs(flight.cost - stored["cost"]) < 1e-3 * stored["cost"], (
    "the optimum moved: re-run make_data if that is intended"
)

# %% [markdown]
# The plot has the panels of Fig. 2.7–2.8: position, attitude, body velocities, the two inputs and the
# two blade angles over time.

# %%
png = plots_dir() / "04_canyon.png"
plot_trajectory(
    flight.trajectory, png, vehicle=problem.vehicle, title="the helicopter through the canyon (Fig. 2.7, 2.8)"
)
print(f"wrote {png}")

# %% [markdown]
# **In Meshcat**: the canyon, the flight (blue tube) and the animated helicopter. "knot" poses a second
# helicopter at knot k and prints its clearance there. Change d_s, the body-rate bound or N and click
# "Solve". With the same N the program is not rebuilt: the new d_s and rate bound go into its
# constraints' bounds (`set_safety_distance`, `set_velocity_bounds`), and it re-solves from the current
# flight (a warm start: seconds). A new N builds a new program and starts from the guide-point guess
# again (about ten seconds). Watch the path move away from or toward the terrain.

# %%
meshcat = start_meshcat()
draw_scene(meshcat, scene)


def show_flight(trajectory):
    draw_tube(meshcat, "/heli/path", trajectory.g, radius=0.15)
    replay_vehicle(
        meshcat,
        "/heli/vehicle",
        problem.vehicle,
        trajectory.g,
        trajectory.time,
        world.vehicle_geometry,
        scene.vehicle_color,
        scene=scene,
        controls=trajectory.controls,
    )


show_flight(flight.trajectory)
draw_vehicle(
    meshcat, "/heli/knot", world.vehicle_geometry, (0.6, 0.6, 0.6, 0.6), visual=vehicle_visual(problem.vehicle)
)
controls = Controls(meshcat, stop="Next: homotopy")
controls.slider("d_s [m]", 0.2, 1.2, 0.05, SAFETY)
controls.slider("max body rate [rad/s]", 0.4, 2.0, 0.1, MAX_RATE)
controls.slider("N", 16, 40, 2, N)
controls.slider("knot", 0, 40, 1, N // 2)
controls.button("Solve")
state = {"problem": problem, "constraints": clearance_constraints, "solution": flight, "safety": SAFETY}
flights = []


def update_canyon(values, events):
    if "Solve" in events:
        safety, rate, n = values["d_s [m]"], values["max body rate [rad/s]"], int(values["N"])
        if n == state["problem"].N:  # the same program, re-posed
            current, constraints = state["problem"], state["constraints"]
            constraints.set_safety_distance(safety)
            current.set_velocity_bounds(helicopter_canyon.rate_bounds(rate))
            guess, options = state["solution"].trajectory, WARM
        else:
            current, constraints = canyon_problem(safety, rate, n)
            guess, options = through_points(current, scene.guide), helicopter_canyon.SNOPT_OPTIONS
        print(f"  solving with d_s = {safety:g} m, |ω| ≤ {rate:g} rad/s, N = {n} ...", flush=True)
        result = current.solve("snopt", initial_guess=guess, solver_options=options)
        error, gap = check_flight(current, result, safety)
        ok = result.success and error <= helicopter_canyon.GOAL_TOLERANCE and gap >= safety - 1e-6
        flights.append(ok)
        if ok:
            state.update(problem=current, constraints=constraints, solution=result, safety=safety)
            show_flight(result.trajectory)
    trajectory = state["solution"].trajectory
    k = min(int(values["knot"]), trajectory.N)
    R, p = embed(trajectory.g[k], False)
    meshcat.SetTransform("/heli/knot/body", RigidTransform(RotationMatrix(R), p))
    if events & {"knot", "start"}:
        print(
            f"  knot {k} at t = {trajectory.time[k]:.2f} s: "
            f"clearance {world.min_clearance(trajectory.g[k : k + 1]):.3f} m"
        )


controls.loop(update_canyon, script=[{"knot": 5}, {"Solve": None}])
assert all(flights), "a canyon re-solve failed its re-checks"

# %% [markdown]
# ## Part 2: homotopy, obstacles growing from points (Fig. 5.1)
#
# The car drives from rest at the tunnel's entrance to rest at its exit with minimum effort, on its
# nonholonomic integrator (tutorial 5). Its straight initial guess runs through three obstacles. The
# deformation shrinks the disks and polygons to max(1 − λ, 1 %) of their size about their centroids:
# at λ = 1 they are points, so the straight drive is nearly feasible; at λ = 0 they are the real
# obstacles. Every stage re-points the clearance constraints at the deformed scene and starts SNOPT
# from the last stage's solution (`solve_by_continuation`).

# %%
from dgmc_drake.tutorials.make_data import TUNNEL_SETTINGS, chain_record, tunnel_chain  # noqa: E402

tunnel = load_scene(TUNNEL_SETTINGS["scene"])
names = car_tunnel.growing_names(tunnel)
if SHORT:
    record = results.read_json(DATA / "tunnel_homotopy.json", "stored tutorial data")
    accepted = [s for s in record["stages"] if s["success"]]
    tunnel_world = SceneWorld(tunnel)
    car, start, tunnel_problem, constraints, _ = car_tunnel.pose_problem(
        tunnel, tunnel_world, record["N"], record["duration"], record["safety_distance"]
    )
    previous = accepted[-2]
    print(
        f"homotopy: re-solving the last stage (λ = 0) from the stored stage at λ = {previous['lambda']:g} ...",
        flush=True,
    )
    last = tunnel_problem.solve("snopt", initial_guess=np.array(previous["controls"]))
    print(
        f"  {last.status}; {last.iterations} iterations (stored: {accepted[-1]['iterations']}), "
        f"{last.solve_time_s:.1f} s, "
        f"cost {last.cost:.6f} (stored {accepted[-1]['cost']:.6f})"
    )
    assert last.success and abs(last.cost - accepted[-1]["cost"]) < 1e-4 * accepted[-1]["cost"]
    accepted[-1] = {
        **accepted[-1],
        "controls": last.trajectory.controls,
        "cost": last.cost,
        "iterations": last.iterations,
    }
else:
    print("homotopy: running the chain (about 20 s on 2 cores) ...", flush=True)
    tunnel, tunnel_world, car, start, tunnel_problem, constraints, chain = tunnel_chain(
        progress=lambda s: print(
            f"  λ = {s.lam:.4g}: {'ok' if s.success else 'failed'}, {s.iterations} iterations, {s.solve_time_s:.1f} s",
            flush=True,
        )
    )
    record = chain_record(chain)
    accepted = [s for s in record["stages"] if s["success"]]

# %% [markdown]
# **The re-checks.** Every accepted stage's controls are re-simulated by the car's integrator. The
# path must keep d_s from the obstacles *as deformed at that stage's λ* (a second SceneWorld built from
# the shrunk scene). The last stage must also come to rest on the goal, clear of the real obstacles.

# %%
safety = record["safety_distance"]


def recheck(accepted, iterations):
    """The accepted stages with their re-simulated states, deformed scenes and clearances, re-checked."""
    replay = []
    for stage in accepted:
        states = car.simulate(start, np.asarray(stage["controls"]))
        g = states[:, :9].reshape(-1, 3, 3)
        deformed = shrunk(tunnel, stage["lambda"], names)
        gap = SceneWorld(deformed).min_clearance(g)
        replay.append({**stage, "states": states, "scene": deformed, "clearance": gap})
        print(
            f"  λ = {stage['lambda']:.4g}: {stage['iterations']} iterations, cost {stage['cost']:.5f}, "
            f"clearance to the deformed obstacles {gap:.4f} m"
        )
        assert gap >= safety - 1e-6
    end = replay[-1]["states"][-1]
    miss = max(float(np.abs(car.configuration(end) - tunnel.goal.configuration).max()), abs(end[14]))
    lams = [s["lambda"] for s in accepted]
    print(
        f"homotopy: {len(accepted)} stages λ = "
        + " → ".join(f"{lam:g}" for lam in lams)
        + f", {iterations} iterations "
        f"in all; the last stage ends {miss:.1e} from the goal at rest, "
        f"{replay[-1]['clearance']:.4f} m from the real obstacles"
    )
    assert lams[0] == 1.0 and lams[-1] == 0.0 and all(a > b for a, b in zip(lams, lams[1:]))
    assert miss <= RESIMULATION_TOLERANCE
    return replay


replay = recheck(accepted, sum(max(s["iterations"], 0) for s in record["stages"]))

# %% [markdown]
# **Replay λ.** The "stage" slider shows the obstacles as they were at that stage and the path solved
# against them; the car replays it. Watch the path bend as the obstacles grow. "Run the chain" runs
# the whole continuation live and draws each stage as it is accepted.

# %%
meshcat.Delete("/scene")
meshcat.Delete("/heli")
meshcat.SetProperty("/Grid", "visible", True)
plane = tunnel.plane_height


def show_stage(index):
    stage = replay[index]
    meshcat.Delete("/tunnel/scene")
    draw_scene(meshcat, stage["scene"], path="/tunnel/scene")
    g = stage["states"][:, :9].reshape(-1, 3, 3)
    draw_tube(meshcat, "/tunnel/path", g, planar=True, plane_height=plane, radius=0.04)
    replay_vehicle(
        meshcat,
        "/tunnel/car",
        car,
        g,
        car.h * np.arange(len(g)),
        tunnel_world.vehicle_geometry,
        tunnel.vehicle_color,
        planar=True,
        plane_height=plane,
        states=stage["states"],
    )
    print(
        f"  stage {index}: λ = {stage['lambda']:.4g}, obstacles at {100 * max(1 - stage['lambda'], 0.01):.0f} % size, "
        f"cost {stage['cost']:.5f}, clearance {stage['clearance']:.4f} m"
    )


controls = Controls(meshcat)
controls.slider("stage", 0, len(replay) - 1, 1, len(replay) - 1)
controls.button("Run the chain")
shown = []


def update_tunnel(values, events):
    if "Run the chain" in events:

        def drawn(stage):
            print(
                f"  λ = {stage.lam:.4g}: {'ok' if stage.success else 'failed'}, {stage.iterations} iterations",
                flush=True,
            )
            if stage.success:
                g = car.simulate(start, stage.solution.trajectory.controls)[:, :9].reshape(-1, 3, 3)
                meshcat.Delete("/tunnel/scene")
                draw_scene(meshcat, shrunk(tunnel, stage.lam, names), path="/tunnel/scene")
                draw_tube(meshcat, "/tunnel/path", g, planar=True, plane_height=plane, radius=0.04)

        chain = tunnel_chain(progress=drawn)[-1]
        stages = chain_record(chain)["stages"]
        replay[:] = recheck([s for s in stages if s["success"]], sum(max(s["iterations"], 0) for s in stages))
    index = min(int(values["stage"]), len(replay) - 1)
    show_stage(index)
    shown.append(index)


controls.loop(update_tunnel, script=[{"stage": 0}, {"stage": len(replay) - 1}])
print(
    f"helicopter canyon: flight re-checked ({miss:.1e} goal error, {clearance:.4f} m clearance); "
    "homotopy replayed over "
    f"{len(replay)} stages, stages shown {shown}"
)

# %% [markdown]
# ## Part 3: the canyon's own homotopy (Sec. 5.3.1.1)
#
# At λ = 1 the constraint is only |q − q₁| ≥ d_s: the straight flight through the mountain is nearly
# feasible. As λ falls the terrain's own distance takes over, and each stage's path is pushed out of the
# mountain, here into the southern passage. Below, each stored stage's path is re-checked against the
# *real* terrain: deep inside the mountain at λ = 1, out of it by λ = 0, where it keeps d_s. The
# result file holds every accepted stage's trajectory (`homotopy[i]`).

# %%
chain_record = results.read_result(DATA / "canyon_homotopy.json")
canyon_stages = [s for s in chain_record["homotopy"] if s["success"]]
for stage in canyon_stages:
    g = np.array(stage["configurations"], dtype=float)
    stage["g"], stage["clearance"] = g, world.min_clearance(g)
    print(
        f"  λ = {stage['lambda']:.4g}: cost {stage['cost']:.2f}, "
        f"clearance to the real terrain {stage['clearance']:+.2f} m, "
        f"y at mid-flight {g[len(g) // 2][1, 3]:+.2f} m"
    )
assert canyon_stages[0]["lambda"] == 1.0 and canyon_stages[-1]["lambda"] == 0.0
assert canyon_stages[0]["clearance"] < 0 <= SAFETY - 1e-6 <= canyon_stages[-1]["clearance"]

# %% [markdown]
# **Replay λ.** The "canyon stage" slider draws the path of that stage (red at λ = 1 turning blue at
# λ = 0) and flies the helicopter along it; the earlier stages stay as thin lines.

# %%
meshcat.Delete("/tunnel")
meshcat.SetProperty("/Grid", "visible", False)
draw_scene(meshcat, scene, path="/canyon/scene")


def show_canyon_stage(index):
    for j, stage in enumerate(canyon_stages[: index + 1]):
        lam = stage["lambda"]
        draw_tube(
            meshcat,
            f"/canyon/stages/{j}",
            stage["g"],
            radius=0.15 if j == index else 0.05,
            color=(0.2 + 0.7 * lam, 0.3, 0.9 - 0.7 * lam, 1.0),
        )
    for j in range(index + 1, len(canyon_stages)):
        meshcat.Delete(f"/canyon/stages/{j}")
    stage = canyon_stages[index]
    trajectory = DiscreteTrajectory(stage["g"], np.array(stage["velocities"]), np.array(stage["controls"]), stage["h"])
    replay_vehicle(
        meshcat,
        "/canyon/heli",
        problem.vehicle,
        trajectory.g,
        trajectory.time,
        world.vehicle_geometry,
        scene.vehicle_color,
        scene=scene,
        controls=trajectory.controls,
    )
    print(f"  canyon stage {index}: λ = {stage['lambda']:.4g}, clearance {stage['clearance']:+.3f} m")


controls = Controls(meshcat, stop="Done")
controls.slider("canyon stage", 0, len(canyon_stages) - 1, 1, 0)
canyon_shown = []


def update_canyon_stage(values, events):
    index = min(int(values["canyon stage"]), len(canyon_stages) - 1)
    show_canyon_stage(index)
    canyon_shown.append(index)


controls.loop(update_canyon_stage, script=[{"canyon stage": len(canyon_stages) - 1}])
print(f"canyon homotopy: {len(canyon_stages)} stages replayed, shown {canyon_shown}")

# %% [markdown]
# ## Part 4: flying the plan closed loop in gusts
#
# The optimum of Part 1 is an open-loop plan, and the flight along it is unstable: flown open loop in a
# gust, the helicopter hits the terrain within seconds. `dgmc_drake.control` closes the loop, with
# Drake systems wired into one Diagram: the plant (`Helicopter` at the plan's h, its ``disturbance`` input
# fed by an `OrnsteinUhlenbeckForce` gust of σ m/s² per axis correlated over 1 s), and a controller on its
# ``state`` output:
#
# - **open loop** (red): the plan's controls, held per step;
# - **TVLQR** (blue): `Tvlqr` along the plan, on the integrator's exact tangent linearisation, its output
#   clipped to the actuators' range (the minimum-effort plan rides the blade-angle bounds a fifth of the
#   time, so clipping takes away the feedback it needs);
# - **MPC** (green): `DmocMpc`, an 8-step DMOC re-solved every step from the measured state with the same
#   bounds and the terrain's clearance between the knots, tracking the plan with the TVLQR's weights, and
#   offset-free: it estimates the last step's gust and plans with it.
#
# Set the gust and the seed and click "Fly closed loop" (the MPC's 30 solves take about 15 s). Each path is
# re-checked against the terrain at 20 points per step. `dgmc bench closed-loop` flies 50 seeds.

# %%
from pydrake.systems.primitives import TrajectorySource  # noqa: E402

from dgmc_drake.control import OrnsteinUhlenbeckForce  # noqa: E402
from dgmc_drake.programs import closed_loop  # noqa: E402

nominal, helicopter = flight.trajectory, flight.vehicle()
hover_start = np.concatenate([nominal.g[0].ravel(), np.zeros(6)])
mpc_problem = closed_loop.canyon_mpc_problem(
    helicopter, nominal, world, horizon=8
)  # the benchmark's, as `dgmc bench closed-loop`
FLIGHT_COLORS = {name: closed_loop.REPLAY_COLORS[name] for name in ("open loop", "TVLQR", "MPC")}


def fly_closed_loop(sigma, seed):
    """{controller: (configurations, goal miss or None when lost, path clearance)} for one gust."""
    flown = {}
    for name in FLIGHT_COLORS:
        if name == "open loop":
            controller = TrajectorySource(nominal.controls_piecewise(helicopter))
        elif name == "TVLQR":
            controller = closed_loop.canyon_tracker(helicopter, hover_start, nominal.controls)
        else:
            controller = closed_loop.mpc(
                mpc_problem, closed_loop.canyon_tracker(helicopter, hover_start, nominal.controls)
            )
        gust = OrnsteinUhlenbeckForce(3, sigma, closed_loop.GUST_CORRELATION_TIME, nominal.h, seed=seed)
        states, _ = closed_loop.fly(helicopter, controller, hover_start, nominal.N, gust)
        G, figures = closed_loop.flight_figures(world, states, nominal)
        miss, clearance = figures["miss_m"], figures["min_clearance_path_m"]
        flown[name] = (G, miss, clearance)
        print(
            f"  {name}: "
            + ("lost (tumbling)" if miss is None else f"goal miss {miss:.3f} m")
            + f", clearance along the path {clearance:+.3f} m"
            + (" (a collision)" if clearance < 0 else "")
        )
    return flown


meshcat.Delete("/canyon")
draw_scene(meshcat, scene, path="/gusts/scene")
controls = Controls(meshcat, stop="Done")
controls.slider("gust σ [m/s²]", 0.0, 1.5, 0.1, 0.3)
controls.slider("seed", 0, 49, 1, 0)
controls.button("Fly closed loop")
closed_flights = []


def update_gusts(values, events):
    if "Fly closed loop" not in events:
        return
    sigma, seed = round(float(values["gust σ [m/s²]"]), 6), int(values["seed"])
    print(f"  flying the plan in a gust of σ = {sigma:g} m/s², seed {seed} ...", flush=True)
    flown = fly_closed_loop(sigma, seed)
    animation = None
    for name, (G, _, _) in flown.items():
        key = name.replace(" ", "_")
        draw_tube(meshcat, f"/gusts/{key}/path", G, radius=0.1, color=FLIGHT_COLORS[name])
        animation = replay_vehicle(
            meshcat,
            f"/gusts/{key}/vehicle",
            helicopter,
            G,
            nominal.h * np.arange(len(G)),
            world.vehicle_geometry,
            FLIGHT_COLORS[name],
            controls=nominal.controls,
            animation=animation,
        )
    closed_flights.append((sigma, flown))


controls.loop(update_gusts, script=[{"Fly closed loop": None}])
for sigma, flown in closed_flights:  # the checks of the benchmark's gust (stronger ones are yours to explore)
    if sigma == 0.3:
        assert flown["open loop"][2] < 0 or flown["open loop"][1] is None, "open loop survived the gust"
        _, miss, clearance = flown["MPC"]
        assert miss is not None and miss < 0.2 and clearance >= 0.8 * SAFETY, (miss, clearance)
print(f"closed loop: {len(closed_flights)} gusty flights flown")
