"""The documented limits on input sizes and magnitudes (docs/reliability.md).

Every entry point checks its input against these before any work starts, and refuses what exceeds
them with one line naming the field and the value (a `ValueError`; exit code 2 from ``dgmc``). They
are far above every shipped problem and low enough that nothing within them exhausts memory or runs
for hours before failing.
"""

MAX_SEGMENTS = 10_000
"""Trajectory segments N of one DMOC program, integration or simulation (``--N``)."""

MAX_MAGNITUDE = 1e6
"""Largest absolute value of a coordinate, angle, velocity, control or bound given as input (m, rad,
m/s, N, ...). Angles beyond it are not meaningful and make the solvers' wrap-around searches hang."""

MIN_TIME_STEP = 1e-6
"""Shortest time step h (s) of an integrator, a vehicle or a DMOC program (h = duration / N); shorter
ones only lose the dynamics to rounding."""

MAX_FILE_BYTES = 16 * 1024 * 1024
"""Largest scene, height grid, mesh, primitive library, result or stored tutorial file read."""

MAX_YAML_DEPTH = 64
"""Deepest nesting of mappings and lists in a scene file."""

MAX_YAML_ALIASES = 256
"""Most ``*alias`` references in one scene file (an alias bomb expands exponentially)."""

MAX_YAML_NODES = 1_000_000
"""Most scalars, lists and mappings in one scene file after its aliases are expanded."""

MAX_HEIGHTMAP_CELLS = 2_500
"""Most height samples in one heightmap (50 × 50); each cell becomes two convex SceneGraph pieces."""

MAX_SCENE_PIECES = 5_000
"""Most convex pieces a scene registers in SceneGraph (Drake's registration of anchored geometry grows
quadratically with their number: a 50 × 50 heightmap's 4,800 pieces take about a minute)."""

MAX_MESH_FACES = 100_000
"""Most triangles in one mesh file of a scene (a non-convex mesh is decomposed into convex pieces)."""

MAX_OBSTACLES = 2_000
"""Most obstacles (and moving obstacles) in one scene."""

MAX_COUNT = 1_000_000
"""Largest count of runs, seeds, goals, particles or vehicles a program option may ask for (each scales
the work or the memory linearly)."""

WORKERS_PER_CORE = 4
"""Most worker processes per available core that a batch starts on this machine (each imports Drake,
about 170 MB)."""
