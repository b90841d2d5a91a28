"""Obstacles from Drake and back (thesis Sec. 2.10.2): a `Scene` from Drake shapes, a model file or a
user's `SceneGraph`, and a `Scene`'s obstacles registered in a user's diagram.

    scene = scene_from_shapes([("rock", Sphere(1.0), RigidTransform([5, 0, 1]))], vehicle_geometry=[Box(1, 1, 1)])
    scene = scene_from_model_file("forest.sdf", vehicle_geometry=shapes)       # SDFormat, URDF or MJCF
    scene = scene_from_scene_graph(scene_graph, context, exclude=[vehicle_source_id])
    registration = add_scene_to_diagram(scene, builder, scene_graph)           # the other way round

The result is an ordinary `Scene`: `SceneWorld`, `add_clearance_constraints`, the planners and the views
take it unchanged. Drake shapes become ours (`shape_from_drake`):

- Box, Sphere, Cylinder, Capsule, Ellipsoid: our shape of that type, exactly;
- Convex, Mesh: a convex ``mesh`` of the vertices and faces of Drake's own convex hull of it (its scale
  applied; files and in-memory meshes alike). Drake's proximity queries use a Mesh's convex hull, so the
  distances are those of the user's SceneGraph;
- HalfSpace: Drake computes signed distance between a half space and a sphere only, so it becomes a cube
  whose top face is the plane, over a square footprint of side ``half_space_size`` (default: twice the
  diagonal of the scene's bounds, centred on the projection of their centre; without bounds
  `HALF_SPACE_SIZE`, centred on the projection of the world origin). Distances to it are exact while the
  vehicle's closest point to the plane projects into the footprint (in penetration, while it is also
  less than half the side deep);
- anything else, and deformable geometry: one `SceneError` naming the geometry and its type.

Every obstacle is named after its Drake geometry: printable, without ``/``, at most 64 characters and
unique (a name that repeats is prefixed with its frame's name, then numbered ``#2``, ``#3``, ...).
"""

import os
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common import MemoryFile
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Convex,
    Cylinder,
    Ellipsoid,
    FrameId,
    FramePoseVector,
    GeometryFrame,
    GeometryId,
    GeometryInstance,
    GeometrySet,
    HalfSpace,
    InMemoryMesh,
    MakePhongIllustrationProperties,
    Mesh,
    ProximityProperties,
    Rgba,
    Role,
    SceneGraph,
    SourceId,
    Sphere,
)
from pydrake.geometry import Shape as DrakeShape
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from dgmc_drake import limits
from dgmc_drake.geometry.meshes import obj_text, shape_mesh
from dgmc_drake.geometry.scene import (
    DEFAULT_OBSTACLE_COLOR,
    DEFAULT_VEHICLE_COLOR,
    MAX_NAME_CHARS,
    OBSTACLE_TYPES,
    Obstacle,
    Scene,
    SceneError,
    Shape,
    State,
    _is_name,
    _unreadable,
)
from dgmc_drake.geometry.world import PRIMITIVES, drake_shape, shape_instances

HALF_SPACE_SIZE = 200.0
"""Side (m) of the square footprint of a HalfSpace's cube when the scene has no bounds."""

MODEL_SUFFIXES = (".sdf", ".urdf", ".xml")
"""Model files `scene_from_model_file` reads (SDFormat, URDF, MJCF), as Drake's `Parser` does."""


# ---------------------------------------------------------------------------------------------- shapes


def _pose(X, where):
    """(R, p) of a RigidTransform or a 4×4 homogeneous matrix (None: the identity), checked."""
    if X is None:
        return np.eye(3), np.zeros(3)
    if isinstance(X, RigidTransform):
        M = X.GetAsMatrix4()
    else:
        try:
            M = np.asarray(X, dtype=float)
        except (TypeError, ValueError):
            raise SceneError(
                f"{where}: a pose must be a RigidTransform or a 4×4 matrix, got a {type(X).__name__}"
            ) from None
        if M.shape != (4, 4):
            raise SceneError(f"{where}: a pose must be a RigidTransform or a 4×4 matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise SceneError(f"{where}: the pose is not finite")
    R, p = M[:3, :3].copy(), M[:3, 3].copy()
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0 or np.any(M[3] != [0, 0, 0, 1]):
        raise SceneError(f"{where}: the pose's rotation is not a rotation matrix")
    if np.abs(p).max() > limits.MAX_MAGNITUDE:
        raise SceneError(f"{where}: the position exceeds {limits.MAX_MAGNITUDE:g} in magnitude (limits.MAX_MAGNITUDE)")
    return R, p


def _sizes(values, where):
    values = np.array(values, dtype=float)
    if not np.all(np.isfinite(values)) or np.any(values <= 0) or values.max() > limits.MAX_MAGNITUDE:
        raise SceneError(
            f"{where}: its dimensions must be positive and at most {limits.MAX_MAGNITUDE:g} "
            f"(limits.MAX_MAGNITUDE), got {np.round(values, 6).tolist()}"
        )
    return values


def hull_mesh(shape, where="mesh"):
    """(vertices, faces) of Drake's convex hull of a `Convex` or `Mesh` (scale applied, in its own frame):
    what Drake's proximity queries use for it."""
    source = shape.source()
    if source.is_path():
        problem = _unreadable(source.path())
        if problem:
            raise SceneError(f"{where}: its {type(shape).__name__} file ({source.extension()}): {problem}")
    elif len(source.in_memory().mesh_file.contents()) > limits.MAX_FILE_BYTES:
        raise SceneError(
            f"{where}: its in-memory {type(shape).__name__} is larger than {limits.MAX_FILE_BYTES} bytes "
            "(limits.MAX_FILE_BYTES)"
        )
    try:
        hull = shape.GetConvexHull()
    except RuntimeError:  # Drake's message may quote the file
        raise SceneError(
            f"{where}: Drake cannot compute the convex hull of its {type(shape).__name__} "
            f"({source.extension()}: unreadable or degenerate)"
        ) from None
    vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())], dtype=float).reshape(-1, 3)
    faces = []
    for f in range(hull.num_faces()):
        polygon = hull.element(f)
        corners = [polygon.vertex(j) for j in range(polygon.num_vertices())]
        faces += [[corners[0], corners[j], corners[j + 1]] for j in range(1, len(corners) - 1)]
    faces = np.array(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) > limits.MAX_MESH_FACES:
        raise SceneError(
            f"{where}: its convex hull has more than {limits.MAX_MESH_FACES} triangles (limits.MAX_MESH_FACES)"
        )
    if len(vertices) < 4 or not np.all(np.isfinite(vertices)) or np.abs(vertices).max() > limits.MAX_MAGNITUDE:
        raise SceneError(
            f"{where}: its convex hull must have finite vertices of at most {limits.MAX_MAGNITUDE:g} in "
            "magnitude (limits.MAX_MAGNITUDE)"
        )
    return vertices, faces


def shape_from_drake(
    shape, X=None, *, where="shape", half_space_size=HALF_SPACE_SIZE, half_space_centre=(0.0, 0.0, 0.0)
):
    """Our `Shape` of a Drake shape posed by X (a RigidTransform or 4×4, None: identity) in some frame;
    a HalfSpace becomes the cube of side ``half_space_size`` whose top face is the plane, centred under
    the projection of ``half_space_centre`` (see the module docstring). ``where`` names it in errors."""
    R, p = _pose(X, where)
    if isinstance(shape, Box):
        return Shape("box", {"size": _sizes([shape.width(), shape.depth(), shape.height()], where)}, p, R)
    if isinstance(shape, Sphere):
        return Shape("sphere", {"radius": float(_sizes([shape.radius()], where)[0])}, p, R)
    if isinstance(shape, (Cylinder, Capsule)):
        radius, length = _sizes([shape.radius(), shape.length()], where)
        return Shape(
            "cylinder" if isinstance(shape, Cylinder) else "capsule",
            {"radius": float(radius), "length": float(length)},
            p,
            R,
        )
    if isinstance(shape, Ellipsoid):
        return Shape("ellipsoid", {"radii": _sizes([shape.a(), shape.b(), shape.c()], where)}, p, R)
    if isinstance(shape, (Convex, Mesh)):
        vertices, faces = hull_mesh(shape, where)
        source = shape.source()
        return Shape(
            "mesh",
            {
                "file": Path(source.path()) if source.is_path() else None,
                "scale": 1.0,
                "convex": True,
                "vertices": vertices,
                "faces": faces,
            },
            p,
            R,
        )
    if isinstance(shape, HalfSpace):
        side = float(_sizes([half_space_size], f"{where}: half_space_size")[0])
        centre = np.asarray(half_space_centre, dtype=float)
        u, v, _ = R.T @ (centre - p)  # the centre's projection, in the plane's frame
        return Shape("box", {"size": np.array([side, side, side])}, p + R @ np.array([u, v, -side / 2]), R)
    kind = type(shape).__name__ if isinstance(shape, DrakeShape) else f"a {type(shape).__name__}, not a Drake shape"
    raise SceneError(
        f"{where}: its shape {kind} is not supported (Box, Sphere, Cylinder, Capsule, Ellipsoid, Convex, "
        "Mesh, HalfSpace are)"
    )


# ----------------------------------------------------------------------------------------------- names


def _safe_name(text, fallback):
    """A name for an obstacle: printable, without '/', at most `MAX_NAME_CHARS` (a long one keeps its
    head and its tail), or ``fallback`` when nothing printable is left."""
    text = "".join(c if c.isprintable() and c != "/" else "_" for c in str(text)).strip()
    if not text:
        return fallback
    if len(text) > MAX_NAME_CHARS:
        head = 20
        text = text[:head] + "~" + text[-(MAX_NAME_CHARS - head - 1) :]
    return text


def _unique_names(raw, frames):
    """Unique safe names for geometries named ``raw`` on frames named ``frames`` (None: no frame)."""
    counts = Counter(raw)
    candidates = []
    for i, (name, frame) in enumerate(zip(raw, frames)):
        if counts[name] > 1 and frame:
            name = f"{frame}::{name.rsplit('::', 1)[-1]}"
        candidates.append(_safe_name(name, f"geometry{i}"))
    taken, out = set(), []
    for name in candidates:
        unique, k = name, 1
        while unique in taken:
            k += 1
            suffix = f"#{k}"
            unique = name[: MAX_NAME_CHARS - len(suffix)] + suffix
        taken.add(unique)
        out.append(unique)
    return out


# ---------------------------------------------------------------------------------------------- scenes


def _color(value, where, default):
    if value is None:
        return tuple(default)
    if isinstance(value, Rgba):  # single precision inside Drake: 0.45 comes back as 0.4499999881
        value = np.round(value.rgba, 6)
    try:
        c = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise SceneError(f"{where}: a colour is an Rgba or [r, g, b(, a)], got a {type(value).__name__}") from None
    if len(c) not in (3, 4) or not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
        raise SceneError(f"{where}: a colour is [r, g, b] or [r, g, b, a] with entries in [0, 1]")
    return tuple(float(x) for x in c) + ((1.0,) if len(c) == 3 else ())


def _points(value, where, size):
    try:
        P = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f"{where}: must be numbers, got a {type(value).__name__}") from None
    if P.shape[-1:] != (size,) or not np.all(np.isfinite(P)) or (P.size and np.abs(P).max() > limits.MAX_MAGNITUDE):
        raise SceneError(
            f"{where}: must be finite [{', '.join('xyz'[:size])}] entries of at most {limits.MAX_MAGNITUDE:g} "
            f"in magnitude, got shape {P.shape}"
        )
    return P


def _state(value, where, planar):
    """A `State` from a State, a RigidTransform (3-D) or a group element (4×4; 3×3 planar); None stays None."""
    if value is None:
        return None
    velocity = None
    if isinstance(value, State):
        value, velocity = value.configuration, value.velocity
    if planar:
        if isinstance(value, RigidTransform):
            raise SceneError(f"{where}: a planar scene takes a 3×3 SE(2) element, got a RigidTransform")
        try:
            g = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise SceneError(f"{where}: must be a 3×3 SE(2) element or a State, got a {type(value).__name__}") from None
        if g.shape != (3, 3) or not np.all(np.isfinite(g)) or np.abs(g).max() > limits.MAX_MAGNITUDE:
            raise SceneError(f"{where}: must be a finite 3×3 SE(2) element, got shape {g.shape}")
    else:
        R, p = _pose(value, where)
        g = np.eye(4)
        g[:3, :3], g[:3, 3] = R, p
    if velocity is not None:
        velocity = _points(velocity, f"{where}.velocity", 3 if planar else 6)
    return State(g, velocity)


def _vehicle_shapes(geometry, half_space_size):
    """Our Shapes of the vehicle's geometry: our `Shape`s, Drake shapes (body-frame identity pose) or
    (Drake shape, X_BG) pairs."""
    if geometry is None:
        return ()
    if isinstance(geometry, (Shape, DrakeShape)):
        geometry = [geometry]
    out = []
    for i, entry in enumerate(geometry):
        where = f"vehicle_geometry[{i}]"
        if isinstance(entry, Shape):
            if entry.type not in OBSTACLE_TYPES or entry.type == "heightmap":
                raise SceneError(f"{where}: type must be one of {[t for t in OBSTACLE_TYPES if t != 'heightmap']}")
            out.append(entry)
            continue
        shape, X = (entry, None) if isinstance(entry, DrakeShape) else _pair(entry, where)
        if isinstance(shape, HalfSpace):
            raise SceneError(f"{where}: a HalfSpace cannot be vehicle geometry")
        out.append(shape_from_drake(shape, X, where=where, half_space_size=half_space_size))
    return tuple(out)


def _pair(entry, where):
    if not isinstance(entry, (tuple, list)) or len(entry) != 2:
        raise SceneError(
            f"{where}: must be a dgmc Shape, a Drake shape or a (Drake shape, X_BG) pair, got a {type(entry).__name__}"
        )
    return entry


@dataclass(frozen=True)
class _Item:
    """One Drake geometry on its way into a scene."""

    raw_name: str
    frame_name: str
    shape: object
    pose: object
    color: tuple
    label: str  # how errors name it
    name: str = None  # its obstacle name when already chosen


def _scene(
    items,
    *,
    name,
    path,
    description="",
    vehicle_geometry=None,
    vehicle_color=None,
    planar=False,
    plane_height=0.0,
    bounds=None,
    start=None,
    goal=None,
    guide=None,
    half_space_size=None,
):
    """The `Scene` of converted Drake geometries (the scene options checked first)."""
    if not _is_name(name):
        raise SceneError(f"name: must be a non-empty string of at most {MAX_NAME_CHARS} printable characters")
    if not isinstance(description, str):
        raise SceneError(f"description: must be a string, got a {type(description).__name__}")
    if not isinstance(planar, bool):
        raise SceneError(f"planar: must be True or False, got a {type(planar).__name__}")
    height = _points([plane_height], "plane_height", 1)[0]
    size = 2 if planar else 3
    lower = upper = None
    if bounds is not None:
        if not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
            raise SceneError("bounds: must be a pair (lower, upper)")
        lower, upper = (_points(b, f"bounds[{i}]", size).reshape(size) for i, b in enumerate(bounds))
        if np.any(lower >= upper):
            raise SceneError(f"bounds: lower {lower.tolist()} must be below upper {upper.tolist()}")
    guide = None if guide is None else _points(guide, "guide", size).reshape(-1, size)
    if half_space_size is None:
        if lower is not None:
            half_space_size = max(2.0 * float(np.linalg.norm(upper - lower)), 1.0)
        else:
            half_space_size = HALF_SPACE_SIZE
    centre = np.zeros(3)
    if lower is not None:
        centre[:size] = (lower + upper) / 2
    items = list(items)
    if len(items) > limits.MAX_OBSTACLES:
        raise SceneError(
            f"{Path(path).name}: {len(items)} obstacles, more than {limits.MAX_OBSTACLES} (limits.MAX_OBSTACLES)"
        )
    names = (
        [i.name for i in items]
        if all(i.name for i in items)
        else _unique_names([i.raw_name for i in items], [i.frame_name for i in items])
    )
    obstacles = []
    for item, obstacle_name in zip(items, names):
        shape = shape_from_drake(
            item.shape, item.pose, where=item.label, half_space_size=half_space_size, half_space_centre=centre
        )
        obstacles.append(Obstacle(obstacle_name, shape, item.color))
    return Scene(
        name=name,
        path=Path(path),
        description=description,
        planar=planar,
        plane_height=float(height),
        obstacles=tuple(obstacles),
        vehicle_geometry=_vehicle_shapes(vehicle_geometry, half_space_size),
        vehicle_color=_color(vehicle_color, "vehicle_color", DEFAULT_VEHICLE_COLOR),
        start=_state(start, "start", planar),
        goal=_state(goal, "goal", planar),
        guide=guide,
        lower=lower,
        upper=upper,
    )


SCENE_OPTIONS = (
    "description",
    "vehicle_geometry",
    "vehicle_color",
    "planar",
    "plane_height",
    "bounds",
    "start",
    "goal",
    "guide",
    "half_space_size",
    "path",
)
"""The keyword options every scene_from_* function takes (see `scene_from_shapes`)."""


def _check_options(function, options):
    unknown = sorted(set(options) - set(SCENE_OPTIONS))
    if unknown:
        raise TypeError(
            f"{function}() got an unexpected keyword argument {unknown[0]!r}; "
            f"its scene options are {list(SCENE_OPTIONS)}"
        )


def _scene_path(name):
    """The `Scene.path` of a scene that has no file: a path named after the scene (errors print its name)."""
    return Path(_safe_name(name, "drake-scene"))


def scene_from_shapes(obstacles, *, name="drake-shapes", color=None, **options):
    """A `Scene` of Drake shapes: ``obstacles`` an iterable of (name, Drake shape, X_WG) or (name, shape,
    X_WG, rgba) with X_WG a RigidTransform or 4×4 (Sec. 2.10.2).

    Options (keywords): ``description``; ``vehicle_geometry`` (our `Shape`s, Drake shapes, or (Drake
    shape, X_BG) pairs in the body frame); ``vehicle_color``; ``planar``, ``plane_height``; ``bounds``
    ((lower, upper)); ``start``, ``goal`` (`State`s, RigidTransforms or 4×4 (3×3 planar) elements; a
    missing velocity is rest); ``guide`` (via points); ``half_space_size`` (see the module docstring);
    ``color``: the obstacles' colour where an entry gives none; ``path``: `Scene.path` (default a path
    named after the scene). Raises `SceneError` naming the entry and the field.
    """
    _check_options("scene_from_shapes", options)
    items = []
    if isinstance(obstacles, (str, bytes)) or not hasattr(obstacles, "__iter__"):
        raise SceneError(
            f"obstacles: must be an iterable of (name, shape, X_WG) entries, got a {type(obstacles).__name__}"
        )
    default = _color(color, "color", DEFAULT_OBSTACLE_COLOR)
    for i, entry in enumerate(obstacles):
        where = f"obstacles[{i}]"
        if i >= limits.MAX_OBSTACLES:
            raise SceneError(f"obstacles: more than {limits.MAX_OBSTACLES} obstacles (limits.MAX_OBSTACLES)")
        if not isinstance(entry, (tuple, list)) or len(entry) not in (3, 4):
            raise SceneError(
                f"{where}: must be (name, shape, X_WG) or (name, shape, X_WG, rgba), got a {type(entry).__name__}"
            )
        obstacle_name, shape, X = entry[:3]
        if not isinstance(obstacle_name, str):
            raise SceneError(f"{where}: its name must be a string, got a {type(obstacle_name).__name__}")
        safe = _safe_name(obstacle_name, f"obstacle{i}")
        rgba = _color(entry[3] if len(entry) == 4 else None, f"{where} ({safe}).rgba", default)
        items.append(_Item(obstacle_name, None, shape, X, rgba, f"{where} ({safe})"))
    path = options.pop("path", None) or _scene_path(name)
    return _scene(items, name=name, path=path, **options)


# ------------------------------------------------------------------------------------------ SceneGraph


def _query_and_context(system, context):
    """(QueryObject, the system's own context) of a SceneGraph or MultibodyPlant and its own or a root context."""
    from pydrake.multibody.plant import MultibodyPlant

    if isinstance(system, SceneGraph):
        port = system.get_query_output_port()
    elif isinstance(system, MultibodyPlant):
        port = system.get_geometry_query_input_port()
    else:
        raise SceneError(f"scene_graph: must be a SceneGraph or a MultibodyPlant, got a {type(system).__name__}")
    try:
        system.ValidateContext(context)
        own = context
    except (RuntimeError, TypeError):
        try:
            own = system.GetMyContextFromRoot(context)
        except (RuntimeError, TypeError):
            raise SceneError(
                f"context: neither a context of this {type(system).__name__} nor the root context of a diagram "
                f"that contains it (got a {type(context).__name__})"
            ) from None
    try:
        return port.Eval(own), own
    except RuntimeError:
        raise SceneError(
            "scene_graph: its geometry query port cannot be evaluated (is the MultibodyPlant connected to "
            "a SceneGraph?)"
        ) from None


def _excluded(inspector, geometry_ids, exclude):
    """The geometry ids among ``geometry_ids`` that ``exclude`` names (see `scene_from_scene_graph`)."""
    if isinstance(exclude, (SourceId, FrameId, GeometryId, str)):
        exclude = [exclude]
    try:
        exclude = list(exclude)
    except TypeError:
        raise SceneError(
            f"exclude: must be a list of SourceIds, FrameIds, GeometryIds or names, got a {type(exclude).__name__}"
        ) from None
    frames = list(inspector.GetAllFrameIds())
    sources = list(inspector.GetAllSourceIds())
    everything = list(inspector.GetAllGeometryIds())
    out = set()
    for i, entry in enumerate(exclude):
        where = f"exclude[{i}]"
        if isinstance(entry, SourceId):
            if not inspector.SourceIsRegistered(entry):
                raise SceneError(f"{where}: source id {entry.get_value()} is not registered with this SceneGraph")
            out |= {g for g in geometry_ids if inspector.BelongsToSource(g, entry)}
        elif isinstance(entry, FrameId):
            if entry not in frames:
                raise SceneError(f"{where}: frame id {entry.get_value()} is not registered with this SceneGraph")
            out |= {g for g in geometry_ids if inspector.GetFrameId(g) == entry}
        elif isinstance(entry, GeometryId):
            if entry not in everything:
                raise SceneError(f"{where}: geometry id {entry.get_value()} is not registered with this SceneGraph")
            out.add(entry)
        elif isinstance(entry, str):
            if entry.endswith("::"):
                matched = {
                    g
                    for g in geometry_ids
                    if inspector.GetName(g).startswith(entry)
                    or inspector.GetName(inspector.GetFrameId(g)).startswith(entry)
                }
                found = bool(matched) or any(inspector.GetName(f).startswith(entry) for f in frames)
            else:
                named_sources = [s for s in sources if inspector.GetName(s) == entry]
                named_frames = [f for f in frames if inspector.GetName(f) == entry]
                matched = {
                    g
                    for g in geometry_ids
                    if inspector.GetName(g) == entry
                    or inspector.GetFrameId(g) in named_frames
                    or any(inspector.BelongsToSource(g, s) for s in named_sources)
                }
                found = bool(
                    matched or named_sources or named_frames or any(inspector.GetName(g) == entry for g in everything)
                )
            if not found:
                raise SceneError(
                    f"{where}: no source, frame or geometry is named {_safe_name(entry, '')[:MAX_NAME_CHARS]!r}"
                )
            out |= matched
        else:
            raise SceneError(
                f"{where}: must be a SourceId, FrameId, GeometryId or a name, got a {type(entry).__name__}"
            )
    return out


def _illustration_color(inspector, geometry_id, default):
    """The diffuse colour of the geometry's illustration, or of an illustration geometry of the same shape
    type at the same pose on the same frame (a model file's visual beside its collision), else ``default``."""

    def diffuse(g):
        properties = inspector.GetIllustrationProperties(g)
        if properties is not None and properties.HasProperty("phong", "diffuse"):
            return _color(properties.GetProperty("phong", "diffuse"), "diffuse", default)
        return None

    own = diffuse(geometry_id)
    if own is not None:
        return own
    frame = inspector.GetFrameId(geometry_id)
    X = inspector.GetPoseInFrame(geometry_id).GetAsMatrix4()
    kind = type(inspector.GetShape(geometry_id))
    for other in inspector.GetGeometries(frame, Role.kIllustration):
        if type(inspector.GetShape(other)) is kind and np.allclose(
            inspector.GetPoseInFrame(other).GetAsMatrix4(), X, atol=1e-9
        ):
            found = diffuse(other)
            if found is not None:
                return found
    return default


def scene_from_scene_graph(scene_graph, context, *, exclude=(), name="scene-graph", color=None, **options):
    """A `Scene` of the proximity geometries of a user's `SceneGraph` (or of the SceneGraph a
    `MultibodyPlant` is connected to) at their world poses in ``context`` (the system's own context or
    the root context of its diagram), every one a static obstacle (Sec. 2.10.2).

    ``exclude``: the vehicle's (and any other) geometry to leave out, a list of `SourceId`s (a vehicle's
    ``register_geometry`` returns one), `FrameId`s, `GeometryId`s and names (matched exactly against
    source, frame and geometry names; a name ending in ``::``, like ``"helicopter::"``, matches a model's
    scope). An entry that names nothing is refused. ``color``: for geometries without an illustration
    colour. Other options as `scene_from_shapes`. Raises `SceneError`.
    """
    _check_options("scene_from_scene_graph", options)
    query, _ = _query_and_context(scene_graph, context)
    inspector = query.inspector()
    geometry_ids = list(inspector.GetAllGeometryIds(Role.kProximity))
    excluded = _excluded(inspector, geometry_ids, exclude)
    kept = [g for g in geometry_ids if g not in excluded]
    path = options.pop("path", None) or _scene_path(name)
    if len(kept) > limits.MAX_OBSTACLES:
        raise SceneError(
            f"{Path(path).name}: {len(kept)} proximity geometries, more than {limits.MAX_OBSTACLES} "
            "(limits.MAX_OBSTACLES)"
        )
    default = _color(color, "color", DEFAULT_OBSTACLE_COLOR)
    raw = {g: inspector.GetName(g) for g in geometry_ids}
    frames = {g: inspector.GetName(inspector.GetFrameId(g)) for g in geometry_ids}
    labels = dict(
        zip(geometry_ids, _unique_names(list(raw.values()), list(frames.values())))
    )  # the same whatever is excluded
    items = []
    for g in kept:
        raw_name, frame, label = raw[g], frames[g], labels[g]
        where = f"geometry {label!r} (id {g.get_value()})"
        if inspector.IsDeformableGeometry(g):
            raise SceneError(f"{where}: deformable geometry is not supported (exclude it)")
        try:
            X_WG = query.GetPoseInWorld(g)
        except RuntimeError:
            raise SceneError(
                "context: the SceneGraph cannot compute world poses in it (connect or fix every geometry "
                "source's pose input port)"
            ) from None
        items.append(
            _Item(
                raw_name, frame, inspector.GetShape(g), X_WG, _illustration_color(inspector, g, default), where, label
            )
        )
    return _scene(items, name=name, path=path, **options)


def scene_from_model_file(path, *, exclude=(), name=None, **options):
    """A `Scene` of the collision geometry of an SDFormat, URDF or MJCF file (Sec. 2.10.2), loaded by
    Drake's `Parser` into a MultibodyPlant (time step 0, finalised) with its SceneGraph, at the default
    context's poses; `Scene.path` is the file, and the files it references resolve as the Parser resolves
    them. ``name`` defaults to the file's stem; ``exclude`` and the other options as
    `scene_from_scene_graph`. Raises `SceneError` naming the file (never quoting it)."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    _check_options("scene_from_model_file", options)
    options.pop("path", None)  # Scene.path is the model file
    if not isinstance(path, (str, os.PathLike)):
        raise SceneError(f"path: a model file path, got a {type(path).__name__}")
    path = Path(path)
    shown = _safe_name(path.name, "the model file")[:MAX_NAME_CHARS]
    if path.suffix.lower() not in MODEL_SUFFIXES:
        raise SceneError(f"{shown}: a model file must end in one of {list(MODEL_SUFFIXES)}")
    problem = _unreadable(path)
    if problem:
        raise SceneError(f"{shown}: {problem}")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    try:
        parser.AddModels(str(path))
        plant.Finalize()
    except RuntimeError as error:  # Drake's message quotes the file; tell only where
        line = re.search(r":(\d+):", str(error))
        raise SceneError(f"{shown}: Drake's Parser refused it" + (f" (line {line.group(1)})" if line else "")) from None
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return scene_from_scene_graph(
        scene_graph, context, exclude=exclude, name=name or _safe_name(path.stem, "model"), path=path, **options
    )


# ------------------------------------------------------------------------------------ into a diagram


class ObstaclePoses(LeafSystem):
    """The poses of a scene's moving obstacles' frames at the context's time (`Obstacle.offset`), for
    `SceneGraph`'s source pose port: output port ``geometry_pose`` (a FramePoseVector)."""

    def __init__(self, frames):
        super().__init__()
        self._frames = list(frames)  # [(Obstacle, FrameId)]
        self.DeclareAbstractOutputPort("geometry_pose", lambda: AbstractValue.Make(FramePoseVector()), self._calc)

    def _calc(self, context, output):
        poses = output.get_mutable_value()
        poses.clear()
        t = context.get_time()
        for obstacle, frame in self._frames:
            poses.set_value(frame, RigidTransform(obstacle.offset(t)))


@dataclass(frozen=True)
class SceneRegistration:
    """What `add_scene_to_diagram` registered: the source, each obstacle's proximity and illustration
    geometry ids, the moving obstacles' frames and the `ObstaclePoses` system driving them (None if none move)."""

    scene_graph: object
    source_id: object
    proximity_ids: dict
    illustration_ids: dict
    frame_ids: dict
    poses: object = None


def _illustration_shape(shape, name):
    """(X, Drake shape) drawing a `Shape`: its primitive, or one in-memory Mesh of its triangle mesh (the
    heightmap's closed solid, a concave mesh itself)."""
    if shape.type in PRIMITIVES:
        return RigidTransform(RotationMatrix(shape.rotation), shape.position), drake_shape(shape)
    mesh = shape_mesh(shape)
    return RigidTransform(), Mesh(InMemoryMesh(mesh_file=MemoryFile(obj_text(mesh.vertices, mesh.faces), ".obj", name)))


def add_scene_to_diagram(
    scene, builder, scene_graph=None, *, source_name=None, proximity_properties=None, illustration=True
):
    """Registers a `Scene`'s obstacles in a user's `SceneGraph`, the way `SceneWorld` does (Sec. 2.10.2).

    Colliding obstacles get the proximity role (``proximity_properties``, default empty) on the same
    pieces as in `SceneWorld` (a heightmap's prisms, a concave mesh's convex pieces, `shape_instances`),
    so the user's distance queries match ours; every obstacle gets an illustration (its colour; one
    mesh for a split shape) unless ``illustration`` is False. Static obstacles are anchored; moving ones
    hang on frames driven by an `ObstaclePoses` system added to ``builder`` and connected. Pairs among the
    scene's own geometries are filtered out. ``scene_graph``: the SceneGraph in ``builder`` (default: its
    only one, or a new one when it has none). Geometry names are ``<scene>::<obstacle>`` (pieces
    ``.../<i>``). Returns a `SceneRegistration`; call before the diagram is built.
    """
    if not isinstance(scene, Scene):
        raise SceneError(f"scene: must be a dgmc_drake Scene, got a {type(scene).__name__}")
    systems = list(builder.GetSystems()) if builder is not None else []
    if scene_graph is None:
        graphs = [s for s in systems if isinstance(s, SceneGraph)]
        if len(graphs) > 1:
            raise SceneError(f"scene_graph: the builder holds {len(graphs)} SceneGraphs; pass the one to use")
        if builder is None:
            raise SceneError("builder: needed to find or add a SceneGraph (got None and no scene_graph)")
        scene_graph = graphs[0] if graphs else builder.AddSystem(SceneGraph())
    elif not isinstance(scene_graph, SceneGraph):
        raise SceneError(f"scene_graph: must be a SceneGraph, got a {type(scene_graph).__name__}")
    elif builder is not None and not any(s is scene_graph for s in systems):
        raise SceneError("scene_graph: is not a system of this builder")
    moving = [o for o in scene.obstacles if o.moving]
    if moving and builder is None:
        raise SceneError(
            f"builder: the scene's moving obstacles ({moving[0].name!r}, ...) need a builder for their pose system"
        )
    properties = ProximityProperties() if proximity_properties is None else proximity_properties
    name = source_name or f"dgmc_drake scene {scene.name}"
    inspector = scene_graph.model_inspector()
    if any(inspector.GetName(s) == name for s in inspector.GetAllSourceIds()):
        raise SceneError(f"source_name: this SceneGraph already has a source named {_safe_name(name, '')!r}")
    pieces = {o.name: shape_instances(o.shape, o.name) for o in scene.obstacles if o.collide}
    count = sum(map(len, pieces.values()))
    if count > limits.MAX_SCENE_PIECES:
        raise SceneError(
            f"{scene.path.name}: its obstacles make {count} convex pieces, more than {limits.MAX_SCENE_PIECES} "
            "(limits.MAX_SCENE_PIECES)"
        )
    source = scene_graph.RegisterSource(name)
    proximity_ids, illustration_ids, frame_ids = {}, {}, {}
    for obstacle in scene.obstacles:
        prefix = f"{scene.name}::{obstacle.name}"
        frame = None
        if obstacle.moving:
            frame = frame_ids[obstacle.name] = scene_graph.RegisterFrame(source, GeometryFrame(prefix))

        def register(instance, frame=frame):
            if frame is None:
                return scene_graph.RegisterAnchoredGeometry(source, instance)
            return scene_graph.RegisterGeometry(source, frame, instance)

        drawn = MakePhongIllustrationProperties(np.asarray(obstacle.color, float))
        both = illustration and obstacle.collide and obstacle.shape.type in PRIMITIVES
        try:
            ids = []
            for X, shape, piece in pieces.get(obstacle.name, ()):
                instance = GeometryInstance(X, shape, prefix if piece == obstacle.name else f"{scene.name}::{piece}")
                instance.set_proximity_properties(properties)
                if both:
                    instance.set_illustration_properties(drawn)
                ids.append(register(instance))
            if obstacle.collide:
                proximity_ids[obstacle.name] = tuple(ids)
            if both:
                illustration_ids[obstacle.name] = tuple(ids)
            elif illustration:
                X, shape = _illustration_shape(obstacle.shape, prefix)
                instance = GeometryInstance(
                    X,
                    shape,
                    prefix if not obstacle.collide or obstacle.shape.type in PRIMITIVES else f"{prefix}::visual",
                )
                instance.set_illustration_properties(drawn)
                illustration_ids[obstacle.name] = (register(instance),)
        except RuntimeError as error:  # a degenerate mesh, a name the SceneGraph already holds
            raise SceneError(
                f"{scene.path.name}: obstacle {obstacle.name!r}: SceneGraph refused its geometry: {error}"
            ) from None
    every = [g for ids in proximity_ids.values() for g in ids]
    if len(every) > 1:
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(every)))
    poses = None
    if moving:
        poses = builder.AddSystem(ObstaclePoses([(o, frame_ids[o.name]) for o in moving]))
        poses.set_name(f"{name} poses")
        builder.Connect(poses.get_output_port(), scene_graph.get_source_pose_port(source))
    return SceneRegistration(scene_graph, source, proximity_ids, illustration_ids, frame_ids, poses)
