"""Triangle meshes of scene shapes (trimesh) and their convex pieces.

One triangulation serves everyone: a heightmap cell (i, j) is split along its diagonal
(i, j)–(i+1, j+1) into two triangles; the terrain's closed solid (drawn in Meshcat) and its convex
pieces (per-triangle prisms down to ``base``, given to SceneGraph) describe the same piecewise-linear
surface, so for a vehicle clear of the terrain SceneGraph's distance to the union of prisms is the
exact distance to the solid. (Inside the solid it is not: each prism measures depth to its internal
walls; `SceneWorld` replaces such values, see there. The tests' independent check triangulates the
raw grid itself.)

A heightmap's ``surface`` says what z(x, y) is between the grid's vertices: ``linear`` (the default), that
same triangulation; ``cubic``, the C² bicubic interpolating spline through the vertices (not-a-knot ends),
for programs that need a smooth ground (a quadruped's feet). SceneGraph and Meshcat always get the
triangulation, which a cubic surface meets exactly at the vertices.
"""

import collections

import numpy as np


def heightmap_grid(params):
    """(X, Y, Z) grids of a heightmap's vertices (each of shape (nx, ny))."""
    Z = params["heights"]
    x0, y0 = params["origin"]
    r = params["resolution"]
    X, Y = np.meshgrid(x0 + r * np.arange(Z.shape[0]), y0 + r * np.arange(Z.shape[1]), indexing="ij")
    return X, Y, Z


def heightmap_triangles(params):
    """(T, 3, 3) top triangles of a heightmap, two per cell, counter-clockwise seen from above."""
    X, Y, Z = heightmap_grid(params)
    P = np.stack([X, Y, Z], -1)
    a, b, c, d = P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]
    first = np.stack([a, b, c], -2).reshape(-1, 3, 3)
    second = np.stack([a, c, d], -2).reshape(-1, 3, 3)
    return np.concatenate([first, second])


def _surface_cell(params, x, y):
    """Where points (x, y) fall on the heightmap's triangulation: (inside the grid, cell fractions s
    and t, in the lower triangle (a, b, c) where s ≥ t, else (a, c, d), the corner heights a, b, c, d)."""
    Z = params["heights"]
    inside, u, v = _grid_coordinates(params, x, y)
    i = np.clip(np.floor(u).astype(int), 0, Z.shape[0] - 2)
    j = np.clip(np.floor(v).astype(int), 0, Z.shape[1] - 2)
    s, t = u - i, v - j
    return inside, s, t, s >= t, (Z[i, j], Z[i + 1, j], Z[i + 1, j + 1], Z[i, j + 1])


SURFACES = ("linear", "cubic")
"""The values of a heightmap's ``surface`` (module docstring)."""


def heightmap_height(params, x, y):
    """The terrain height z(x, y) of the heightmap's surface (NaN outside the grid)."""
    if params.get("surface", "linear") == "cubic":
        inside, u, v = _grid_coordinates(params, x, y)
        return np.where(inside, _spline(params).ev(u, v), np.nan)
    return triangulated_height(params, x, y)


def heightmap_normal(params, x, y):
    """(N, 3) upward unit normals of the heightmap's surface at the points (x, y) (NaN outside)."""
    if params.get("surface", "linear") == "cubic":
        inside, u, v = _grid_coordinates(params, x, y)
        spline, r = _spline(params), params["resolution"]
        return _unit_normals(inside, spline.ev(u, v, dx=1) / r, spline.ev(u, v, dy=1) / r)
    return triangulated_normal(params, x, y)


def triangulated_height(params, x, y):
    """z(x, y) of the heightmap's triangulation, the surface SceneGraph holds (NaN outside the grid)."""
    inside, s, t, lower, (za, zb, zc, zd) = _surface_cell(params, x, y)
    z = np.where(lower, za + s * (zb - za) + t * (zc - zb), za + t * (zd - za) + s * (zc - zd))
    return np.where(inside, z, np.nan)


def triangulated_normal(params, x, y):
    """(N, 3) upward unit normals of the triangles under the points (x, y) (NaN outside)."""
    inside, _, _, lower, (za, zb, zc, zd) = _surface_cell(params, x, y)
    r = params["resolution"]
    return _unit_normals(inside, np.where(lower, zb - za, zc - zd) / r, np.where(lower, zc - zb, zd - za) / r)


def _unit_normals(inside, dz_dx, dz_dy):
    n = np.stack([-dz_dx, -dz_dy, np.ones_like(dz_dx)], -1)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    return np.where(np.asarray(inside)[..., None], n, np.nan)


def _grid_coordinates(params, x, y):
    """(inside the grid, u, v): the points in grid units from the origin."""
    Z = params["heights"]
    r, (x0, y0) = params["resolution"], params["origin"]
    u, v = (np.asarray(x, float) - x0) / r, (np.asarray(y, float) - y0) / r
    inside = (u >= 0) & (v >= 0) & (u <= Z.shape[0] - 1) & (v <= Z.shape[1] - 1)
    return inside, np.clip(u, 0, Z.shape[0] - 1), np.clip(v, 0, Z.shape[1] - 1)


_SPLINES = collections.OrderedDict()
_SPLINE_CACHE = 16


def _spline(params):
    """The interpolating bicubic spline of a grid in grid units, built once per grid array (and again
    when its contents change, so a grid changed in place is never answered from a stale spline)."""
    from scipy.interpolate import RectBivariateSpline

    Z = params["heights"]
    cached = _SPLINES.get(id(Z))
    if cached is not None and cached[0] is Z and np.array_equal(cached[1], Z):
        _SPLINES.move_to_end(id(Z))
        return cached[2]
    nx, ny = Z.shape
    grid = np.array(Z, float)
    spline = RectBivariateSpline(np.arange(nx), np.arange(ny), grid, kx=min(3, nx - 1), ky=min(3, ny - 1), s=0)
    _SPLINES[id(Z)] = (Z, grid, spline)  # Z held, so its id is not reused while cached
    _SPLINES.move_to_end(id(Z))
    if len(_SPLINES) > _SPLINE_CACHE:
        _SPLINES.popitem(last=False)
    return spline


def prism(triangle, base):
    """(vertices (6, 3), faces (8, 3)) of the prism under a top triangle (counter-clockwise from above)
    down to z = base, faces outward."""
    top = np.asarray(triangle, float)
    bottom = top.copy()
    bottom[:, 2] = base
    vertices = np.concatenate([top, bottom])
    faces = np.array([[0, 1, 2], [3, 5, 4], [0, 3, 4], [0, 4, 1], [1, 4, 5], [1, 5, 2], [2, 5, 3], [2, 3, 0]])
    return vertices, faces


def heightmap_solid(params):
    """The closed terrain solid (top surface, side walls, flat base) as a trimesh.Trimesh."""
    import trimesh

    X, Y, Z = heightmap_grid(params)
    nx, ny = Z.shape
    base = params["base"]
    top = np.stack([X, Y, Z], -1).reshape(-1, 3)
    bottom = top.copy()
    bottom[:, 2] = base
    vertices = np.concatenate([top, bottom])
    index = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    faces = [np.stack([a, b, c], -1), np.stack([a, c, d], -1)]
    offset = nx * ny
    # boundary loop counter-clockwise from above: along i at j=0, along j at i=nx-1, back, back
    loop = np.concatenate([index[:, 0], index[-1, 1:], index[-2::-1, -1], index[0, -2:0:-1]])
    following = np.roll(loop, -1)
    faces.append(np.stack([loop, loop + offset, following + offset], -1))
    faces.append(np.stack([loop, following + offset, following], -1))
    # base: fan over the bottom copy of the boundary loop, facing down
    faces.append(np.stack([np.full(len(loop) - 2, loop[0]), loop[2:], loop[1:-1]], -1) + offset)
    return trimesh.Trimesh(vertices, np.concatenate(faces), process=False)


def polygon_prism(vertices, z):
    """(vertices, faces) of a convex polygon (counter-clockwise) extruded between z[0] and z[1]."""
    P = np.asarray(vertices, float)
    n = len(P)
    bottom = np.column_stack([P, np.full(n, z[0])])
    top = np.column_stack([P, np.full(n, z[1])])
    V = np.concatenate([bottom, top])
    faces = [[0, j + 1, j] for j in range(1, n - 1)] + [[n, n + j, n + j + 1] for j in range(1, n - 1)]
    for j in range(n):
        k = (j + 1) % n
        faces += [[j, k, n + k], [j, n + k, n + j]]
    return V, np.array(faces)


def shape_mesh(shape, sections=32):
    """A trimesh.Trimesh of a `Shape` in the frame its pose is given in (cylinders and spheres tessellated
    with ``sections`` segments, an ellipsoid as a scaled icosphere; the mesh of a heightmap is its closed solid)."""
    import trimesh

    params = shape.params
    if shape.type == "heightmap":
        return heightmap_solid(params)
    if shape.type == "polygon":
        return trimesh.Trimesh(*polygon_prism(params["vertices"], params["z"]), process=False)
    if shape.type == "box":
        mesh = trimesh.creation.box(extents=params["size"])
    elif shape.type == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=params["radius"])
    elif shape.type == "cylinder":
        mesh = trimesh.creation.cylinder(radius=params["radius"], height=params["length"], sections=sections)
    elif shape.type == "capsule":
        mesh = trimesh.creation.capsule(radius=params["radius"], height=params["length"], count=[sections, sections])
    elif shape.type == "ellipsoid":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
        mesh.apply_scale(np.asarray(params["radii"], float))
    elif shape.type == "mesh":
        mesh = trimesh.Trimesh(params["vertices"], params["faces"], process=False)
    else:
        raise ValueError(f"unknown shape type {shape.type!r}")
    transform = np.eye(4)
    transform[:3, :3] = shape.rotation
    transform[:3, 3] = shape.position
    return mesh.apply_transform(transform)


def convex_pieces(shape):
    """The convex pieces of a mesh or heightmap shape as (vertices, faces) pairs in the shape's frame:
    per-triangle prisms for a heightmap; the mesh itself if declared convex (its hull is what Drake
    uses); otherwise the V-HACD decomposition (trimesh + vhacdx), whose hulls cover the mesh."""
    params = shape.params
    if shape.type == "heightmap":
        return [prism(t, params["base"]) for t in heightmap_triangles(params)]
    if shape.type == "polygon":
        return [polygon_prism(params["vertices"], params["z"])]
    if shape.type != "mesh":
        raise ValueError(f"{shape.type} is a primitive shape, not split into pieces")
    mesh = shape_mesh(shape)
    if params["convex"]:
        return [(np.asarray(mesh.vertices), np.asarray(mesh.faces))]
    pieces = mesh.convex_decomposition()
    pieces = pieces if isinstance(pieces, list) else [pieces]
    out = []
    for piece in pieces:
        if isinstance(piece, dict):
            out.append((np.asarray(piece["vertices"], float), np.asarray(piece["faces"])))
        else:
            out.append((np.asarray(piece.vertices, float), np.asarray(piece.faces)))
    return out


def obj_text(vertices, faces):
    """Wavefront OBJ text of a mesh (1-based faces), for Drake's in-memory meshes."""
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"
