"""Scenes, vehicles and animated replays in Drake's Meshcat.

    meshcat = start_meshcat()
    draw_scene(meshcat, scene)                          # obstacles (terrain, buildings, disks...)
    visual = vehicle_visual(vehicle)                    # dgmc_drake.viz.vehicle_geometry
    draw_vehicle(meshcat, "/vehicle", scene.vehicle_geometry, scene.vehicle_color, visual=visual)
    animate(meshcat, "/vehicle", configurations, times, planar=scene.planar, plane_height=...,
            visual=visual, shape=knot_shapes(vehicle, states, controls))
    replay_vehicle(meshcat, "/vehicle", vehicle, configurations, times, ...)   # the two lines above in one

Obstacles are drawn from the same trimesh meshes the independent clearance check uses (a heightmap
as its closed solid); moving obstacles are animated along their waypoints with the vehicle. A vehicle
is drawn from its visual model (`dgmc_drake.viz.vehicle_geometry`: body, wheels, rotors, legs, the
moving parts posed per frame from its shape variables) or, without one, from its collision shapes.
"""

import numpy as np
from pydrake.geometry import MeshcatAnimation, Rgba
from pydrake.math import RigidTransform, RotationMatrix

from dgmc_drake.geometry.meshes import shape_mesh
from dgmc_drake.geometry.world import embed


def _rgba(color):
    return Rgba(*color)


def _mesh(meshcat, path, mesh, color):
    vertices = np.asfortranarray(np.asarray(mesh.vertices, dtype=float).T)
    faces = np.asfortranarray(np.asarray(mesh.faces, dtype=np.int32).T)
    meshcat.SetTriangleMesh(path, vertices, faces, _rgba(color))


def draw_scene(meshcat, scene, path="/scene"):
    """Every obstacle of a `Scene` (colliding or not) at its pose at t = 0, under ``path``/name; the
    camera looks at the scene's bounds when it has them."""
    for obstacle in scene.obstacles:
        _mesh(meshcat, f"{path}/{obstacle.name}/shape", shape_mesh(obstacle.shape), obstacle.color)
    if any(o.shape.type == "heightmap" for o in scene.obstacles):
        meshcat.SetProperty("/Grid", "visible", False)  # the terrain is the ground
    meshcat.SetProperty("/Lights/AmbientLight/<object>", "intensity", 0.9)
    if scene.lower is not None:
        lower, upper = scene.lower, scene.upper
        if scene.planar:
            centre = np.array([*(lower + upper) / 2, scene.plane_height])
            extent = float(np.max(upper - lower))
            meshcat.SetCameraPose(centre + np.array([0.0, -0.2, 1.1]) * extent, centre)
        else:
            centre = (lower + upper) / 2
            centre[2] = lower[2]
            extent = float(np.max(upper - lower))
            meshcat.SetCameraPose(centre + np.array([-0.25, -0.55, 1.0]) * extent, centre)


def draw_vehicle(meshcat, path, shapes, color, visual=None, shape=None):
    """The vehicle under ``path``/body: with a ``visual`` (a `VehicleVisual`) its parts at
    ``path``/body/<part name>, posed by ``shape`` (its `shape_names` entries; None: the neutral pose),
    the parts without a colour of their own in ``color``; without one, its collision geometry
    (``shapes``, `Shape`s in its body frame) in ``color``."""
    if visual is None:
        for i, s in enumerate(shapes):
            _mesh(meshcat, f"{path}/body/{i}", shape_mesh(s), color)
        return
    from dgmc_drake.viz.vehicle_geometry import part_poses

    poses = part_poses(visual, None, shape)
    for part in visual.parts:
        _mesh(meshcat, f"{path}/body/{part.name}", part.mesh, color if part.color is None else part.color)
        meshcat.SetTransform(f"{path}/body/{part.name}", poses[part.name])


def draw_path(meshcat, path, configurations, planar=False, plane_height=0.0, color=(0.1, 0.3, 0.9, 1.0), width=3.0):
    """The positions of a trajectory as a polyline at ``path``."""
    positions = np.array([embed(g, planar, plane_height)[1] for g in configurations])
    meshcat.SetLine(path, np.asfortranarray(positions.T), width, _rgba(color))


def animate(
    meshcat,
    path,
    configurations,
    times,
    planar=False,
    plane_height=0.0,
    scene=None,
    fps=30,
    visual=None,
    shape=None,
    animation=None,
):
    """An animation of the vehicle (drawn at ``path``/body) through the configurations at the given
    times (linearly interpolated between knots for the frames), and of the scene's moving obstacles
    (drawn by `draw_scene` under /scene); also poses the vehicle at its start. With a ``visual`` and
    ``shape`` (its `shape_names` entries at each knot, (K+1, m), interpolated linearly) its moving parts
    are posed per frame too. ``configurations`` are SE(2)/SE(3) elements (`embed`) or `RigidTransform`s.
    ``animation`` (a `MeshcatAnimation`) adds the frames to one already made (several vehicles in one
    replay). Returns the `MeshcatAnimation` (it plays in the live page and in a `StaticHtml` replay)."""
    times = np.asarray(times, dtype=float)
    poses = [
        (X.rotation().matrix(), X.translation()) if isinstance(X, RigidTransform) else embed(X, planar, plane_height)
        for X in configurations
    ]
    moving = ()
    if visual is not None and shape is not None:
        from dgmc_drake.viz.vehicle_geometry import part_poses

        shape = np.asarray(shape, dtype=float).reshape(len(shape), -1)
        if len(shape) != len(poses):
            raise ValueError(f"shape has {len(shape)} knots, the configurations {len(poses)}")
        moving = visual.moving
        start = part_poses(visual, None, shape[0])
        for name in moving:
            meshcat.SetTransform(f"{path}/body/{name}", start[name])
    meshcat.SetTransform(f"{path}/body", RigidTransform(RotationMatrix(poses[0][0]), poses[0][1]))
    animation = MeshcatAnimation(fps) if animation is None else animation
    frames = max(1, int(np.ceil((times[-1] - times[0]) * fps)))
    for frame in range(frames + 1):
        t = times[0] + frame / fps
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
        s = float(np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0))
        R0, p0 = poses[k]
        R1, p1 = poses[k + 1]
        R = RotationMatrix(R0).ToQuaternion().slerp(s, RotationMatrix(R1).ToQuaternion())
        animation.SetTransform(frame, f"{path}/body", RigidTransform(R, (1 - s) * p0 + s * p1))
        if moving:
            parts = part_poses(visual, None, (1 - s) * shape[k] + s * shape[k + 1])
            for name in moving:
                animation.SetTransform(frame, f"{path}/body/{name}", parts[name])
        if scene is not None:
            for obstacle in scene.obstacles:
                if obstacle.moving:
                    animation.SetTransform(frame, f"/scene/{obstacle.name}", RigidTransform(obstacle.offset(t)))
    meshcat.SetAnimation(animation)
    return animation


def replay_vehicle(
    meshcat,
    path,
    vehicle,
    configurations,
    times,
    shapes=(),
    color=(0.9, 0.75, 0.1, 1.0),
    planar=False,
    plane_height=0.0,
    scene=None,
    states=None,
    controls=None,
    animation=None,
):
    """`draw_vehicle` with the vehicle's visual model (`vehicle_visual`, the point mass sized by the
    collision ``shapes``) and `animate` through the configurations, the moving parts posed from the
    states' shape or the controls' blade angles (`knot_shapes`). Returns the `MeshcatAnimation`."""
    from dgmc_drake.viz.vehicle_geometry import knot_shapes, vehicle_visual

    visual = vehicle_visual(vehicle, collision=shapes)
    shape = knot_shapes(vehicle, states, controls, knots=len(configurations))
    draw_vehicle(meshcat, path, shapes, color, visual=visual, shape=None if shape is None else shape[0])
    return animate(
        meshcat,
        path,
        configurations,
        times,
        planar,
        plane_height,
        scene=scene,
        visual=visual,
        shape=shape,
        animation=animation,
    )


def roadmap_segments(planner, planar=False, plane_height=0.0, stride=2):
    """(starts, ends) (3, M) of the roadmap's edges as line segments: every node's edge from its parent,
    the placed primitives' positions every ``stride`` knots."""
    from dgmc_drake.planning.roadmap import edge_segments

    model, library = planner.model, planner.library
    starts, ends = [], []
    for node in planner.nodes:
        if node.parent is None:
            continue
        for pose, i, _ in edge_segments(library, planner.nodes[node.parent].pose, node.edge):
            primitive = library.primitives[i]
            g = model.configuration(
                model.place(pose, primitive.states[::stride] if len(primitive.states) > stride else primitive.states)
            )
            g = np.concatenate([g, model.configuration(model.place(pose, primitive.states[-1:]))])
            points = np.array([embed(c, planar, plane_height)[1] for c in g])
            starts.append(points[:-1])
            ends.append(points[1:])
    if not starts:
        return np.zeros((3, 0)), np.zeros((3, 0))
    return np.concatenate(starts).T, np.concatenate(ends).T


def draw_roadmap(meshcat, path, planner, planar=False, plane_height=0.0, color=(1.0, 0.55, 0.0, 1.0), width=1.5):
    """The planner's tree as (orange) line segments at ``path``/edges."""
    starts, ends = roadmap_segments(planner, planar, plane_height)
    if starts.shape[1]:
        meshcat.SetLineSegments(
            f"{path}/edges", np.asfortranarray(starts), np.asfortranarray(ends), width, _rgba(color)
        )


def draw_tube(
    meshcat, path, configurations, planar=False, plane_height=0.0, radius=0.15, color=(0.1, 0.3, 0.9, 1.0), segments=300
):
    """The positions of a trajectory as a tube of ``radius`` (one mesh of cylinders, at most ``segments``
    of them): visible at any zoom, where browsers draw `draw_path`'s lines one pixel wide."""
    import trimesh

    points = np.array([embed(g, planar, plane_height)[1] for g in configurations])
    if len(points) > segments + 1:
        points = points[np.unique(np.round(np.linspace(0, len(points) - 1, segments + 1)).astype(int))]
    pieces = [
        trimesh.creation.cylinder(radius=radius, segment=[a, b], sections=8)
        for a, b in zip(points[:-1], points[1:])
        if np.linalg.norm(b - a) > 1e-9
    ]
    if pieces:
        _mesh(meshcat, path, trimesh.util.concatenate(pieces), color)


def draw_varying_tube(meshcat, path, positions, radii, color, segments=200):
    """A tube through ``positions`` whose radius at each knot is ``radii`` (one mesh of
    truncated cones, at most ``segments`` of them): e.g. a path's position uncertainty, the radius its
    standard deviation."""
    import trimesh

    positions, radii = np.asarray(positions, float), np.asarray(radii, float)
    keep = np.unique(np.round(np.linspace(0, len(positions) - 1, min(len(positions), segments + 1))).astype(int))
    pieces = []
    for a, b in zip(keep[:-1], keep[1:]):
        axis = positions[b] - positions[a]
        length = np.linalg.norm(axis)
        if length < 1e-9:
            continue
        cone = trimesh.creation.cylinder(radius=1.0, height=length, sections=12)
        v = cone.vertices.copy()
        top = v[:, 2] > 0
        v[:, :2] *= np.where(top, radii[b], radii[a])[:, None]
        v[:, 2] += length / 2
        cone.vertices = v
        z = axis / length
        x = np.cross(z, [0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        T[:3, 3] = positions[a]
        cone.apply_transform(T)
        pieces.append(cone)
    if pieces:
        _mesh(meshcat, path, trimesh.util.concatenate(pieces), color)


def draw_region(meshcat, path, region, height=0.02, color=(0.2, 0.7, 1.0, 0.45)):
    """A planar shapely (Multi)Polygon as a thin translucent sheet at ``path`` and ``height`` (the
    covered area), triangulated by shapely's constrained Delaunay."""
    import shapely

    if region.is_empty:
        return
    triangles = [np.asarray(t.exterior.coords, float)[:3] for t in shapely.constrained_delaunay_triangles(region).geoms]
    if not triangles:
        return
    vertices = np.concatenate(triangles)
    vertices = np.column_stack([vertices, np.full(len(vertices), height)])
    faces = np.arange(len(vertices)).reshape(-1, 3)
    meshcat.SetTriangleMesh(
        path, np.asfortranarray(vertices.T), np.asfortranarray(faces.T.astype(np.int32)), _rgba(color)
    )
