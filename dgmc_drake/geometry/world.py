"""A scene in Drake's `SceneGraph`, and signed distances between the vehicle and each obstacle.

`SceneWorld(scene)` registers every colliding obstacle with proximity properties:

- box, sphere, cylinder, capsule, ellipsoid: Drake's primitive of that shape;
- a convex polygon: the convex prism of its extrusion (a `Convex`);
- a heightmap: one `Convex` prism per surface triangle (two per grid cell) down to the solid's base.
  SceneGraph takes a mesh as its convex hull, so the terrain must be split: the union of the prisms is
  exactly the solid under the piecewise-linear surface, and for a vehicle clear of the terrain the
  distance to it is the minimum over its prisms. In penetration that minimum is wrong (each prism
  reports the depth to its internal walls, saturating near the cell size, with a sideways normal), so
  there the distance is the deeper of that and the deepest vehicle vertex's signed distance to the
  plane of the surface triangle under it, n·(v − q) with the upward normal n: a restoring direction
  for infeasible guesses (shallow penetrations keep SceneGraph's answer, exact while one prism's top
  face is the nearest way out);
- a mesh: itself when declared convex, otherwise the hulls of its V-HACD decomposition.

The vehicle's geometry hangs on one frame whose pose is set per query; moving obstacles hang on frames
of their own. Obstacle–obstacle pairs are filtered out, so a query costs only vehicle–obstacle pairs,
and ``max_distance`` (the influence distance) lets SceneGraph's broad phase skip far pieces: pieces
beyond it are never given to GJK.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Convex,
    Cylinder,
    Ellipsoid,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    GeometrySet,
    InMemoryMesh,
    ProximityProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from dgmc_drake import limits
from dgmc_drake.geometry.meshes import convex_pieces, obj_text, shape_mesh, triangulated_height, triangulated_normal
from dgmc_drake.geometry.scene import SceneError
from dgmc_drake.lie import SE2, SE3


@dataclass(frozen=True)
class Proximity:
    """The closest approach of the vehicle to one obstacle.

    distance: signed distance (negative in penetration).
    normal: unit vector in the world frame along which moving the vehicle increases the distance.
    body_point: the vehicle's witness point in its body frame.
    obstacle_point: the obstacle's witness point in the world frame.
    """

    distance: float
    normal: np.ndarray
    body_point: np.ndarray
    obstacle_point: np.ndarray


PRIMITIVES = ("box", "sphere", "cylinder", "capsule", "ellipsoid")
"""The `Shape` types registered as Drake primitives; the others as `Convex` pieces (`shape_instances`)."""


def drake_shape(shape):
    """The Drake primitive of a box/sphere/cylinder/capsule/ellipsoid `Shape`."""
    p = shape.params
    if shape.type == "box":
        return Box(*p["size"])
    if shape.type == "sphere":
        return Sphere(p["radius"])
    if shape.type == "cylinder":
        return Cylinder(p["radius"], p["length"])
    if shape.type == "capsule":
        return Capsule(p["radius"], p["length"])
    if shape.type == "ellipsoid":
        return Ellipsoid(*p["radii"])
    raise ValueError(f"{shape.type} is not a Drake primitive")


def _convex(vertices, faces, name):
    return Convex(InMemoryMesh(mesh_file=MemoryFile(obj_text(vertices, faces), ".obj", name)))


def shape_instances(shape, name):
    """[(X_FG, Drake shape, name)] for a `Shape`: one primitive, or its convex pieces."""
    if shape.type in PRIMITIVES:
        return [(RigidTransform(RotationMatrix(shape.rotation), shape.position), drake_shape(shape), name)]
    return [
        (RigidTransform(), _convex(v, f, f"{name}_{i}"), f"{name}/{i}") for i, (v, f) in enumerate(convex_pieces(shape))
    ]


def polar(R):
    """The rotation nearest to a 3×3 matrix (polar factor, by SVD)."""
    U, _, Vt = np.linalg.svd(R)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


class SceneWorld:
    """A `Scene` loaded into a `SceneGraph` for signed-distance queries against the vehicle.

    Args:
        scene: a `dgmc_drake.geometry.Scene`.
        vehicle_geometry: `Shape`s in the body frame (default: the scene's vehicle geometry).

    Attributes: ``obstacles`` (the colliding obstacles, in query order), ``pieces`` (SceneGraph geometries
    per obstacle), ``scene_graph``, ``diagram``.
    """

    def __init__(self, scene, vehicle_geometry=None):
        self.scene = scene
        geometry = tuple(scene.vehicle_geometry if vehicle_geometry is None else vehicle_geometry)
        if not geometry:
            raise ValueError(f"scene {scene.name!r} gives no vehicle geometry (vehicle.geometry) and none was passed")
        self.vehicle_geometry = geometry
        self.obstacles = scene.colliding
        builder = DiagramBuilder()
        self.scene_graph = sg = builder.AddSystem(SceneGraph())
        properties = ProximityProperties()
        self._source = sg.RegisterSource("scene")
        self._owner = {}
        self.pieces = []
        self._moving = []
        pieces = []
        for obstacle in self.obstacles:
            try:
                pieces.append(shape_instances(obstacle.shape, obstacle.name))
            except RuntimeError as error:  # e.g. a degenerate (flat or co-linear) mesh
                raise SceneError(
                    f"{scene.path.name}: obstacle {obstacle.name!r}: SceneGraph refused its geometry: {error}"
                ) from None
        if sum(map(len, pieces)) > limits.MAX_SCENE_PIECES:  # before any is registered
            raise SceneError(
                f"{scene.path.name}: its obstacles make {sum(map(len, pieces))} convex pieces, more than "
                f"{limits.MAX_SCENE_PIECES} (limits.MAX_SCENE_PIECES)"
            )
        for index, (obstacle, instances) in enumerate(zip(self.obstacles, pieces)):
            frame = None
            if obstacle.moving:
                frame = sg.RegisterFrame(self._source, GeometryFrame(obstacle.name))
                self._moving.append((obstacle, frame))
            try:
                for X, shape, name in instances:
                    instance = GeometryInstance(X, shape, name)
                    instance.set_proximity_properties(properties)
                    if frame is None:
                        gid = sg.RegisterAnchoredGeometry(self._source, instance)
                    else:
                        gid = sg.RegisterGeometry(self._source, frame, instance)
                    self._owner[gid] = index
            except RuntimeError as error:  # e.g. a degenerate (flat or co-linear) mesh
                raise SceneError(
                    f"{scene.path.name}: obstacle {obstacle.name!r}: SceneGraph refused its geometry: {error}"
                ) from None
            self.pieces.append(len(instances))
        self._vehicle_source = sg.RegisterSource("vehicle")
        self._frame = sg.RegisterFrame(self._vehicle_source, GeometryFrame("vehicle"))
        self._vehicle = {}
        self._vertices = np.concatenate([np.asarray(shape_mesh(shape).vertices, float) for shape in geometry])
        for i, shape in enumerate(geometry):
            for X, drake, name in shape_instances(shape, f"vehicle_{i}"):
                instance = GeometryInstance(X, drake, name)
                instance.set_proximity_properties(properties)
                gid = sg.RegisterGeometry(self._vehicle_source, self._frame, instance)
                self._vehicle[gid] = X
        # A broadphase for `first_collision`: axis-aligned boxes round the static obstacles and the radius
        # of a ball round the vehicle. Boxes and polygon prisms are exact in their vertices (SceneGraph
        # takes a prism as the hull of the same vertices), so their boxes get only 1 mm for rounding,
        # far above SceneGraph's distance error (~1e-6 m); the other meshes are tessellations (spheres,
        # cylinders, capsules) or stand in for V-HACD hulls, and their boxes are inflated by 2 %.
        self._vehicle_radius = 1.02 * float(np.linalg.norm(self._vertices, axis=1).max()) + 1e-3
        self._heightmaps = any(o.shape.type == "heightmap" for o in self.obstacles)
        self._broadphase = None
        if not self._moving and not self._heightmaps:
            boxes = []
            for obstacle in self.obstacles:
                V = np.asarray(shape_mesh(obstacle.shape).vertices, float)
                lower, upper = V.min(0), V.max(0)
                exact = obstacle.shape.type in ("box", "polygon")
                pad = (1e-9 if exact else 0.02) * np.linalg.norm(upper - lower) + 1e-3
                boxes.append((lower - pad, upper + pad))
            self._broadphase = (
                np.array([b[0] for b in boxes]).reshape(-1, 3),
                np.array([b[1] for b in boxes]).reshape(-1, 3),
            )
        self.diagram = builder.Build()
        self._context = self.diagram.CreateDefaultContext()
        self._sg_context = sg.GetMyContextFromRoot(self._context)
        if self._owner:
            everything = GeometrySet(list(self._owner))
            sg.collision_filter_manager(self._sg_context).Apply(CollisionFilterDeclaration().ExcludeWithin(everything))
        self._obstacle_speeds = np.zeros(len(self.obstacles))
        for i, obstacle in enumerate(self.obstacles):
            if obstacle.moving:
                legs = np.diff(obstacle.positions, axis=0) / np.diff(obstacle.times)[:, None]
                self._obstacle_speeds[i] = float(np.linalg.norm(legs, axis=1).max())
        self._vehicle_port = sg.get_source_pose_port(self._vehicle_source)
        self._scene_port = sg.get_source_pose_port(self._source)
        self._query_port = sg.get_query_output_port()
        self._time = None
        self.queries = 0

    @property
    def vehicle_radius(self):
        """An upper bound on the distance of any point of the vehicle's geometry from its body origin (m)."""
        return self._vehicle_radius

    @property
    def names(self):
        """Names of the colliding obstacles, in the order `proximities` returns them."""
        return [o.name for o in self.obstacles]

    def pose(self, configuration):
        """(R, p) of the vehicle's body frame in the world for a group element: 4×4 for 3-D scenes; 3×3
        planar (x, y, heading) at the scene's plane height. R is projected onto SO(3) if it is off it."""
        g = np.asarray(configuration, dtype=float)
        R, p = embed(g, self.scene.planar, self.scene.plane_height)
        return R, p

    def _set_time(self, t):
        if not self._moving or t == self._time:
            return
        poses = FramePoseVector()
        for obstacle, frame in self._moving:
            poses.set_value(frame, RigidTransform(obstacle.offset(t)))
        self._scene_port.FixValue(self._sg_context, poses)
        self._time = t

    def proximities(self, R, p, t=0.0, max_distance=np.inf):
        """The `Proximity` of the vehicle at pose (R, p) (R a rotation) to each colliding obstacle at time t,
        or None for obstacles farther than ``max_distance``."""
        self._set_time(float(t))
        poses = FramePoseVector()
        poses.set_value(self._frame, RigidTransform(RotationMatrix(np.asarray(R, float)), np.asarray(p, float)))
        self._vehicle_port.FixValue(self._sg_context, poses)
        query = self._query_port.Eval(self._sg_context)
        self.queries += 1
        limit = float(max_distance) if np.isfinite(max_distance) else np.finfo(float).max
        best = [None] * len(self.obstacles)
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(limit):
            if pair.id_A in self._vehicle:
                vehicle_id, point_vehicle, obstacle_id, point_obstacle, sign = (
                    pair.id_A,
                    pair.p_ACa,
                    pair.id_B,
                    pair.p_BCb,
                    1.0,
                )
            elif pair.id_B in self._vehicle:
                vehicle_id, point_vehicle, obstacle_id, point_obstacle, sign = (
                    pair.id_B,
                    pair.p_BCb,
                    pair.id_A,
                    pair.p_ACa,
                    -1.0,
                )
            else:
                continue
            index = self._owner[obstacle_id]
            if best[index] is not None and best[index].distance <= pair.distance:
                continue
            # nhat_BA_W points from B toward A: moving A along it increases the distance.
            normal = sign * np.asarray(pair.nhat_BA_W)
            body_point = self._vehicle[vehicle_id].multiply(np.asarray(point_vehicle))
            X_WO = query.GetPoseInWorld(obstacle_id)
            best[index] = Proximity(float(pair.distance), normal, body_point, X_WO.multiply(np.asarray(point_obstacle)))
        for index, found in enumerate(best):
            if found is not None and found.distance < 0 and self.obstacles[index].shape.type == "heightmap":
                depth = self._terrain_depth(self.obstacles[index].shape.params, R, p)
                if depth is not None and depth.distance < found.distance:
                    best[index] = depth
        return best

    def _terrain_depth(self, params, R, p):
        """The deepest vehicle vertex's signed distance to the surface plane under it (None when every
        vertex is above the surface or off the grid: then SceneGraph's answer stands)."""
        V = self._vertices @ np.asarray(R, float).T + np.asarray(p, float)
        z = triangulated_height(params, V[:, 0], V[:, 1])
        n = triangulated_normal(params, V[:, 0], V[:, 1])
        depth = n[:, 2] * (V[:, 2] - z)
        if not np.any(depth < 0):
            return None
        k = int(np.nanargmin(depth))
        return Proximity(float(depth[k]), n[k], self._vertices[k].copy(), V[k] - depth[k] * n[k])

    def clearance(self, configuration, t=0.0):
        """The smallest signed distance from the vehicle at a configuration to any colliding obstacle."""
        R, p = self.pose(configuration)
        found = [c.distance for c in self.proximities(R, p, t) if c is not None]
        return min(found) if found else np.inf

    @property
    def obstacle_speeds(self):
        """Each colliding obstacle's largest speed (m/s): the steepest leg of its waypoints (0 for a static one)."""
        return self._obstacle_speeds.copy()

    def first_collision(self, configurations, margin=0.0, times=None, *, path=None):
        """The index of the first configuration whose clearance is below ``margin`` (m), or None when all
        keep it. Queries stop at the first hit and only look as far as they must (SceneGraph's broadphase
        skips far pairs): the fast test a planner runs on every primitive it places.

        ``path`` ("exp" or "cay"; None: the configurations alone) joins consecutive configurations by the
        vehicle's own segment g_k τ(s ζ_k), ζ_k = τ⁻¹(g_k⁻¹ g_{k+1}), s ∈ [0, 1] (2.9), and None then means
        the whole path keeps the margin: each segment is certified by `certify_segment`; the index of the first
        segment it cannot certify is returned (k for the segment from k to k + 1)."""
        margin = float(margin)
        G = np.asarray(configurations, dtype=float)
        count = len(G)
        if not count:
            return None
        times = np.zeros(count) if times is None else np.asarray(times, float)
        planar, height = self.scene.planar, self.scene.plane_height
        if G.shape[1:] != ((3, 3) if planar else (4, 4)):
            embed_affine(G[0], planar, height)  # its error names the expected shape
        if path is not None and path not in ("exp", "cay"):
            raise ValueError(f"path must be 'exp', 'cay' or None, got {path!r}")
        reach = np.zeros(count)  # how far beyond the vehicle's ball knot k's check must look
        if path is not None and count > 1:
            group = SE2 if planar else SE3
            tau = group.unchecked.tau(path)
            zeta = segment_twists(group, path, G)
            travel = self._travel(zeta, np.diff(times))
            reach[:-1] = travel
        candidates = set(self._near(G, margin + reach))
        limit = margin + 1e-9
        clearances = {}

        def clearance(k):
            if k not in clearances:
                clearances[k] = self._clearance_within(G[k], times[k], limit + reach[k] if path is not None else limit)
            return clearances[k]

        for k in range(count):
            near = k in candidates
            if near and clearance(k) < margin:
                return k
            if path is None or k == count - 1 or not near:
                continue  # a segment whose start's ball, grown by its travel, clears every obstacle box is free
            if clearance(k + 1) < margin:
                return k + 1
            if not self.certify_segment(
                G[k], zeta[k], tau, (times[k], times[k + 1]), travel[k], margin, (clearances[k], clearances[k + 1])
            ):
                return k
        return None

    MAX_BISECTIONS = 10
    """Depth of `certify_segment`'s bisection: a segment not certified at 2⁻¹⁰ of its length counts as colliding."""

    def certify_segment(self, g, zeta, tau, times, travel, margin, ends):
        """True when the segment s ↦ g τ(s ζ), s ∈ [0, 1], keeps ``margin`` from every obstacle. No body point
        moves farther than ``travel`` (m: h(r|ω| + |v|), plus the obstacles' own travel, see `_travel`) over it, and
        the signed distance is 1-Lipschitz in that motion, so on [s₀, s₁] with clearances c₀, c₁ at its ends
        the clearance is at least (c₀ + c₁ − (s₁ − s₀)·travel)/2; intervals where that bound is below the
        margin are bisected (at most `MAX_BISECTIONS` deep, else False: never a false "free"). ``ends`` are
        the clearances at s = 0 and 1 (capped values are lower bounds, which keeps the certificate sound)."""
        stack = [(0.0, 1.0, ends[0], ends[1], 0)]
        t0, t1 = times
        limit = margin + travel + 1e-9
        while stack:
            s0, s1, c0, c1, depth = stack.pop()
            if c0 + c1 - (s1 - s0) * travel >= 2 * margin:
                continue
            if depth >= self.MAX_BISECTIONS:
                return False
            s = 0.5 * (s0 + s1)
            c = self._clearance_within(g @ tau.tau(s * zeta), t0 + s * (t1 - t0), limit)
            if c < margin:
                return False
            stack.extend([(s0, s, c0, c, depth + 1), (s, s1, c, c1, depth + 1)])
        return True

    def _travel(self, zeta, durations):
        """How far any body point moves along each segment g τ(s ζ) (r|ω| + |v|: for exp the body velocity is ζ;
        for cay its angular and linear parts are no longer than ω and v), plus the fastest obstacle's travel."""
        zeta = np.asarray(zeta, float)
        if self.scene.planar:
            w, v = np.abs(zeta[:, 0]), np.linalg.norm(zeta[:, 1:3], axis=1)
        else:
            w, v = np.linalg.norm(zeta[:, :3], axis=1), np.linalg.norm(zeta[:, 3:6], axis=1)
        return self._vehicle_radius * w + v + self._obstacle_speeds.max(initial=0.0) * np.abs(durations)

    def _near(self, G, reach):
        """The indices of the configurations whose ball round the vehicle, grown by ``reach`` (per configuration),
        comes near an obstacle's box (every one when the scene has no static broadphase)."""
        count = len(G)
        if self._broadphase is None:
            return range(count)
        if self.scene.planar:
            points = np.column_stack([G[:, 0, 2], G[:, 1, 2], np.full(count, self.scene.plane_height)])
        else:
            points = G[:, :3, 3]
        lower, upper = self._broadphase
        gap = np.maximum(np.maximum(lower[None] - points[:, None], points[:, None] - upper[None]), 0.0)
        return np.flatnonzero(
            np.any(np.einsum("kbi,kbi->kb", gap, gap) <= (self._vehicle_radius + reach[:, None]) ** 2, axis=1)
        ).tolist()

    def _clearance_within(self, g, t, limit):
        """min(the clearance at configuration g and time t, ``limit``): pairs beyond the limit are never computed."""
        planar, height = self.scene.planar, self.scene.plane_height
        if planar:
            R, p = embed_affine(g, True, height)
        else:
            R, p = g[:3, :3], g[:3, 3]
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-9:  # off the group: project (rare)
            R = polar(R)
        if self._heightmaps:  # the terrain's deepest-vertex rule lives in proximities
            return min([c.distance for c in self.proximities(R, p, t, max_distance=limit) if c is not None] + [limit])
        self._set_time(float(t))
        poses = FramePoseVector()
        poses.set_value(self._frame, RigidTransform(RotationMatrix(R), p))
        self._vehicle_port.FixValue(self._sg_context, poses)
        self.queries += 1
        vehicle, best = self._vehicle, limit
        for pair in self._query_port.Eval(self._sg_context).ComputeSignedDistancePairwiseClosestPoints(limit):
            if (pair.id_A in vehicle) != (pair.id_B in vehicle):
                best = min(best, pair.distance)
        return best

    def min_clearance(self, configurations, times=None):
        """min over knots of `clearance` (times default to 0 — give them when obstacles move). Past the first
        knot a query looks only as far as the smallest clearance so far: SceneGraph's broadphase skips the rest."""
        times = np.zeros(len(configurations)) if times is None else np.asarray(times, float)
        best = np.inf
        for g, t in zip(configurations, times):
            R, p = self.pose(g)
            limit = max(best, 0.0) + 1e-9 if np.isfinite(best) else np.inf
            found = [c.distance for c in self.proximities(R, p, t, limit) if c is not None]
            best = min([best] + found)
        return float(best)


def segment_twists(group, map_name, configurations):
    """hξ_k = τ⁻¹(g_k⁻¹ g_{k+1}) for consecutive configurations g_0..g_N ((N, k)): the step of the segment
    g_k τ(s hξ_k) that joins g_k to g_{k+1} with the map τ named ``map_name``."""
    if map_name not in ("cay", "exp"):
        raise ValueError(f"map_name must be 'cay' or 'exp', got {map_name!r}")
    g = np.asarray(configurations, float)
    if g.ndim != 3 or g.shape[1:] != (group.n, group.n) or len(g) < 2 or not np.all(np.isfinite(g)):
        raise ValueError(
            f"configurations must be two or more finite {group.n}×{group.n} {group.name} elements, got shape {g.shape}"
        )
    return group.unchecked.tau(map_name).inv(group.unchecked.inverse(g[:-1]) @ g[1:])


def embed(g, planar, plane_height=0.0):
    """(R, p): the body frame in the world of an SE(3) (4×4) or planar SE(2) (3×3) element; R projected
    onto SO(3) when the element is off the group."""
    R, p = embed_affine(g, planar, plane_height)
    return polar(R), p


def embed_affine(g, planar, plane_height=0.0):
    """(R, p) linearly from the entries of g (no projection): the map the distance gradient differentiates."""
    g = np.asarray(g)
    if planar:
        if g.shape != (3, 3):
            raise ValueError(f"a planar scene takes 3×3 SE(2) configurations, got shape {g.shape}")
        R = np.eye(3, dtype=g.dtype)
        R[:2, :2] = g[:2, :2]
        return R, np.array([g[0, 2], g[1, 2], plane_height], dtype=g.dtype)
    if g.shape != (4, 4):
        raise ValueError(f"a 3-D scene takes 4×4 SE(3) configurations, got shape {g.shape}")
    return g[:3, :3].copy(), g[:3, 3].copy()
