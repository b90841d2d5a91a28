"""Scene files: a small YAML format for worlds, vehicle geometry and boundary states.

A scene file is read with ``yaml.safe_load`` only (no tags, no code). Every key is checked; a malformed
scene raises one `SceneError` naming the file and the key, e.g. ``canyon.yaml: obstacles[2].size: ...``.
Relative file paths (meshes, height grids) resolve against the scene file's folder.

Format (SI units, z up; every key but ``obstacles`` is optional)::

    name: canyon                      # default: the file's stem
    description: free text
    planar: false                     # true: poses are (x, y, heading); the vehicle moves at plane_height
    plane_height: 0.0                 # z of a planar vehicle's body frame (default 0)
    bounds: {lower: [x, y, z], upper: [x, y, z]}      # the workspace (for planners and views)
    obstacles:                        # a list; each entry has a type and that type's keys
      - name: peak                    # unique; default "<type><index>"
        type: box                     # box | sphere | cylinder | capsule | polygon | mesh | heightmap
        size: [sx, sy, sz]            #   box: full side lengths
        radius: 1.0                   #   sphere, cylinder, capsule
        length: 2.0                   #   cylinder, capsule: along the local z axis
        vertices: [[x, y], ...]       #   polygon: a convex polygon (counter-clockwise or not) ...
        z: [z_min, z_max]             #   ... extruded between these heights
        file: rock.obj                #   mesh: an OBJ (or anything trimesh reads), with
        scale: 1.0                    #     a uniform scale and
        convex: true                  #     convex: true (Drake uses its hull) or false (split by V-HACD)
        heights: canyon_heights.csv   #   heightmap: a grid z[i][j] at (x0 + i·resolution, y0 + j·resolution),
        resolution: 2.0               #     inline as a list of rows or a .csv / .npy file,
        origin: [x0, y0]              #     with its corner and
        base: -2.0                    #     the floor of the solid (below every height)
        position: [x, y, z]           # pose of box/sphere/cylinder/capsule/mesh (default origin)
        rpy: [roll, pitch, yaw]       # radians (default 0)
        color: [r, g, b, a]           # display colour, each in [0, 1]
        collide: true                 # false: drawn only (a goal region, a landmark)
        waypoints:                    # a moving obstacle translates by position(t) − position(t0), linear
          time: [t0, t1, ...]         #   between these times and held outside them; its geometry as written
          position: [[x, y, z], ...]  #   is its pose at t0 (a posed shape's position defaults to position[0])
    vehicle:
      geometry: [ {type: box, size: [...], position: [...], rpy: [...]} ]   # in the body frame (any
                                      #   type but heightmap; a polygon's z is along the body z axis)
      color: [r, g, b, a]
    start: {position: [x, y, z], rpy: [r, p, y], velocity: [ω, v]}          # planar: position [x, y],
    goal:  {position: [x, y, z], rpy: [r, p, y], velocity: [ω, v]}          #   heading θ, velocity [ω, vx, vy]
    guide: [[x, y, z], ...]           # via points for initial guesses (optional)
    beacons:                          # static beacons a vehicle without GPS measures its position from:
      - position: [x, y, z]           #   where it stands (planar: [x, y]),
        range: 15.0                   #   how far it is heard (m, positive),
        noise: 0.1                    #   the measurement's standard deviation next to it (m, ≥ 0) and
        noise_slope: 0.02             #   its growth per metre of distance (≥ 0): σ(d) = noise + noise_slope·d

Built-in scenes live in the package's ``scenes`` folder: `load_scene("canyon")` finds them by name.
"""

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

OBSTACLE_TYPES = ("box", "sphere", "cylinder", "capsule", "polygon", "mesh", "heightmap")
SHAPE_KEYS = {
    "box": {"size"}, "sphere": {"radius"}, "cylinder": {"radius", "length"}, "capsule": {"radius", "length"},
    "polygon": {"vertices", "z"}, "mesh": {"file"}, "heightmap": {"heights", "resolution"},
}
OPTIONAL_KEYS = {
    "box": set(), "sphere": set(), "cylinder": set(), "capsule": set(), "polygon": set(), "mesh": {"scale", "convex"},
    "heightmap": {"origin", "base"},
}
POSED = ("box", "sphere", "cylinder", "capsule", "mesh")
COMMON_KEYS = {"name", "type", "color", "collide", "waypoints"}
DEFAULT_OBSTACLE_COLOR = (0.6, 0.55, 0.5, 1.0)
DEFAULT_VEHICLE_COLOR = (0.9, 0.45, 0.1, 1.0)


def scenes_folder():
    """The folder of the built-in scenes (the project's top-level ``scenes/``, installed with the package)."""
    import dgmc_drake.scenes

    return Path(dgmc_drake.scenes.__file__).parent


def builtin_scenes():
    """Names of the built-in scenes."""
    return sorted(p.stem for p in scenes_folder().glob("*.yaml"))


class SceneError(ValueError):
    """A malformed scene file; the message names the file and the key."""


@dataclass(frozen=True)
class Shape:
    """One convex-or-declared shape: ``type`` and its parameters, posed by (position, rotation)."""
    type: str
    params: dict
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))


@dataclass(frozen=True)
class Obstacle:
    """A scene obstacle. ``shape`` holds its geometry (in the world frame, or relative to its moving frame
    for obstacles with waypoints); ``times``/``positions`` are its waypoints (None when static)."""
    name: str
    shape: Shape
    color: tuple
    collide: bool = True
    times: np.ndarray = None
    positions: np.ndarray = None

    @property
    def moving(self):
        return self.times is not None

    def offset(self, t):
        """The obstacle's displacement at time t (zero for a static one; waypoints linear in between)."""
        if not self.moving:
            return np.zeros(3)
        return np.array([np.interp(t, self.times, self.positions[:, i]) for i in range(3)]) - self.positions[0]

    def velocity(self, t):
        """d offset/dt at time t (zero outside the waypoints' span)."""
        if not self.moving or t < self.times[0] or t >= self.times[-1]:
            return np.zeros(3)
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        return (self.positions[i + 1] - self.positions[i]) / (self.times[i + 1] - self.times[i])


@dataclass(frozen=True)
class State:
    """A boundary state: a group element (4×4 for 3-D scenes, 3×3 planar) and a body velocity (or None)."""
    configuration: np.ndarray
    velocity: np.ndarray = None


@dataclass(frozen=True)
class Beacon:
    """A static beacon: heard within ``range`` of ``position``, measuring the vehicle's position with
    standard deviation σ(d) = ``noise`` + ``noise_slope``·d at distance d."""
    position: np.ndarray
    range: float
    noise: float
    noise_slope: float = 0.0

    def sigma(self, distance):
        """σ(d) (m) at distance(s) d."""
        return self.noise + self.noise_slope * np.asarray(distance, dtype=float)


@dataclass(frozen=True)
class Scene:
    """A loaded scene (see the module docstring for the file format)."""
    name: str
    path: Path
    description: str
    planar: bool
    plane_height: float
    obstacles: tuple
    vehicle_geometry: tuple
    vehicle_color: tuple
    start: State = None
    goal: State = None
    guide: np.ndarray = None
    lower: np.ndarray = None
    upper: np.ndarray = None
    beacons: tuple = ()

    @property
    def colliding(self):
        """The obstacles that take part in distance queries."""
        return tuple(o for o in self.obstacles if o.collide)

    def obstacle(self, name):
        for o in self.obstacles:
            if o.name == name:
                return o
        raise KeyError(f"scene {self.name!r} has no obstacle named {name!r}; it has {[o.name for o in self.obstacles]}")


def load_scene(source, vehicle_geometry=None):
    """Loads a scene from a built-in name (``builtin_scenes()``) or a path to a YAML file.

    ``vehicle_geometry`` (a list of geometry entries in the file's format) overrides the scene's.
    Raises `SceneError` naming the file and the key when the scene is malformed.
    """
    path = Path(source)
    if path.suffix not in (".yaml", ".yml"):
        candidate = scenes_folder() / f"{source}.yaml"
        if not candidate.exists():
            raise SceneError(f"unknown scene {str(source)!r}: not a .yaml path, and the built-in scenes are {builtin_scenes()}")
        path = candidate
    if not path.is_file():
        raise SceneError(f"{path}: scene file not found")
    import yaml

    try:
        with open(path) as stream:
            data = yaml.safe_load(stream)
    except yaml.YAMLError as error:
        raise SceneError(f"{path}: not valid YAML: {error}") from None
    return _Parser(path).scene(data, vehicle_geometry)


class _Parser:
    def __init__(self, path):
        self.path = Path(path)

    def fail(self, key, message):
        raise SceneError(f"{self.path.name}: {key}: {message}")

    def mapping(self, value, key, allowed, required=()):
        if not isinstance(value, dict):
            self.fail(key, f"must be a mapping, got {type(value).__name__}")
        for name in value:
            if name not in allowed:
                self.fail(f"{key}.{name}" if key else name, f"unknown key; allowed: {sorted(allowed)}")
        for name in required:
            if name not in value:
                self.fail(key or "scene", f"missing required key {name!r}")
        return value

    def number(self, value, key, positive=False):
        try:
            finite = not isinstance(value, bool) and isinstance(value, (int, float)) and bool(np.isfinite(float(value)))
        except (TypeError, OverflowError):
            finite = False
        if not finite:
            self.fail(key, f"must be a finite number, got {str(value)[:40]}")
        if positive and not value > 0:
            self.fail(key, f"must be positive, got {value!r}")
        return float(value)

    def vector(self, value, key, size=None, positive=False):
        if not isinstance(value, (list, tuple)):
            self.fail(key, f"must be a list of numbers, got {value!r}")
        out = np.array([self.number(v, f"{key}[{i}]", positive) for i, v in enumerate(value)])
        if size is not None and len(out) != size:
            self.fail(key, f"must have {size} entries, got {len(out)}")
        return out

    def color(self, value, key, default):
        if value is None:
            return tuple(default)
        c = self.vector(value, key)
        if len(c) not in (3, 4) or np.any(c < 0) or np.any(c > 1):
            self.fail(key, f"must be [r, g, b] or [r, g, b, a] with entries in [0, 1], got {value!r}")
        return tuple(c) + ((1.0,) if len(c) == 3 else ())

    def scene(self, data, vehicle_geometry):
        allowed = {"name", "description", "planar", "plane_height", "bounds", "obstacles", "vehicle", "start", "goal", "guide", "beacons"}
        data = self.mapping(data, "", allowed, required=("obstacles",))
        planar = data.get("planar", False)
        if not isinstance(planar, bool):
            self.fail("planar", f"must be true or false, got {planar!r}")
        plane_height = self.number(data.get("plane_height", 0.0), "plane_height")
        obstacles_data = data["obstacles"]
        if not isinstance(obstacles_data, list):
            self.fail("obstacles", f"must be a list, got {type(obstacles_data).__name__}")
        obstacles = tuple(self.obstacle(entry, f"obstacles[{i}]", i) for i, entry in enumerate(obstacles_data))
        names = [o.name for o in obstacles]
        for i, name in enumerate(names):
            if name in names[:i]:
                self.fail(f"obstacles[{i}].name", f"duplicate name {name!r}")
        vehicle = self.mapping(data["vehicle"], "vehicle", {"geometry", "color"}) if "vehicle" in data else {}
        geometry = vehicle_geometry if vehicle_geometry is not None else vehicle.get("geometry", [])
        if not isinstance(geometry, list):
            self.fail("vehicle.geometry", f"must be a list, got {type(geometry).__name__}")
        shapes = tuple(self.shape(g, f"vehicle.geometry[{i}]", vehicle_shape=True) for i, g in enumerate(geometry))
        lower = upper = None
        if "bounds" in data:
            bounds = self.mapping(data["bounds"], "bounds", {"lower", "upper"}, required=("lower", "upper"))
            size = 2 if planar else 3
            lower, upper = self.vector(bounds["lower"], "bounds.lower", size), self.vector(bounds["upper"], "bounds.upper", size)
            if np.any(lower >= upper):
                self.fail("bounds", f"lower {lower.tolist()} must be below upper {upper.tolist()}")
        guide = None
        if "guide" in data:
            if not isinstance(data["guide"], list):
                self.fail("guide", "must be a list of points")
            guide = np.array([self.vector(p, f"guide[{i}]", 2 if planar else 3) for i, p in enumerate(data["guide"])]).reshape(-1, 2 if planar else 3)
        description = data.get("description", "")
        if not isinstance(description, str):
            self.fail("description", "must be a string")
        name = data.get("name", self.path.stem)
        if not isinstance(name, str) or not name:
            self.fail("name", f"must be a non-empty string, got {name!r}")
        return Scene(name=name, path=self.path, description=description, planar=planar,
                     plane_height=plane_height, obstacles=obstacles, vehicle_geometry=shapes,
                     vehicle_color=self.color(vehicle.get("color"), "vehicle.color", DEFAULT_VEHICLE_COLOR),
                     start=self.state(data.get("start"), "start", planar),
                     goal=self.state(data.get("goal"), "goal", planar), guide=guide, lower=lower, upper=upper,
                     beacons=self.beacons(data.get("beacons", []), planar))

    def beacons(self, value, planar):
        if not isinstance(value, list):
            self.fail("beacons", f"must be a list, got {type(value).__name__}")
        out = []
        for i, entry in enumerate(value):
            key = f"beacons[{i}]"
            entry = self.mapping(entry, key, {"position", "range", "noise", "noise_slope"}, required=("position", "range", "noise"))
            position = self.vector(entry["position"], f"{key}.position", 2 if planar else 3)
            reach = self.number(entry["range"], f"{key}.range", positive=True)
            noise = self.number(entry["noise"], f"{key}.noise")
            slope = self.number(entry.get("noise_slope", 0.0), f"{key}.noise_slope")
            for name, v in (("noise", noise), ("noise_slope", slope)):
                if v < 0:
                    self.fail(f"{key}.{name}", f"must be non-negative, got {v:g}")
            if noise == 0 and slope == 0:
                self.fail(f"{key}.noise", "noise and noise_slope cannot both be 0 (a perfect measurement)")
            out.append(Beacon(position, reach, noise, slope))
        return tuple(out)

    def state(self, value, key, planar):
        if value is None:
            return None
        if planar:
            value = self.mapping(value, key, {"position", "heading", "velocity"}, required=("position",))
            x, y = self.vector(value["position"], f"{key}.position", 2)
            theta = self.number(value.get("heading", 0.0), f"{key}.heading")
            c, s = np.cos(theta), np.sin(theta)
            g = np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])
            size = 3
        else:
            value = self.mapping(value, key, {"position", "rpy", "velocity"}, required=("position",))
            g = np.eye(4)
            g[:3, 3] = self.vector(value["position"], f"{key}.position", 3)
            g[:3, :3] = rotation(self.vector(value.get("rpy", [0, 0, 0]), f"{key}.rpy", 3))
            size = 6
        velocity = None if "velocity" not in value else self.vector(value["velocity"], f"{key}.velocity", size)
        return State(g, velocity)

    def pose(self, entry, key):
        position = self.vector(entry.get("position", [0, 0, 0]), f"{key}.position", 3)
        return position, rotation(self.vector(entry.get("rpy", [0, 0, 0]), f"{key}.rpy", 3))

    def shape(self, entry, key, vehicle_shape=False):
        if not isinstance(entry, dict):
            self.fail(key, f"must be a mapping, got {type(entry).__name__}")
        kind = entry.get("type")
        types = tuple(t for t in OBSTACLE_TYPES if not vehicle_shape or t != "heightmap")
        if kind not in types:
            self.fail(f"{key}.type", f"must be one of {list(types)}, got {kind!r}")
        extra = COMMON_KEYS if not vehicle_shape else set()
        allowed = SHAPE_KEYS[kind] | OPTIONAL_KEYS[kind] | extra | {"type"} | ({"position", "rpy"} if kind in POSED else set())
        self.mapping(entry, key, allowed, required=sorted(SHAPE_KEYS[kind]))
        params = {}
        if kind == "box":
            params["size"] = self.vector(entry["size"], f"{key}.size", 3, positive=True)
        if kind in ("sphere", "cylinder", "capsule"):
            params["radius"] = self.number(entry["radius"], f"{key}.radius", positive=True)
        if kind in ("cylinder", "capsule"):
            params["length"] = self.number(entry["length"], f"{key}.length", positive=True)
        if kind == "polygon":
            params["vertices"] = self.polygon(entry["vertices"], f"{key}.vertices")
            z = self.vector(entry["z"], f"{key}.z", 2)
            if not z[0] < z[1]:
                self.fail(f"{key}.z", f"must be [z_min, z_max] with z_min < z_max, got {z.tolist()}")
            params["z"] = z
        if kind == "mesh":
            params.update(self.mesh(entry, key))
        if kind == "heightmap":
            params.update(self.heightmap(entry, key))
        position, R = self.pose(entry, key) if kind in POSED else (np.zeros(3), np.eye(3))
        return Shape(kind, params, position, R)

    def obstacle(self, entry, key, index):
        shape = self.shape(entry, key)
        name = entry.get("name", f"{shape.type}{index}")
        if not isinstance(name, str) or not name or "/" in name:
            self.fail(f"{key}.name", f"must be a non-empty string without '/', got {name!r}")
        collide = entry.get("collide", True)
        if not isinstance(collide, bool):
            self.fail(f"{key}.collide", f"must be true or false, got {collide!r}")
        times = positions = None
        if "waypoints" in entry:
            w = self.mapping(entry["waypoints"], f"{key}.waypoints", {"time", "position"}, required=("time", "position"))
            times = self.vector(w["time"], f"{key}.waypoints.time")
            if len(times) < 1 or np.any(np.diff(times) <= 0):
                self.fail(f"{key}.waypoints.time", f"must be a non-empty increasing list, got {w['time']!r}")
            if not isinstance(w["position"], list) or len(w["position"]) != len(times):
                self.fail(f"{key}.waypoints.position", f"must list one [x, y, z] per time ({len(times)})")
            positions = np.array([self.vector(p, f"{key}.waypoints.position[{i}]", 3) for i, p in enumerate(w["position"])])
            if shape.type == "heightmap":
                self.fail(f"{key}.waypoints", "a heightmap cannot move")
            if shape.type in POSED and "position" not in entry:
                shape = Shape(shape.type, shape.params, positions[0].copy(), shape.rotation)
        return Obstacle(name, shape, self.color(entry.get("color"), f"{key}.color", DEFAULT_OBSTACLE_COLOR), collide, times, positions)

    def polygon(self, value, key):
        if not isinstance(value, list) or len(value) < 3:
            self.fail(key, "must list at least three [x, y] vertices")
        P = np.array([self.vector(v, f"{key}[{i}]", 2) for i, v in enumerate(value)])
        edges = np.roll(P, -1, axis=0) - P
        cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        scale = max(1.0, float(np.abs(P).max())) ** 2
        following = np.roll(edges, -1, axis=0)
        turning = np.arctan2(cross, np.einsum("ij,ij->i", edges, following)).sum()
        if not (np.all(cross > 1e-12 * scale) or np.all(cross < -1e-12 * scale)) or abs(abs(turning) - 2 * np.pi) > 1e-6:
            self.fail(key, "must be a strictly convex, simple polygon (split a concave one into several obstacles)")
        return P if np.all(cross > 0) else P[::-1].copy()

    def resolve(self, value, key):
        if not isinstance(value, str) or not value:
            self.fail(key, f"must be a file name, got {value!r}")
        path = Path(value) if os.path.isabs(value) else self.path.parent / value
        if not path.is_file():
            self.fail(key, f"file not found: {path}")
        return path

    def mesh(self, entry, key):
        path = self.resolve(entry["file"], f"{key}.file")
        scale = self.number(entry.get("scale", 1.0), f"{key}.scale", positive=True)
        convex = entry.get("convex", True)
        if not isinstance(convex, bool):
            self.fail(f"{key}.convex", f"must be true or false, got {convex!r}")
        import trimesh

        try:
            mesh = trimesh.load(path, force="mesh")
        except Exception as error:  # trimesh raises many types for unreadable files
            self.fail(f"{key}.file", f"cannot read {path.name} as a mesh: {error}")
        if len(mesh.faces) == 0:
            self.fail(f"{key}.file", f"{path.name} has no faces")
        return {"file": path, "scale": scale, "convex": convex,
                "vertices": np.asarray(mesh.vertices, dtype=float) * scale, "faces": np.asarray(mesh.faces, dtype=np.int64)}

    def heightmap(self, entry, key):
        raw = entry["heights"]
        if isinstance(raw, str):
            path = self.resolve(raw, f"{key}.heights")
            try:
                if path.suffix == ".npy":
                    Z = np.load(path, allow_pickle=False)
                    if Z.dtype.kind not in "biuf":
                        raise ValueError(f"its dtype is {Z.dtype}, not a real number type")
                else:
                    Z = np.loadtxt(path, delimiter=",", ndmin=2)
            except (ValueError, OSError, TypeError) as error:
                self.fail(f"{key}.heights", f"cannot read {path.name} as a grid of numbers: {error}")
        elif isinstance(raw, list) and all(isinstance(r, list) for r in raw):
            rows = [self.vector(r, f"{key}.heights[{i}]") for i, r in enumerate(raw)]
            if len({len(r) for r in rows}) != 1:
                self.fail(f"{key}.heights", "rows must all have the same length")
            Z = np.array(rows)
        else:
            self.fail(f"{key}.heights", "must be a list of rows or a .csv/.npy file name")
        Z = np.asarray(Z, dtype=float)
        if Z.ndim != 2 or min(Z.shape) < 2 or not np.all(np.isfinite(Z)):
            self.fail(f"{key}.heights", f"must be a finite grid of at least 2×2 heights, got shape {Z.shape}")
        resolution = self.number(entry["resolution"], f"{key}.resolution", positive=True)
        origin = self.vector(entry.get("origin", [0, 0]), f"{key}.origin", 2)
        base = self.number(entry.get("base", float(Z.min()) - 1.0), f"{key}.base")
        if not base < Z.min():
            self.fail(f"{key}.base", f"must lie below the lowest height {Z.min():g}, got {base:g}")
        return {"heights": Z, "resolution": resolution, "origin": origin, "base": base}


def rotation(rpy):
    """R = R_z(yaw) R_y(pitch) R_x(roll), Drake's RollPitchYaw convention."""
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(np.asarray(rpy, dtype=float)).ToRotationMatrix().matrix()
