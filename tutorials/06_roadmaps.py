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
# # 6. Motion primitives and roadmaps: into the bug trap
#
# DMOC finds a *locally* optimal trajectory near its initial guess. Among obstacles there are many
# local optima, one per way round each obstacle, and a bad guess finds a bad one or none. Chapter 4
# plans globally instead. It precomputes simple optimal motions, *motion primitives*, and sequences
# them in a roadmap:
#
# - **trims** (Sec. 4.4): relative equilibria, motions at constant body velocity (for the point mass:
#   rest and 8 headings at 1 m/s), with coasting times τ_min·2^i;
# - **maneuvers**: DMOC-optimal transitions between trims, solved once, stored in a library
#   (`dgmc_drake.planning`; the package ships one per default vehicle);
# - a primitive can be placed anywhere by a symmetry a ∈ G' (here translations). Every path of the
#   roadmap is then a trajectory of the vehicle's discrete dynamics, by construction.
#
# The planner (Fig. 4.2–4.3) grows a tree of primitives: RRT exploration until a first path reaches the
# goal region at rest, then the incremental roadmap, which keeps only nodes whose cost-to-come plus an
# underestimate of the cost-to-go beats the best path. So the best cost falls as the tree grows: the
# planner is *anytime*.
#
# The bug trap (Fig. 4.1): the start is in the lower-left corner, the goal inside a trap whose only
# opening faces away from the start. Cost: Σ h(|u|² + 1), effort plus one per second.
#
# `DGMC_TUTORIAL_SHORT=1` grows a small tree in a few clicks and exits.

# %%
import numpy as np
from matplotlib.figure import Figure

from dgmc_drake.geometry import SceneWorld, load_scene
from dgmc_drake.planning import PointMassModel
from dgmc_drake.planning.libraries import standard_library
from dgmc_drake.planning.roadmap import GoalRegion, Planner
from dgmc_drake.programs import bugtrap
from dgmc_drake.viz.interactive import Controls, plots_dir, short_run
from dgmc_drake.viz.meshcat_draw import start_meshcat
from dgmc_drake.viz.plots import save_png
from dgmc_drake.viz.scene_draw import draw_roadmap, draw_scene, draw_tube, replay_vehicle

SHORT = short_run()
MARGIN = 0.05

# %%
scene = load_scene("bugtrap")
world = SceneWorld(scene)
model = PointMassModel()
library = standard_library(model)
print(f"library: {library}")
start = scene.start.configuration
start_pose = model.element(start[:2, 2], float(np.arctan2(start[1, 0], start[0, 0])))
goal = GoalRegion(scene.goal.configuration[:2, 2], bugtrap.GOAL_RADIUS, ("rest",))


def planner_for(seed):
    return Planner(library, world, start_pose, goal, mode="hybrid", seed=seed, margin=MARGIN)


# %% [markdown]
# ## Grow the tree
#
# Each call of `planner.run(max_iterations=...)` adds samples; with an iteration limit the run depends
# on the seed alone. `planner.best` is the best path so far. Watch the cost fall.

# %%
planner = planner_for(0)
growth = []  # (iterations, nodes, best cost)
for _ in range(2 if SHORT else 8):
    planner.run(max_iterations=150)
    best = None if planner.best is None else planner.best.cost
    growth.append((planner.iterations, len(planner.nodes), best))
    print(
        f"  {planner.iterations:4d} iterations, {len(planner.nodes):4d} nodes: best cost "
        + ("none yet" if best is None else f"{best:.4f}")
    )
costs = [c for _, _, c in growth if c is not None]
assert costs and all(a >= b for a, b in zip(costs, costs[1:])), "the best cost must be found and never rise"

# %% [markdown]
# **The re-checks** (`bugtrap.record`, the `bugtrap` program's): every segment of the best path is
# re-simulated by the point mass's integrator from its own first state (the miss must be < 1e-6, the
# jump between segments < 1e-4); SceneGraph re-queries the clearance at every state (≥ the margin);
# and the path ends at rest inside the goal disk.


# %%
def recheck(planner):
    result = bugtrap.record(scene, world, planner, {}, MARGIN)
    print(
        f"  best path: {result['status']}; cost {result['cost']:.4f}, {result['duration_s']:.1f} s of motion in "
        f"{len(result['primitives'])} primitives, re-simulation {result['resimulation_error']:.1e}, "
        f"clearance {result['min_clearance']:.3f} m"
    )
    return result


result = recheck(planner)
print(f"roadmap: best cost {costs[0]:.4f} at the first path, {costs[-1]:.4f} after {planner.iterations} iterations")
assert result["success"]

# %% [markdown]
# **In Meshcat**: the trap, the tree (orange: every primitive placed so far), the best path (blue)
# and the point mass (yellow) flying it. "Grow" adds iterations to the tree; "Reset" starts a new tree
# with the seed of the slider. Early trees wander round the outside of the trap; later ones find
# shorter, cheaper ways in.

# %%
meshcat = start_meshcat()
draw_scene(meshcat, scene)
size = float(np.max(scene.upper - scene.lower))


def show(planner):
    meshcat.Delete("/roadmap")
    draw_roadmap(meshcat, "/roadmap/tree", planner, True, scene.plane_height)
    if planner.best is not None:
        best = planner.best
        draw_tube(meshcat, "/roadmap/path", best.configurations, True, scene.plane_height, radius=0.004 * size)
        replay_vehicle(
            meshcat,
            "/roadmap/vehicle",
            planner.library.model.vehicle,
            best.configurations,
            best.times,
            world.vehicle_geometry,
            scene.vehicle_color,
            True,
            scene.plane_height,
            states=best.states,
        )


controls = Controls(meshcat)
controls.slider("seed", 0, 20, 1, 0)
controls.slider("iterations per click", 10, 1000, 10, 150)
controls.button("Grow")
controls.button("Reset")
state = {"planner": planner}
checked = []


def update(values, events):
    if events & {"seed", "Reset"}:
        state["planner"] = planner_for(int(values["seed"]))
        print(f"  new tree, seed {int(values['seed'])}")
    current = state["planner"]
    if events & {"Grow", "seed", "Reset"}:
        before = None if current.best is None else current.best.cost
        current.run(max_iterations=int(values["iterations per click"]))
        after = None if current.best is None else current.best.cost
        print(
            f"  {current.iterations} iterations, {len(current.nodes)} nodes: best cost "
            + ("none yet" if after is None else f"{after:.4f}")
            + ("" if before is None else f" (was {before:.4f})")
        )
        assert before is None or after <= before
        if current is planner:
            growth.append((current.iterations, len(current.nodes), after))
        if current.best is not None:
            checked.append(recheck(current)["success"])
    show(current)


controls.loop(update, script=[{"Grow": None}, {"seed": 1}])
assert all(checked), "a best path failed its re-check"

# %% [markdown]
# The cost against the iterations of the first tree, as a plot.

# %%
figure = Figure(figsize=(6, 3.5), layout="constrained")
axis = figure.subplots()
found = [(i, c) for i, _, c in growth if c is not None]
axis.step([i for i, _ in found], [c for _, c in found], where="post", marker="o")
axis.set_xlabel("iterations")
axis.set_ylabel("best cost Σ h(|u|² + 1)")
axis.set_title("the bug trap: the roadmap's best cost (seed 0)")
axis.grid(True, alpha=0.3)
png = plots_dir() / "06_roadmap_cost.png"
save_png(figure, png)
print(f"wrote {png}")
print(
    f"roadmaps: first path at cost {costs[0]:.4f}; best {min(c for _, c in found):.4f}; "
    f"best paths re-checked after growing: {len(checked)}"
)
