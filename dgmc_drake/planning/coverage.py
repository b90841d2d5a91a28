"""Optimal coverage (thesis Sec. 4.5.2, Fig. 4.8): a vehicle with a circular sensor of radius R that sees
everything not hidden by obstacles; maximise the area covered within a time horizon.

Visibility (`visible_region`) is exact for polygonal obstacles: the region seen from a point p within
radius R is the polygon through the nearest hits of rays cast at every obstacle vertex's angle (and
just beside it), at every angle where an obstacle edge crosses the sensor circle, and at ``arc_steps``
evenly spread angles; between two consecutive rays the boundary is the obstacle edge they both hit
(straight, exact) or the sensor circle, which is replaced by its chord (so the region is under-estimated
by at most the circular segments of ``arc_steps`` sides). Obstacles are the scene's colliding ones,
as their footprints in the plane (`footprints`). Areas, unions and differences are shapely's.

`CoveragePlanner` is the roadmap of Sec. 4.5.2: a tree whose nodes each store the region covered by the
whole trajectory to them (the cost depends on the whole trajectory, so nodes are not merged). New
primitives add the sensor's view at every ``sensor_stride``-th knot. The best node is the one with the
largest covered area reached within the horizon; a node is pruned when even an optimistic bound (its
area plus 2 R v_max times the time left, capped by the free area) cannot beat the best. Extension: RRT
towards samples from the nearest live node (exploration), or, with probability ``exploit``, from the
node with the largest optimistic bound.
"""

from dataclasses import dataclass, field

import numpy as np

from dgmc_drake import checks
from dgmc_drake.planning.anytime import AnytimePlanner, CoverageImprovement


def footprints(scene):
    """The colliding obstacles' footprints in the plane as shapely polygons (their meshes' convex
    hulls projected; boxes and polygon prisms exactly)."""
    from shapely.geometry import MultiPoint

    from dgmc_drake.geometry.meshes import shape_mesh

    out = []
    for obstacle in scene.colliding:
        if obstacle.moving:
            raise ValueError(f"coverage needs static obstacles; {obstacle.name!r} moves")
        if obstacle.shape.type == "heightmap":
            raise ValueError(f"coverage needs planar obstacles; {obstacle.name!r} is a heightmap")
        vertices = np.asarray(shape_mesh(obstacle.shape).vertices, float)[:, :2]
        out.append(MultiPoint([tuple(v) for v in vertices]).convex_hull)
    return out


def _edges(polygons):
    segments = []
    for polygon in polygons:
        ring = np.asarray(polygon.exterior.coords, float)
        segments += [(ring[i], ring[i + 1]) for i in range(len(ring) - 1)]
    return np.array(segments).reshape(-1, 2, 2)


def visible_region(point, radius, polygons, arc_steps=64, edges=None):
    """The region seen from ``point`` within ``radius`` among obstacle ``polygons`` (module docstring),
    as a shapely Polygon (empty if the point is inside an obstacle)."""
    from shapely.geometry import Point, Polygon

    p = np.asarray(point, dtype=float)[:2]
    radius = checks.positive(radius, "sensor radius")
    if any(poly.contains(Point(*p)) for poly in polygons):
        return Polygon()
    E = _edges(polygons) if edges is None else edges
    angles = list(np.linspace(-np.pi, np.pi, arc_steps, endpoint=False))
    if len(E):
        a, b = E[:, 0] - p, E[:, 1] - p
        for v in np.concatenate([a, b]):
            if np.hypot(*v) <= radius * 1.001:
                theta = np.arctan2(v[1], v[0])
                angles += [theta - 1e-7, theta, theta + 1e-7]
        # where edges cross the sensor circle: |a + s(b − a)| = R
        d = b - a
        A, B, C = (d * d).sum(1), 2 * (a * d).sum(1), (a * a).sum(1) - radius**2
        disc = B * B - 4 * A * C
        for k in np.nonzero((disc >= 0) & (A > 0))[0]:
            for s in ((-B[k] - np.sqrt(disc[k])) / (2 * A[k]), (-B[k] + np.sqrt(disc[k])) / (2 * A[k])):
                if 0 <= s <= 1:
                    q = a[k] + s * d[k]
                    theta = np.arctan2(q[1], q[0])
                    angles += [theta - 1e-7, theta + 1e-7]
    angles = np.unique(np.mod(np.asarray(angles) + np.pi, 2 * np.pi) - np.pi)
    directions = np.stack([np.cos(angles), np.sin(angles)], 1)
    reach = np.full(len(angles), radius)
    if len(E):
        # ray p + t u against segment a + s (b − a): solve [u, −(b − a)] (t, s) = a
        u = directions[:, None, :]
        a, d = (E[:, 0] - p)[None], (E[:, 1] - E[:, 0])[None]
        det = -u[..., 0] * d[..., 1] + u[..., 1] * d[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (-a[..., 0] * d[..., 1] + a[..., 1] * d[..., 0]) / det
            s = (u[..., 0] * a[..., 1] - u[..., 1] * a[..., 0]) / det
        hit = (np.abs(det) > 1e-14) & (t >= 0) & (s >= -1e-12) & (s <= 1 + 1e-12)
        t = np.where(hit, t, np.inf)
        reach = np.minimum(reach, t.min(axis=1))
    ring = p + directions * reach[:, None]
    region = Polygon(ring)
    return region if region.is_valid else region.buffer(0)


@dataclass
class CoverageNode:
    pose: np.ndarray
    trim: str
    time: float
    covered: object = field(repr=False)
    area: float
    parent: int = None
    edge: tuple = ()
    alive: bool = True


class CoveragePlanner(AnytimePlanner):
    """Maximum coverage within a horizon over a `PrimitiveLibrary` in a planar `SceneWorld` (module
    docstring).

    Args:
        library, world: as `Planner`.
        start: the start pose (an element of G'); start_trim: its trim (default "rest").
        sensor_radius: R, m (> 0). horizon: the time horizon, s (≥ the shortest primitive).
        seed, margin, bounds: as `Planner`. sensor_stride: knots between sensor views along a primitive.
        arc_steps: sides of the sensor circle's polygon. exploit: probability of extending the most
        promising node rather than the nearest. max_sequence: primitives per extension.
    """

    takes_cost_target = False

    def __init__(
        self,
        library,
        world,
        start,
        *,
        sensor_radius,
        horizon,
        start_trim="rest",
        seed=0,
        margin=0.1,
        bounds=None,
        sensor_stride=5,
        arc_steps=48,
        exploit=0.5,
        max_sequence=4,
    ):
        from dgmc_drake.planning.roadmap import GoalRegion, Planner

        if not world.scene.planar:
            raise ValueError(f"coverage is planar; scene {world.scene.name!r} is 3-D")
        self.sensor_radius = checks.positive(sensor_radius, "sensor_radius")
        shortest = min(p.duration for p in library.primitives)
        horizon = float(horizon)
        if not horizon >= shortest:
            raise ValueError(f"horizon {horizon:g} s is shorter than the shortest primitive ({shortest:g} s)")
        self.horizon = horizon
        self.sensor_stride = checks.positive_integer(sensor_stride, "sensor_stride")
        self.arc_steps = checks.positive_integer(arc_steps, "arc_steps")
        self.exploit = checks.fraction(exploit, "exploit")
        # the base planner supplies sampling, greedy sequencing and collision checks
        dummy = GoalRegion(np.asarray(start)[:2, -1], 1.0, (start_trim,))
        self.base = Planner(
            library,
            world,
            start,
            dummy,
            start_trim=start_trim,
            seed=seed,
            margin=margin,
            bounds=bounds,
            max_sequence=max_sequence,
            objective="time",
        )
        self.library, self.world, self.model = library, world, library.model
        from shapely.geometry import box
        from shapely.ops import unary_union

        self.obstacles = footprints(world.scene)
        self._edges = _edges(self.obstacles)
        lower, upper = self.base.lower, self.base.upper
        self.workspace = (
            box(lower[0], lower[1], upper[0], upper[1]).difference(unary_union(self.obstacles))
            if self.obstacles
            else box(lower[0], lower[1], upper[0], upper[1])
        )
        self.free_area = float(self.workspace.area)
        start = np.asarray(start, dtype=float)
        covered = self._view([self.model.position(start)])
        self.nodes = [CoverageNode(start, start_trim, 0.0, covered, float(covered.area))]
        self.best = 0
        self.history = [CoverageImprovement(0.0, self.nodes[0].area, 1)]
        self.iterations = 0

    # ---------------------------------------------------------------- pieces
    def _view(self, positions):
        from shapely.ops import unary_union

        views = [visible_region(p, self.sensor_radius, self.obstacles, self.arc_steps, self._edges) for p in positions]
        return unary_union(views).intersection(self.workspace)

    def _bound(self, node):
        """An optimistic final area: the sensor sweeps at most 2 R v_max per second of the time left."""
        gain = 2 * self.sensor_radius * self.base._speed * max(self.horizon - node.time, 0.0)
        return min(node.area + gain, self.free_area)

    def view_positions(self, pose, sequence):
        """Where the sensor views are taken along the placed primitives of ``sequence`` from ``pose``:
        every sensor_stride-th knot and each primitive's end."""
        model, library = self.model, self.library
        positions = []
        for i in sequence:
            p = library.primitives[i]
            xy = model.position(model.configuration(model.place(pose, p.states)))
            positions += list(xy[self.sensor_stride :: self.sensor_stride]) + [xy[-1]]
            pose = pose @ p.displacement
        return positions

    def plan_views(self, plan):
        """The sensor positions of a plan from this planner: its start and every segment's views."""
        out = [self.model.position(plan.segments[0][0])] if plan.segments else [self.model.position(self.nodes[0].pose)]
        for pose, i, _ in plan.segments:
            out += self.view_positions(pose, [i])
        return np.array(out)

    def covered_along(self, pose, sequence, covered):
        """The region covered after placing the primitives of ``sequence`` from ``pose``, adding the view
        at every sensor_stride-th knot and at each primitive's end."""
        from shapely.ops import unary_union

        return unary_union([covered, self._view(self.view_positions(pose, sequence))])

    def area_along(self, plan=None):
        """(mission times, covered area) along a plan from this planner (default the best): the start's
        view at t = 0, then the area after each primitive's views are added, at the primitive's end. The
        regions are re-unioned primitive by primitive, so the last area equals the node's (up to
        round-off) however the tree grouped the primitives into extensions."""
        plan = self.plan() if plan is None else plan
        covered = self.nodes[0].covered
        times, areas = [0.0], [float(covered.area)]
        for pose, i, _ in plan.segments:
            covered = self.covered_along(pose, [i], covered)
            times.append(times[-1] + self.library.primitives[i].duration)
            areas.append(float(covered.area))
        return np.array(times), np.array(areas)

    # ---------------------------------------------------------------- the loop
    def step(self):
        self.iterations += 1
        base, rng = self.base, self.base.rng
        target = base._sample()
        alive = [k for k, n in enumerate(self.nodes) if n.alive and n.time < self.horizon]
        if not alive:
            return False
        if rng.random() < self.exploit:
            index = max(alive, key=lambda k: self._bound(self.nodes[k]))
        else:
            positions = np.array([self.model.position(self.nodes[k].pose) for k in alive])
            index = alive[int(np.argmin(np.linalg.norm(positions - target, axis=1)))]
        node = self.nodes[index]
        from dgmc_drake.planning.roadmap import Node

        sequence, pose, trim, _ = base.extend(Node(node.pose, node.trim, 0.0, node.time), target)
        # keep the prefix that fits in the horizon
        kept, t = [], node.time
        for i in sequence:
            if t + self.library.primitives[i].duration > self.horizon + 1e-9:
                break
            kept.append(i)
            t += self.library.primitives[i].duration
        if not kept:
            return False
        pose = node.pose
        for i in kept:
            pose = pose @ self.library.primitives[i].displacement
        trim = self.library.primitives[kept[-1]].end
        covered = self.covered_along(node.pose, kept, node.covered)
        self.nodes.append(CoverageNode(pose, trim, t, covered, float(covered.area), index, tuple(kept)))
        new = len(self.nodes) - 1
        if self.nodes[new].area > self.nodes[self.best].area:
            self.best = new
            self.history.append(CoverageImprovement(self._clock(), self.nodes[new].area, len(self.nodes)))
            bound = self.nodes[new].area
            for n in self.nodes:
                if self._bound(n) <= bound and n is not self.nodes[new]:
                    n.alive = False
            return True
        return False

    def result(self):
        """The best `Plan`: the path to the node with the largest covered area."""
        return self.plan()

    def best_cost(self):
        return -self.nodes[self.best].area

    def plan(self, index=None):
        """The `Plan` to a node (default the best); its ``cost`` is minus the covered area."""
        from dgmc_drake.planning.roadmap import Plan, path_segments

        index = self.best if index is None else index
        segments = path_segments(self.library, self.nodes, index)
        return Plan(self.library, segments, -self.nodes[index].area, len(self.nodes), self._elapsed)

    @property
    def best_area(self):
        return self.nodes[self.best].area

    @property
    def best_covered(self):
        return self.nodes[self.best].covered
