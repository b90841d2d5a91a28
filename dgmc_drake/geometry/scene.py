"""Scene files: a small YAML format for worlds, vehicle geometry and boundary states.

A scene file is read with PyYAML's safe loader only (no tags, no code; at most `limits.MAX_YAML_DEPTH` levels of
nesting, `limits.MAX_YAML_ALIASES` aliases and `limits.MAX_YAML_NODES` nodes once the aliases are expanded; no
mapping may repeat a key). Every key is checked; a malformed scene raises one `SceneError` naming the file and the
key, e.g. ``canyon.yaml: obstacles[2].size: ...``; messages never quote data read from a file (they give its type
or shape, or a short number). File references (meshes, height grids) are relative to the scene file's folder and
must stay inside it (or inside a folder ``load_scene`` is given in ``allowed_folders``), and every file read, the
scene included, is a regular file of at most `limits.MAX_FILE_BYTES`. A scene holds at most `limits.MAX_OBSTACLES`
obstacles, a heightmap at most `limits.MAX_HEIGHTMAP_CELLS` heights, and no number beyond `limits.MAX_MAGNITUDE` in
magnitude.

Format (SI units, z up; every key but ``obstacles`` is optional)::

    name: canyon                      # default: the file's stem
    description: free text
    planar: false                     # true: poses are (x, y, heading); the vehicle moves at plane_height
    plane_height: 0.0                 # z of a planar vehicle's body frame (default 0)
    bounds: {lower: [x, y, z], upper: [x, y, z]}      # the workspace (for planners and views)
    obstacles:                        # a list; each entry has a type and that type's keys
      - name: peak                    # unique, like the scene's name at most 64 printable characters; default
                                      #   "<type><index>"
        type: box                     # box | sphere | cylinder | capsule | ellipsoid | polygon | mesh | heightmap
        size: [sx, sy, sz]            #   box: full side lengths
        radius: 1.0                   #   sphere, cylinder, capsule
        radii: [a, b, c]              #   ellipsoid: semi-axes along the local x, y, z axes
        length: 2.0                   #   cylinder, capsule: along the local z axis
        vertices: [[x, y], ...]       #   polygon: a convex polygon (counter-clockwise or not) ...
        z: [z_min, z_max]             #   ... extruded between these heights
        file: rock.obj                #   mesh: an OBJ, STL, PLY or OFF file, with
        scale: 1.0                    #     a uniform scale and
        convex: true                  #     convex: true (Drake uses its hull) or false (split by V-HACD)
        heights: canyon_heights.csv   #   heightmap: a grid z[i][j] at (x0 + i·resolution, y0 + j·resolution),
        resolution: 2.0               #     inline as a list of rows or a .csv / .npy file,
        origin: [x0, y0]              #     with its corner and
        base: -2.0                    #     the floor of the solid (below every height) and
        surface: linear               #     z between vertices: linear (the triangulation) or cubic (the C²
                                      #     bicubic spline through them; SceneGraph gets the triangulation)
        position: [x, y, z]           # pose of box/sphere/cylinder/capsule/ellipsoid/mesh (default origin)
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

import io
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from dgmc_drake import limits
from dgmc_drake.geometry.meshes import SURFACES

OBSTACLE_TYPES = ("box", "sphere", "cylinder", "capsule", "ellipsoid", "polygon", "mesh", "heightmap")
SHAPE_KEYS = {
    "box": {"size"},
    "sphere": {"radius"},
    "cylinder": {"radius", "length"},
    "capsule": {"radius", "length"},
    "ellipsoid": {"radii"},
    "polygon": {"vertices", "z"},
    "mesh": {"file"},
    "heightmap": {"heights", "resolution"},
}
OPTIONAL_KEYS = {
    "box": set(),
    "sphere": set(),
    "cylinder": set(),
    "capsule": set(),
    "ellipsoid": set(),
    "polygon": set(),
    "mesh": {"scale", "convex"},
    "heightmap": {"origin", "base", "surface"},
}
POSED = ("box", "sphere", "cylinder", "capsule", "ellipsoid", "mesh")
COMMON_KEYS = {"name", "type", "color", "collide", "waypoints"}
DEFAULT_OBSTACLE_COLOR = (0.6, 0.55, 0.5, 1.0)
DEFAULT_VEHICLE_COLOR = (0.9, 0.45, 0.1, 1.0)
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off")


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


def load_scene(source, vehicle_geometry=None, *, allowed_folders=()):
    """Loads a scene from a built-in name (``builtin_scenes()``) or a path to a YAML file.

    ``vehicle_geometry`` (a list of geometry entries in the file's format) overrides the scene's.
    Files the scene references must lie in the scene file's folder (after resolving symbolic links)
    or in one of ``allowed_folders``. Raises `SceneError` naming the file and the key when the scene
    is malformed, refers outside those folders, or exceeds a limit of `dgmc_drake.limits`.
    """
    if not isinstance(source, (str, os.PathLike)):
        raise SceneError(f"a scene is a built-in name or a .yaml path, got a {type(source).__name__}")
    path = Path(source)
    if path.suffix not in (".yaml", ".yml"):
        if str(source) not in builtin_scenes():
            raise SceneError(
                f"unknown scene {str(source)[:80]!r}: not a .yaml path, and the built-in scenes are {builtin_scenes()}"
            )
        path = scenes_folder() / f"{source}.yaml"
    problem = _unreadable(path)
    if problem:
        raise SceneError(f"{path}: {problem}")
    try:
        return _Parser(path, allowed_folders).scene(_read_yaml(path), vehicle_geometry)
    except RecursionError:
        raise SceneError(f"{path}: nested too deeply") from None
    except MemoryError:
        raise SceneError(f"{path}: too large to load") from None


def _unreadable(path):
    """Why ``path`` cannot be read as an input file (not found, not a regular file, too large), or None."""
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return "file not found"
    if not stat.S_ISREG(info.st_mode):
        return "not a regular file"
    if info.st_size > limits.MAX_FILE_BYTES:
        return f"larger than the limit of {limits.MAX_FILE_BYTES} bytes (limits.MAX_FILE_BYTES)"
    return None


def _read_bytes(path):
    """The bytes of a checked input file, refusing one that grew past the size limit meanwhile."""
    with open(path, "rb") as stream:
        data = stream.read(limits.MAX_FILE_BYTES + 1)
    if len(data) > limits.MAX_FILE_BYTES:
        raise OSError("file too large")
    return data


def _read_yaml(path):
    """The data of a scene file, parsed by `_SafeLoader` within the YAML limits (`_check_limits`); errors
    give the line and column, never the text."""
    try:
        text = _read_bytes(path).decode("utf-8")
    except OSError:
        raise SceneError(f"{path}: cannot be read") from None
    except UnicodeDecodeError as error:
        raise SceneError(f"{path}: not UTF-8 text (byte {error.start})") from None
    try:
        _check_limits(yaml.parse(text, Loader=_SafeLoader))
        return yaml.load(text, Loader=_SafeLoader)
    except (_YamlLimit, _DuplicateKey) as error:
        raise SceneError(f"{path}: {error}") from None
    except yaml.reader.ReaderError as error:
        raise SceneError(
            f"{path}: not valid YAML: a character that is not allowed at offset {error.position}"
        ) from None
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = _QUOTED.sub("", error.problem or error.context or "syntax error").strip()
        raise SceneError(f"{path}: not valid YAML: {problem}{where}") from None
    except yaml.YAMLError:
        raise SceneError(f"{path}: not valid YAML") from None
    except (RecursionError, MemoryError):
        raise
    except Exception:  # PyYAML's constructors raise ValueError, KeyError, ... quoting the value
        raise SceneError(
            f"{path}: not valid YAML: a value does not fit its type (a malformed date, number or explicit !!tag)"
        ) from None


_QUOTED = re.compile(r"""\s*('[^']*'|"[^"]*")""")


class _YamlLimit(Exception):
    """A scene file exceeds a YAML limit of `dgmc_drake.limits` (the message says which)."""


class _DuplicateKey(Exception):
    """A mapping of a scene file holds a key twice (the message says where)."""


class _NoDuplicateKeys:
    """A mixin for a PyYAML loader (Python's or libyaml's parser alike: the check runs on the composed
    nodes): refuses (`_DuplicateKey`) a mapping that holds a key twice, which PyYAML would otherwise
    accept silently, the last value winning. Keys are compared as constructed (``1`` and ``0x1`` are the
    same key); a merge key (``<<: *base``) is not a key, so overriding a merged key is allowed."""

    def construct_document(self, node):
        self._check_duplicate_keys(node)
        return super().construct_document(node)

    def _check_duplicate_keys(self, root):
        seen_nodes = set()
        pending = [(root, "")]
        while pending:
            node, where = pending.pop()
            if id(node) in seen_nodes:
                continue
            seen_nodes.add(id(node))
            if isinstance(node, yaml.SequenceNode):
                pending.extend((item, f"{where}[{i}]") for i, item in reversed(list(enumerate(node.value))))
            elif isinstance(node, yaml.MappingNode):
                keys = set()
                children = []
                for key_node, value_node in node.value:
                    if key_node.tag == "tag:yaml.org,2002:merge":
                        children.append((value_node, where))
                        continue
                    if not isinstance(key_node, yaml.ScalarNode):  # the constructor refuses it (unhashable)
                        children.append((value_node, where))
                        continue
                    key = self.construct_object(key_node, deep=True)
                    label = _label(key)
                    children.append((value_node, f"{where}.{label}" if where else label))
                    try:
                        duplicate = key in keys
                        keys.add(key)
                    except TypeError:
                        continue
                    if duplicate:
                        mark = key_node.start_mark
                        raise _DuplicateKey(
                            f"{where or 'scene'}: duplicate key {label} at line {mark.line + 1}, "
                            f"column {mark.column + 1}"
                        )
                pending.extend(reversed(children))


class _SafeLoader(_NoDuplicateKeys, getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """PyYAML's safe loader (libyaml's when PyYAML has it): plain data only, no tags, no code, no
    duplicate keys."""


def _check_limits(events):
    """Refuses (`_YamlLimit`) a YAML event stream nested deeper than `limits.MAX_YAML_DEPTH`, with more
    than `limits.MAX_YAML_ALIASES` aliases, more than `limits.MAX_YAML_NODES` nodes once every alias is
    expanded, or a recursive alias. The expanded size is counted from the sizes of the anchored nodes, so
    an alias bomb is refused without building its expansion (and before the rest of the file is parsed)."""
    nodes = aliases = 0
    open_collections = []  # (anchor, nodes before it)
    sizes = {}  # anchor -> expanded size of the node it names
    for event in events:
        mark = event.start_mark
        if isinstance(
            event,
            (
                yaml.CollectionEndEvent,
                yaml.StreamStartEvent,
                yaml.StreamEndEvent,
                yaml.DocumentStartEvent,
                yaml.DocumentEndEvent,
            ),
        ):
            if isinstance(event, yaml.CollectionEndEvent):
                anchor, before = open_collections.pop()
                nodes += 1
                if anchor is not None:
                    sizes[anchor] = nodes - before
            continue
        if isinstance(event, yaml.AliasEvent):
            aliases += 1
            if aliases > limits.MAX_YAML_ALIASES:
                raise _YamlLimit(
                    f"more than {limits.MAX_YAML_ALIASES} YAML aliases (limits.MAX_YAML_ALIASES), "
                    f"at line {mark.line + 1}"
                )
            if any(anchor == event.anchor for anchor, _ in open_collections):
                raise _YamlLimit(f"a YAML alias inside its own anchor (a recursive structure), at line {mark.line + 1}")
            nodes += sizes.get(event.anchor, 1)  # an undefined alias is the composer's error
        elif len(open_collections) >= limits.MAX_YAML_DEPTH:
            raise _YamlLimit(
                f"nested deeper than {limits.MAX_YAML_DEPTH} levels (limits.MAX_YAML_DEPTH), at line {mark.line + 1}"
            )
        elif isinstance(event, yaml.CollectionStartEvent):
            sizes.pop(event.anchor, None)
            open_collections.append((event.anchor, nodes))
        else:  # a scalar
            nodes += 1
            if event.anchor is not None:
                sizes[event.anchor] = 1
        if nodes > limits.MAX_YAML_NODES:
            raise _YamlLimit(
                f"more than {limits.MAX_YAML_NODES} YAML nodes with aliases expanded "
                f"(limits.MAX_YAML_NODES), at line {mark.line + 1}"
            )


def _found(value):
    """What a scene value is, for an error message, without repeating the file's text: a short number,
    true/false/null, or the type (and length) of anything else."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, (int, float)):
        try:
            return f"{float(value):.6g}"
        except OverflowError:
            return "an integer too large for a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        if 0 < len(value) <= 4 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return "[" + ", ".join(_found(v) for v in value) + "]"
        return f"a list of {len(value)} {'entry' if len(value) == 1 else 'entries'}"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__}"


_SHORT_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,39}")


def _length(value):
    """ ", N characters" for a string (to explain a refused name without showing it), else ""."""
    return f" of {len(value)} characters" if isinstance(value, str) else ""


_PLAIN_FILE = re.compile(r"[ -~]{1,40}")  # printable ASCII, no control characters


def _label(name, file=False):
    """Text read from a scene (a key, a name, a referenced file's name, before or after resolving), for
    an error message, never echoing more than is safe: a key or name is itself if it is a short plain
    name, else its type; a file name (``file=True``) is quoted if it is a plain relative name of at most
    40 printable ASCII characters, else only its length is told."""
    if file:
        text = str(name) if isinstance(name, (str, os.PathLike)) else None
        if text is None:
            return _found(name)
        if _PLAIN_FILE.fullmatch(text) and not os.path.isabs(text) and not text.startswith("~"):
            return repr(text)
        return f"a file name of {len(text)} character{'' if len(text) == 1 else 's'}"
    if isinstance(name, str) and _SHORT_NAME.fullmatch(name):
        return name
    return f"<{_found(name)}>"


MAX_NAME_CHARS = 64


def _is_name(value):
    """Whether a name the scene gives (the scene's, an obstacle's) is acceptable: a non-empty string of at
    most `MAX_NAME_CHARS` printable characters (no control, format or line-separator characters), so that
    every message that later prints it stays one short line."""
    return isinstance(value, str) and 0 < len(value) <= MAX_NAME_CHARS and value.isprintable()


class _Parser:
    def __init__(self, path, allowed_folders=()):
        self.path = Path(path)
        if isinstance(allowed_folders, (str, os.PathLike)):
            allowed_folders = (allowed_folders,)
        allowed_folders = allowed_folders or ()
        self.folders = [self.path.parent.resolve()] + [Path(f).resolve() for f in allowed_folders]

    def fail(self, key, message):
        raise SceneError(f"{self.path.name}: {key}: {message}")

    def mapping(self, value, key, allowed, required=()):
        if not isinstance(value, dict):
            self.fail(key, f"must be a mapping, got {type(value).__name__}")
        for name in value:
            if name not in allowed:
                self.fail(f"{key}.{_label(name)}" if key else _label(name), f"unknown key; allowed: {sorted(allowed)}")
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
            self.fail(key, f"must be a finite number, got {_found(value)}")
        if abs(float(value)) > limits.MAX_MAGNITUDE:
            self.fail(
                key,
                f"must not exceed {limits.MAX_MAGNITUDE:g} in magnitude (limits.MAX_MAGNITUDE), got {_found(value)}",
            )
        if positive and not value > 0:
            self.fail(key, f"must be positive, got {_found(value)}")
        return float(value)

    def vector(self, value, key, size=None, positive=False):
        if not isinstance(value, (list, tuple)):
            self.fail(key, f"must be a list of numbers, got {_found(value)}")
        out = np.array([self.number(v, f"{key}[{i}]", positive) for i, v in enumerate(value)])
        if size is not None and len(out) != size:
            self.fail(key, f"must have {size} entries, got {len(out)}")
        return out

    def color(self, value, key, default):
        if value is None:
            return tuple(default)
        c = self.vector(value, key)
        if len(c) not in (3, 4) or np.any(c < 0) or np.any(c > 1):
            self.fail(key, f"must be [r, g, b] or [r, g, b, a] with entries in [0, 1], got {_found(value)}")
        return tuple(c) + ((1.0,) if len(c) == 3 else ())

    def scene(self, data, vehicle_geometry):
        allowed = {
            "name",
            "description",
            "planar",
            "plane_height",
            "bounds",
            "obstacles",
            "vehicle",
            "start",
            "goal",
            "guide",
            "beacons",
        }
        data = self.mapping(data, "", allowed, required=("obstacles",))
        planar = data.get("planar", False)
        if not isinstance(planar, bool):
            self.fail("planar", f"must be true or false, got {_found(planar)}")
        plane_height = self.number(data.get("plane_height", 0.0), "plane_height")
        obstacles_data = data["obstacles"]
        if not isinstance(obstacles_data, list):
            self.fail("obstacles", f"must be a list, got {type(obstacles_data).__name__}")
        if len(obstacles_data) > limits.MAX_OBSTACLES:
            self.fail(
                "obstacles", f"more than {limits.MAX_OBSTACLES} obstacles (limits.MAX_OBSTACLES): {len(obstacles_data)}"
            )
        obstacles = tuple(self.obstacle(entry, f"obstacles[{i}]", i) for i, entry in enumerate(obstacles_data))
        names = [o.name for o in obstacles]
        for i, name in enumerate(names):
            if name in names[:i]:
                self.fail(f"obstacles[{i}].name", f"duplicate name {_label(name)}")
        vehicle = self.mapping(data["vehicle"], "vehicle", {"geometry", "color"}) if "vehicle" in data else {}
        geometry = vehicle_geometry if vehicle_geometry is not None else vehicle.get("geometry", [])
        if not isinstance(geometry, list):
            self.fail("vehicle.geometry", f"must be a list, got {type(geometry).__name__}")
        shapes = tuple(self.shape(g, f"vehicle.geometry[{i}]", vehicle_shape=True) for i, g in enumerate(geometry))
        lower = upper = None
        if "bounds" in data:
            bounds = self.mapping(data["bounds"], "bounds", {"lower", "upper"}, required=("lower", "upper"))
            size = 2 if planar else 3
            lower, upper = (
                self.vector(bounds["lower"], "bounds.lower", size),
                self.vector(bounds["upper"], "bounds.upper", size),
            )
            if np.any(lower >= upper):
                self.fail("bounds", f"lower {lower.tolist()} must be below upper {upper.tolist()}")
        guide = None
        if "guide" in data:
            if not isinstance(data["guide"], list):
                self.fail("guide", "must be a list of points")
            guide = np.array(
                [self.vector(p, f"guide[{i}]", 2 if planar else 3) for i, p in enumerate(data["guide"])]
            ).reshape(-1, 2 if planar else 3)
        description = data.get("description", "")
        if not isinstance(description, str):
            self.fail("description", "must be a string")
        name = data.get("name", self.path.stem)
        if "name" in data and not _is_name(name):
            self.fail(
                "name",
                f"must be a non-empty string of at most {MAX_NAME_CHARS} printable characters, "
                f"got {_found(name)}{_length(name)}",
            )
        return Scene(
            name=name,
            path=self.path,
            description=description,
            planar=planar,
            plane_height=plane_height,
            obstacles=obstacles,
            vehicle_geometry=shapes,
            vehicle_color=self.color(vehicle.get("color"), "vehicle.color", DEFAULT_VEHICLE_COLOR),
            start=self.state(data.get("start"), "start", planar),
            goal=self.state(data.get("goal"), "goal", planar),
            guide=guide,
            lower=lower,
            upper=upper,
            beacons=self.beacons(data.get("beacons", []), planar),
        )

    def beacons(self, value, planar):
        if not isinstance(value, list):
            self.fail("beacons", f"must be a list, got {type(value).__name__}")
        out = []
        for i, entry in enumerate(value):
            key = f"beacons[{i}]"
            entry = self.mapping(
                entry, key, {"position", "range", "noise", "noise_slope"}, required=("position", "range", "noise")
            )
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
            self.fail(f"{key}.type", f"must be one of {list(types)}, got {_found(kind)}")
        extra = COMMON_KEYS if not vehicle_shape else set()
        allowed = (
            SHAPE_KEYS[kind]
            | OPTIONAL_KEYS[kind]
            | extra
            | {"type"}
            | ({"position", "rpy"} if kind in POSED else set())
        )
        self.mapping(entry, key, allowed, required=sorted(SHAPE_KEYS[kind]))
        params = {}
        if kind == "box":
            params["size"] = self.vector(entry["size"], f"{key}.size", 3, positive=True)
        if kind in ("sphere", "cylinder", "capsule"):
            params["radius"] = self.number(entry["radius"], f"{key}.radius", positive=True)
        if kind in ("cylinder", "capsule"):
            params["length"] = self.number(entry["length"], f"{key}.length", positive=True)
        if kind == "ellipsoid":
            params["radii"] = self.vector(entry["radii"], f"{key}.radii", 3, positive=True)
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
        if not _is_name(name) or "/" in name:
            self.fail(
                f"{key}.name",
                f"must be a non-empty string of at most {MAX_NAME_CHARS} printable characters "
                f"without '/', got {_found(name)}{_length(name)}",
            )
        collide = entry.get("collide", True)
        if not isinstance(collide, bool):
            self.fail(f"{key}.collide", f"must be true or false, got {_found(collide)}")
        times = positions = None
        if "waypoints" in entry:
            w = self.mapping(
                entry["waypoints"], f"{key}.waypoints", {"time", "position"}, required=("time", "position")
            )
            times = self.vector(w["time"], f"{key}.waypoints.time")
            if len(times) < 1 or np.any(np.diff(times) <= 0):
                self.fail(f"{key}.waypoints.time", f"must be a non-empty increasing list, got {_found(w['time'])}")
            if not isinstance(w["position"], list) or len(w["position"]) != len(times):
                self.fail(f"{key}.waypoints.position", f"must list one [x, y, z] per time ({len(times)})")
            positions = np.array(
                [self.vector(p, f"{key}.waypoints.position[{i}]", 3) for i, p in enumerate(w["position"])]
            )
            if shape.type == "heightmap":
                self.fail(f"{key}.waypoints", "a heightmap cannot move")
            if shape.type in POSED and "position" not in entry:
                shape = Shape(shape.type, shape.params, positions[0].copy(), shape.rotation)
        return Obstacle(
            name,
            shape,
            self.color(entry.get("color"), f"{key}.color", DEFAULT_OBSTACLE_COLOR),
            collide,
            times,
            positions,
        )

    def polygon(self, value, key):
        if not isinstance(value, list) or len(value) < 3:
            self.fail(key, "must list at least three [x, y] vertices")
        P = np.array([self.vector(v, f"{key}[{i}]", 2) for i, v in enumerate(value)])
        edges = np.roll(P, -1, axis=0) - P
        cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        scale = max(1.0, float(np.abs(P).max())) ** 2
        following = np.roll(edges, -1, axis=0)
        turning = np.arctan2(cross, np.einsum("ij,ij->i", edges, following)).sum()
        if (
            not (np.all(cross > 1e-12 * scale) or np.all(cross < -1e-12 * scale))
            or abs(abs(turning) - 2 * np.pi) > 1e-6
        ):
            self.fail(key, "must be a strictly convex, simple polygon (split a concave one into several obstacles)")
        return P if np.all(cross > 0) else P[::-1].copy()

    def resolve(self, value, key, suffixes):
        """The checked path of a referenced file: inside the scene's folder (or an allowed one) once
        symbolic links are resolved, with one of ``suffixes``, a regular file within the size limit."""
        if not isinstance(value, str) or not value or "\0" in value:
            self.fail(key, f"must be a file name, got {_found(value)}")
        shown = _label(value, file=True)
        try:
            path = (self.path.parent / value).resolve()
        except (OSError, RuntimeError, ValueError):
            self.fail(key, f"cannot resolve {shown}")
        if not any(path.is_relative_to(folder) for folder in self.folders):
            self.fail(key, f"{shown} lies outside the scene's folder (copy it beside the scene file)")
        if path.suffix.lower() not in suffixes:
            self.fail(key, f"{shown} must end in one of {list(suffixes)}")
        problem = _unreadable(path)
        if problem:
            self.fail(key, f"{shown}: {problem}")
        return path

    def mesh(self, entry, key):
        path = self.resolve(entry["file"], f"{key}.file", MESH_SUFFIXES)
        scale = self.number(entry.get("scale", 1.0), f"{key}.scale", positive=True)
        convex = entry.get("convex", True)
        if not isinstance(convex, bool):
            self.fail(f"{key}.convex", f"must be true or false, got {_found(convex)}")
        import trimesh

        try:  # from memory, so that the mesh cannot pull in other files (materials, textures)
            mesh = trimesh.load(io.BytesIO(_read_bytes(path)), file_type=path.suffix.lower()[1:], force="mesh")
            vertices = np.asarray(mesh.vertices, dtype=float) * scale
            faces = np.asarray(mesh.faces, dtype=np.int64)
        except Exception:  # trimesh raises many types for unreadable files; their text may quote the file
            self.fail(
                f"{key}.file", f"cannot read {_label(path.name, file=True)} as a {path.suffix.lower()[1:].upper()} mesh"
            )
        if len(faces) == 0:
            self.fail(f"{key}.file", f"{_label(path.name, file=True)} has no faces")
        if len(faces) > limits.MAX_MESH_FACES:
            self.fail(
                f"{key}.file",
                f"{_label(path.name, file=True)} has more than {limits.MAX_MESH_FACES} triangles "
                "(limits.MAX_MESH_FACES)",
            )
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= len(vertices):
            self.fail(
                f"{key}.file", f"{_label(path.name, file=True)}: its faces must be triangles of the file's vertices"
            )
        if not np.all(np.isfinite(vertices)) or np.abs(vertices).max() > limits.MAX_MAGNITUDE:
            self.fail(
                f"{key}.file",
                f"{_label(path.name, file=True)}: vertex coordinates (times scale) must be finite and at most "
                f"{limits.MAX_MAGNITUDE:g} in magnitude (limits.MAX_MAGNITUDE)",
            )
        return {"file": path, "scale": scale, "convex": convex, "vertices": vertices, "faces": faces}

    def heightmap(self, entry, key):
        raw = entry["heights"]
        if isinstance(raw, str):
            Z = self.height_file(self.resolve(raw, f"{key}.heights", (".csv", ".npy")), f"{key}.heights")
        elif isinstance(raw, list) and all(isinstance(r, list) for r in raw):
            cells = len(raw) * max((len(r) for r in raw), default=0)
            if cells > limits.MAX_HEIGHTMAP_CELLS:
                self.fail(
                    f"{key}.heights",
                    f"more than {limits.MAX_HEIGHTMAP_CELLS} heights (limits.MAX_HEIGHTMAP_CELLS): "
                    f"{len(raw)} rows of up to {cells // max(len(raw), 1)}",
                )
            rows = [self.vector(r, f"{key}.heights[{i}]") for i, r in enumerate(raw)]
            if len({len(r) for r in rows}) != 1:
                self.fail(f"{key}.heights", "rows must all have the same length")
            Z = np.array(rows)
        else:
            self.fail(f"{key}.heights", "must be a list of rows or a .csv/.npy file name")
        Z = np.asarray(Z, dtype=float)
        if Z.ndim != 2 or min(Z.shape) < 2 or not np.all(np.isfinite(Z)):
            self.fail(f"{key}.heights", f"must be a finite grid of at least 2×2 heights, got shape {Z.shape}")
        if Z.size > limits.MAX_HEIGHTMAP_CELLS:
            self.fail(
                f"{key}.heights",
                f"more than {limits.MAX_HEIGHTMAP_CELLS} heights (limits.MAX_HEIGHTMAP_CELLS): shape {Z.shape}",
            )
        if np.abs(Z).max() > limits.MAX_MAGNITUDE:
            self.fail(
                f"{key}.heights",
                f"heights must not exceed {limits.MAX_MAGNITUDE:g} in magnitude (limits.MAX_MAGNITUDE)",
            )
        resolution = self.number(entry["resolution"], f"{key}.resolution", positive=True)
        origin = self.vector(entry.get("origin", [0, 0]), f"{key}.origin", 2)
        base = self.number(entry.get("base", float(Z.min()) - 1.0), f"{key}.base")
        if not base < Z.min():
            self.fail(f"{key}.base", f"must lie below the lowest height {Z.min():g}, got {base:g}")
        surface = entry.get("surface", "linear")
        if surface not in SURFACES:
            self.fail(f"{key}.surface", f"must be one of {', '.join(SURFACES)}, got {_found(surface)}")
        return {"heights": Z, "resolution": resolution, "origin": origin, "base": base, "surface": surface}

    def height_file(self, path, key):
        """The grid of a .npy file (real numbers) or a .csv file (comma-separated rows), refused unread when
        its shape exceeds the heightmap limit; errors never quote the file."""
        what = (
            "a NumPy array of real numbers"
            if path.suffix.lower() == ".npy"
            else "a comma-separated grid of finite numbers"
        )
        try:
            data = _read_bytes(path)
            if path.suffix.lower() == ".npy":
                stream = io.BytesIO(data)
                version = np.lib.format.read_magic(stream)
                header = (
                    np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                )
                shape, _, dtype = header(stream)
                if dtype.kind not in "biuf" or len(shape) != 2:
                    raise ValueError
                if int(np.prod(shape)) > limits.MAX_HEIGHTMAP_CELLS:
                    self.fail(
                        key,
                        f"{_label(path.name, file=True)}: more than {limits.MAX_HEIGHTMAP_CELLS} heights "
                        "(limits.MAX_HEIGHTMAP_CELLS): "
                        f"shape {tuple(shape)}",
                    )
                Z = np.lib.format.read_array(io.BytesIO(data), allow_pickle=False)
            else:
                lines = [line for line in data.decode("utf-8").splitlines() if line.strip()]
                cells = len(lines) * (lines[0].count(",") + 1 if lines else 0)
                if cells > limits.MAX_HEIGHTMAP_CELLS:
                    self.fail(
                        key,
                        f"{_label(path.name, file=True)}: more than {limits.MAX_HEIGHTMAP_CELLS} heights "
                        "(limits.MAX_HEIGHTMAP_CELLS): "
                        f"{len(lines)} rows of {cells // len(lines)}",
                    )
                Z = np.loadtxt(io.StringIO("\n".join(lines)), delimiter=",", ndmin=2)
            Z = np.asarray(Z, dtype=float)
        except SceneError:
            raise
        except Exception:  # numpy's messages quote the offending text
            self.fail(key, f"cannot read {_label(path.name, file=True)} as {what}")
        return Z


def rotation(rpy):
    """R = R_z(yaw) R_y(pitch) R_x(roll), Drake's RollPitchYaw convention."""
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(np.asarray(rpy, dtype=float)).ToRotationMatrix().matrix()
