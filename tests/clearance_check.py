"""An independent clearance check: trimesh proximity between sampled vehicle surfaces and obstacle meshes.

Nothing here goes through SceneGraph, Drake shapes or the library's convex pieces: the vehicle's
meshes are built with trimesh's own primitives, a heightmap's surface straight from its grid (the
documented diagonal (i, j)–(i+1, j+1)), other obstacles with trimesh primitives. The sampled distance
is an upper bound on the true one that converges as the spacing shrinks (vertices and edges included).
"""

import numpy as np
import trimesh


def vehicle_meshes(shapes):
    meshes = []
    for shape in shapes:
        p = shape.params
        if shape.type == "box":
            mesh = trimesh.creation.box(extents=p["size"])
        elif shape.type == "cylinder":
            mesh = trimesh.creation.cylinder(radius=p["radius"], height=p["length"], sections=96)
        elif shape.type == "sphere":
            mesh = trimesh.creation.icosphere(subdivisions=4, radius=p["radius"])
        elif shape.type == "capsule":
            mesh = trimesh.creation.capsule(radius=p["radius"], height=p["length"], count=[64, 64])
        elif shape.type == "polygon":
            mesh = trimesh.convex.convex_hull(np.array([[x, y, z] for x, y in p["vertices"] for z in p["z"]]))
        else:
            raise NotImplementedError(shape.type)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = shape.rotation, shape.position
        meshes.append(mesh.apply_transform(T))
    return meshes


def surface_points(mesh, spacing):
    """Vertices, points along every edge and evenly spread face samples of a mesh."""
    points = [mesh.vertices]
    for a, b in mesh.vertices[mesh.edges_unique]:
        count = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
        points.append(a + np.linspace(0, 1, count)[:, None] * (b - a))
    count = max(10, int(mesh.area / spacing**2))
    points.append(trimesh.sample.sample_surface_even(mesh, count, seed=0)[0])
    return np.concatenate(points)


def terrain_surface(params):
    """The heightmap's top surface as a trimesh, triangulated from the raw grid."""
    Z = np.asarray(params["heights"], float)
    x0, y0 = params["origin"]
    r = params["resolution"]
    nx, ny = Z.shape
    V = np.array([[x0 + r * i, y0 + r * j, Z[i, j]] for i in range(nx) for j in range(ny)])
    index = lambda i, j: i * ny + j  # noqa: E731
    F = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            F += [
                [index(i, j), index(i + 1, j), index(i + 1, j + 1)],
                [index(i, j), index(i + 1, j + 1), index(i, j + 1)],
            ]
    return trimesh.Trimesh(V, np.array(F), process=False)


def obstacle_mesh(obstacle):
    shape, p = obstacle.shape, obstacle.shape.params
    if shape.type == "heightmap":
        return terrain_surface(p)
    return vehicle_meshes([shape])[0]


def displacement(obstacle, t):
    """Where a moving obstacle's waypoints put it at time t, relative to its first waypoint (linear
    between the waypoints, held outside them), computed here from the raw waypoints."""
    if obstacle.times is None:
        return np.zeros(3)
    times, positions = np.asarray(obstacle.times), np.asarray(obstacle.positions)
    if t <= times[0]:
        return np.zeros(3)
    if t >= times[-1]:
        return positions[-1] - positions[0]
    i = np.searchsorted(times, t) - 1
    s = (t - times[i]) / (times[i + 1] - times[i])
    return positions[i] + s * (positions[i + 1] - positions[i]) - positions[0]


def clearance(scene, vehicle_shapes, configurations, spacing=0.02, near=3.0, times=None):
    """min over configurations of the sampled distance between the vehicle and any colliding obstacle
    (positive clearances only: a sample inside an obstacle is not detected), moving obstacles placed at
    the given times. Planar configurations are placed at the scene's plane height."""
    vehicle = [surface_points(m, spacing) for m in vehicle_meshes(vehicle_shapes)]
    vehicle_mesh = trimesh.util.concatenate(vehicle_meshes(vehicle_shapes))
    base = [(o, obstacle_mesh(o)) for o in scene.colliding]
    times = np.zeros(len(configurations)) if times is None else np.asarray(times, float)
    best = np.inf
    for g, t in zip(configurations, times):
        obstacles = [
            mesh.copy().apply_translation(displacement(o, t)) if o.times is not None else mesh for o, mesh in base
        ]
        g = np.asarray(g, float)
        if scene.planar:
            R = np.eye(3)
            R[:2, :2] = g[:2, :2]
            p = np.array([g[0, 2], g[1, 2], scene.plane_height])
        else:
            R, p = g[:3, :3], g[:3, 3]
        points = np.concatenate([pts @ R.T + p for pts in vehicle])
        for mesh in obstacles:
            _, distance, _ = trimesh.proximity.closest_point(mesh, points)
            best = min(best, float(distance.min()))
            # obstacle vertices near the vehicle against the vehicle's surface (vertex–face contacts)
            local = (mesh.vertices - p) @ R
            close = local[np.linalg.norm(local, axis=1) < near + np.abs(vehicle_mesh.vertices).max()]
            if len(close):
                _, distance, _ = trimesh.proximity.closest_point(vehicle_mesh, close)
                best = min(best, float(distance.min()))
    return best


def central_differences(evaluator, z, step=1e-6):
    """A constraint evaluator's Jacobian by central differences of its values (``evaluator.evaluate(z)[0]``)."""
    columns = []
    for i in range(len(z)):
        e = np.zeros(len(z))
        e[i] = step
        columns.append((evaluator.evaluate(z + e)[0] - evaluator.evaluate(z - e)[0]) / (2 * step))
    return np.column_stack(columns)
