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
# # 7. Tasks: coverage and target search
#
# Tutorial 6 reached a goal. The same tree of motion primitives serves tasks whose cost depends on the
# *whole* trajectory, not just where it ends (Sec. 4.5):
#
# - **coverage** (Sec. 4.5.2, Fig. 4.8): a vehicle with a circular sensor of radius R sees everything
#   within R that the obstacles do not hide; cover the most area within a time horizon. A tree node
#   stores the region covered by the whole path to it, so nodes are never merged;
# - **target search** (Sec. 4.5.3, Fig. 4.9–4.10): a target moves north with uncertain dynamics, known
#   only as Monte-Carlo particle trajectories; several vehicles search for it. A joint node holds all
#   the vehicles' paths and a Kalman filter per particle; the best node has the highest probability of
#   detection (the fraction of particles some vehicle has seen).
#
# The scene: 40 m × 40 m with six blocks; the point mass (rest and 8 headings at 1 m/s) starts in the
# lower-left corner.
#
# `DGMC_TUTORIAL_SHORT=1` grows small trees in a few clicks and exits.

# %%
import numpy as np
from matplotlib.figure import Figure
from shapely import LineString, Point, intersects
from shapely.ops import unary_union

from dgmc_drake.geometry import SceneWorld, load_scene
from dgmc_drake.planning import PointMassModel
from dgmc_drake.planning.coverage import CoveragePlanner, footprints, visible_region
from dgmc_drake.planning.libraries import standard_library
from dgmc_drake.planning.search import TargetSearchPlanner, northward_particles
from dgmc_drake.viz.interactive import Controls, plots_dir, short_run
from dgmc_drake.viz.meshcat_draw import start_meshcat
from dgmc_drake.viz.plots import detection_over_time, save_png
from dgmc_drake.viz.scene_draw import draw_region, draw_roadmap, draw_scene, draw_tube

SHORT = short_run()
MARGIN = 0.05

# %%
scene = load_scene("coverage")
world = SceneWorld(scene)
model = PointMassModel()
library = standard_library(model)
blocks = footprints(scene)
start = model.element(scene.start.configuration[:2, 2])

# %% [markdown]
# ## What the sensor sees
#
# `visible_region(p, R, obstacles)` is exact for polygons: rays cast at every obstacle corner (and just
# beside it) and where edges cross the sensor circle end on the obstacle edges, so the boundary between
# two rays is straight; only the circle is replaced by its chords. The check: a raster of points in the
# disk, each seen when the segment from p does not touch a block (shapely, a second method).

# %%
here, R = np.array([5.0, 10.0]), 3.0
region = visible_region(here, R, blocks)
spacing = 0.04
grid = np.mgrid[-R:R:spacing, -R:R:spacing].reshape(2, -1).T + spacing / 2
grid = grid[np.linalg.norm(grid, axis=1) <= R] + here
sight = np.array([LineString([here, q]) for q in grid])
seen = ~intersects(sight, unary_union(blocks))
raster = seen.sum() * spacing**2
print(
    f"visibility from {here.tolist()}: {region.area:.2f} m² of the disk's {np.pi * R**2:.2f} m² "
    f"(raster {raster:.2f} m²)"
)
assert abs(region.area - raster) < 0.01 * raster, "the visible region disagrees with the raster"
assert region.area < 0.8 * np.pi * R**2, "the block 1 m away must hide part of the disk"
assert not any(region.contains(Point(*q)) for q in grid[~seen][::25]), "a hidden point inside the region"

# %% [markdown]
# ## Grow the coverage tree
#
# `CoveragePlanner` adds the sensor's view every few knots of each new primitive; the best node is the
# one with the largest area reached within the horizon, and a node is pruned when even an optimistic
# bound (its area plus 2 R v_max per second left) cannot beat it. The best area can only grow.
# `area_along()` gives the covered area along the best path over mission time.


# %%
def coverage_planner(radius, horizon, seed=0):
    return CoveragePlanner(library, world, start, sensor_radius=radius, horizon=horizon, seed=seed, margin=MARGIN)


cover = coverage_planner(3.0, 40.0)
areas = []
for _ in range(2 if SHORT else 8):
    cover.run(max_iterations=40)
    areas.append(cover.best_area)
    print(
        f"  {cover.iterations:4d} iterations, {len(cover.nodes):4d} nodes: covered {cover.best_area:.1f} m² "
        f"of {cover.free_area:.0f} m² free"
    )
assert all(a <= b for a, b in zip(areas, areas[1:])), "the best covered area must never shrink"
mission, covered_areas = cover.area_along()  # re-unioned primitive by primitive
print(
    f"coverage: {covered_areas[-1]:.1f} m² in {mission[-1]:.1f} s (horizon 40 s); along the path it grows "
    f"{' → '.join(f'{a:.0f}' for a in covered_areas[np.linspace(0, len(covered_areas) - 1, 5).astype(int)])} m²"
)
assert np.all(np.diff(covered_areas) >= -1e-9) and abs(covered_areas[-1] - cover.best_area) < 1e-6 * cover.best_area
assert mission[-1] <= 40.0 + 1e-9 and world.min_clearance(cover.plan().configurations) >= MARGIN - 1e-9

# %% [markdown]
# **In Meshcat**: the blocks, the tree (orange), the best path (blue) and the region its sensor covered
# (translucent). "Grow" adds iterations; the sliders pose a new problem (a new tree). A bigger sensor
# covers more per metre; a longer horizon lets the path go further.

# %%
meshcat = start_meshcat()
draw_scene(meshcat, scene)


def show_coverage(planner):
    meshcat.Delete("/coverage")
    draw_roadmap(meshcat, "/coverage/tree", planner, True, scene.plane_height)
    draw_region(meshcat, "/coverage/covered", planner.best_covered)
    plan = planner.plan()
    if plan.segments:
        draw_tube(meshcat, "/coverage/path", plan.configurations, True, scene.plane_height, radius=0.12)


controls = Controls(meshcat)
controls.slider("sensor radius [m]", 1.0, 6.0, 0.5, 3.0)
controls.slider("horizon [s]", 10.0, 100.0, 5.0, 40.0)
controls.slider("iterations per click", 10, 500, 10, 40)
controls.button("Grow")
state = {"planner": cover}
grown = []


def update_coverage(values, events):
    if events & {"sensor radius [m]", "horizon [s]"}:
        state["planner"] = coverage_planner(values["sensor radius [m]"], values["horizon [s]"])
        print(f"  new tree: R = {values['sensor radius [m]']:g} m, horizon {values['horizon [s]']:g} s")
    current = state["planner"]
    if events - {"start"}:
        before = current.best_area
        current.run(max_iterations=int(values["iterations per click"]))
        print(
            f"  {current.iterations} iterations, {len(current.nodes)} nodes: "
            f"covered {current.best_area:.1f} m² (was {before:.1f})"
        )
        assert current.best_area >= before
        grown.append((current.sensor_radius, current.horizon, current.best_area))
    show_coverage(current)


controls.loop(update_coverage, script=[{"Grow": None}, {"sensor radius [m]": 4.5}, {"horizon [s]": 25.0}])

# %% [markdown]
# ## Search for a target
#
# The target starts at (17, 1) and heads north at 0.5 ± 0.1 m/s, wandering sideways and sliding round
# the blocks: `northward_particles` draws its possible trajectories (green in Meshcat). Two vehicles
# with a 4 m field of view start at rest side by side. Each extension of the joint tree moves the
# vehicle that lags, often towards where a particle will be; the filters advance at 0.5 s.
#
# **The re-check**: from the vehicles' paths alone, a particle counts as detected when it is within R
# of a vehicle at a measurement time 0, 0.5, … (`detection_over_time`); that must be exactly the set
# the planner's filters saw, and it gives the probability of detection over mission time.


# %%
def search_planner(vehicles, radius, particle_count, seed=0):
    particles = northward_particles(
        blocks, (17.0, 1.0), count=particle_count, duration=80.0, bounds=(scene.lower, scene.upper), seed=0
    )
    first = scene.start.configuration[:2, 2]
    starts = [model.element(first + np.array([2.0 * k, 0.0])) for k in range(vehicles)]
    return TargetSearchPlanner(
        library, world, starts, particles, sensor_radius=radius, horizon=80.0, seed=seed, margin=MARGIN
    )


def recheck_search(planner):
    best = planner.nodes[planner.best]
    tracks = []
    for plan in planner.plans():
        if plan.segments:
            tracks.append((plan.times, plan.configurations[:, :2, 2]))
        else:  # a vehicle that never moved stays at its start
            tracks.append((np.array([0.0]), np.array([model.position(planner.nodes[0].poses[len(tracks)])])))
    grid, probability, detected = detection_over_time(
        tracks, planner.particles.times, planner.particles.positions, planner.sensor_radius, best.time, planner.dt
    )
    assert np.array_equal(detected, best.detected), "the filters' detections differ from the paths' re-check"
    for plan in planner.plans():
        if plan.segments:
            worst, jump = plan.resimulation_error()
            assert worst < 1e-6 and jump < 1e-4 and world.min_clearance(plan.configurations) >= MARGIN - 1e-9
    return grid, probability


search = search_planner(2, 4.0, 30)
for _ in range(2 if SHORT else 6):
    best = search.run(max_iterations=50)
    print(
        f"  {search.iterations:4d} iterations, {len(search.nodes):4d} joint nodes: detection probability "
        f"{best.probability:.3f} by t = {best.time:.1f} s"
    )
mission_times, detection = recheck_search(search)
print(
    f"search: probability of detection {detection[-1]:.3f} by t = {mission_times[-1]:.1f} s, re-checked from the paths"
)
assert detection[-1] > 0 and np.all(np.diff(detection) >= 0)

# %% [markdown]
# **In Meshcat**: the particles (green), each vehicle's path (blue, red, purple). Change the number of
# vehicles, the field of view or the particles and the tree starts again; "Grow" extends it.

# %%
colours = [(0.1, 0.3, 0.9, 1.0), (0.9, 0.2, 0.1, 1.0), (0.6, 0.1, 0.7, 1.0)]


def show_search(planner):
    from pydrake.geometry import Rgba

    meshcat.Delete("/coverage")
    meshcat.Delete("/search")
    for j, p in enumerate(planner.particles.positions):
        line = np.column_stack([p, np.full(len(p), scene.plane_height)])
        meshcat.SetLine(f"/search/particles/{j}", np.asfortranarray(line.T), 1.0, Rgba(0.2, 0.75, 0.2, 0.7))
    for k, plan in enumerate(planner.plans()):
        if plan.segments:
            draw_tube(
                meshcat,
                f"/search/vehicle_{k}",
                plan.configurations,
                True,
                scene.plane_height,
                radius=0.15,
                color=colours[k % len(colours)],
            )


controls = Controls(meshcat)
controls.slider("vehicles", 1, 3, 1, 2)
controls.slider("field of view [m]", 1.0, 8.0, 0.5, 4.0)
controls.slider("particles", 5, 100, 5, 30)
controls.slider("iterations per click", 10, 500, 10, 50)
controls.button("Grow")
state = {"planner": search}
rechecked = []


def update_search(values, events):
    if events & {"vehicles", "field of view [m]", "particles"}:
        state["planner"] = search_planner(
            int(values["vehicles"]), values["field of view [m]"], int(values["particles"])
        )
        count = int(values["vehicles"])
        print(
            f"  new tree: {count} vehicle{'s' if count > 1 else ''}, R = {values['field of view [m]']:g} m, "
            f"{int(values['particles'])} particles"
        )
    current = state["planner"]
    if events - {"start"}:
        best = current.run(max_iterations=int(values["iterations per click"]))
        print(
            f"  {current.iterations} iterations, {len(current.nodes)} joint nodes: detection probability "
            f"{best.probability:.3f} by t = {best.time:.1f} s"
        )
        rechecked.append(recheck_search(current)[1][-1])
    show_search(current)


controls.loop(update_search, script=[{"Grow": None}, {"vehicles": 1}])

# %% [markdown]
# The two task figures over mission time: the area covered along the best coverage path, and the
# probability that the two vehicles have seen the target.

# %%
figure = Figure(figsize=(9, 3.5), layout="constrained")
left, right = figure.subplots(1, 2)
left.step(mission, covered_areas, where="post")
left.set_xlabel("mission time [s]")
left.set_ylabel("covered area [m²]")
left.set_title("coverage (R = 3 m, horizon 40 s)")
right.step(mission_times, detection, where="post")
right.set_xlabel("mission time [s]")
right.set_ylabel("probability of detection")
right.set_title("target search (2 vehicles, R = 4 m)")
for axis in (left, right):
    axis.grid(True, alpha=0.3)
png = plots_dir() / "07_coverage_search.png"
save_png(figure, png)
print(f"wrote {png}")
print(f"coverage and search: trees regrown {len(grown)} times for coverage, {len(rechecked)} searches re-checked")
