"""Deterministic generators of the built-in terrains (heightmaps shipped as CSV in ``scenes/``).

- `canyon_heights`: a meandering canyon 60 m long with steep walls and a tall mountain in its middle
  (thesis Fig. 2.5: "a helicopter path through an outdoor canyon"), 2 m resolution.
- `rough_terrain_heights`: a rough 3 m × 1.2 m patch for a small quadruped (Sec. 5.3.1.3), 4 cm resolution.
- `beacon_heights`: a valley cut across by a ridge with two gaps (the `beacons` scene, thesis Fig. 4.12),
  2 m resolution.

Both are sums of fixed smooth bumps plus seeded noise, so the shipped data can be regenerated bit for
bit (``python -m dgmc_drake.geometry.terrain`` rewrites the CSV files; a test checks they match).
"""

import numpy as np

CANYON = {"resolution": 2.0, "origin": (0.0, -24.0), "shape": (31, 25)}
"""Grid of the canyon: x ∈ [0, 60] m, y ∈ [−24, 24] m."""

ROUGH = {"resolution": 0.04, "origin": (0.0, -0.6), "shape": (76, 31)}
"""Grid of the rough patch: x ∈ [0, 3] m, y ∈ [−0.6, 0.6] m."""


def canyon_centre(x):
    """y of the canyon's floor line at x (it meanders by ±4 m)."""
    return 4.0 * np.sin(2 * np.pi * np.asarray(x, float) / 60.0)


def canyon_heights():
    """(31, 25) heights z[i][j] at x = 2i, y = −24 + 2j."""
    r, (x0, y0), shape = CANYON["resolution"], CANYON["origin"], CANYON["shape"]
    X, Y = np.meshgrid(x0 + r * np.arange(shape[0]), y0 + r * np.arange(shape[1]), indexing="ij")
    across = Y - canyon_centre(X)
    walls = 16.0 / (1.0 + np.exp(-(np.abs(across) - 16.0) / 1.5))  # steep sides at |across| ≈ 16 m
    mountain = 22.0 * np.exp(-((X - 30.0) ** 2 + (across - 0.5) ** 2) / (2 * 4.0**2))
    rng = np.random.default_rng(2008)
    noise = 0.6 * rng.standard_normal(shape)
    noise = (noise + np.roll(noise, 1, 0) + np.roll(noise, 1, 1)) / 3  # gentle roughness of the floor
    return np.round(walls + mountain + noise, 3)


BEACONS = {"resolution": 2.0, "origin": (0.0, -20.0), "shape": (31, 21)}
"""Grid of the beacons valley: x ∈ [0, 60] m, y ∈ [−20, 20] m."""


def beacon_heights():
    """(31, 21) heights z[i][j] at x = 2i, y = −20 + 2j: a floor with gentle seeded bumps (< 0.5 m), a
    ridge 20 m high across the valley at x = 28–32 m, cut by a narrow gap on the straight line from
    start to goal (floor at |y| ≤ 2 m, about 4.8 m wide at 4 m height) and a wide one at y = 8–16 m
    (about 9.6 m wide)."""
    r, (x0, y0), shape = BEACONS["resolution"], BEACONS["origin"], BEACONS["shape"]
    X, Y = np.meshgrid(x0 + r * np.arange(shape[0]), y0 + r * np.arange(shape[1]), indexing="ij")
    rng = np.random.default_rng(412)
    z = np.abs(0.25 * rng.standard_normal(shape))
    ridge = (X >= 28.0) & (X <= 32.0)
    narrow = np.abs(Y) <= 2.0
    wide = (Y >= 8.0) & (Y <= 16.0)
    z[ridge & ~narrow & ~wide] = 20.0
    return np.round(z, 3)


def rough_terrain_heights(seed=5, roughness=1.0):
    """(76, 31) heights of a rough patch: a few rocks and steps on a bumpy floor, up to ~6 cm, all scaled
    by ``roughness``. Seed 5 at roughness 1 is the shipped `rough-terrain`; other seeds give other patches
    of the same kind (benchmarks); the bench's rough family is roughness 4 (docs/homotopy.md)."""
    if not (np.isfinite(roughness) and roughness > 0):
        raise ValueError(f"roughness must be positive and finite, got {roughness!r}")
    r, (x0, y0), shape = ROUGH["resolution"], ROUGH["origin"], ROUGH["shape"]
    X, Y = np.meshgrid(x0 + r * np.arange(shape[0]), y0 + r * np.arange(shape[1]), indexing="ij")
    rng = np.random.default_rng(seed)
    z = np.zeros(shape)
    for _ in range(40):
        cx, cy = rng.uniform(0.2, 2.8), rng.uniform(-0.55, 0.55)
        height, width = rng.uniform(0.01, 0.05), rng.uniform(0.06, 0.15)
        z += height * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * width**2))
    z += 0.03 / (1 + np.exp(-(X - 1.5) / 0.04))  # a step up half way
    z += 0.004 * rng.standard_normal(shape)
    return np.round(roughness * z, 4)


def write_builtin(folder=None):
    """Rewrites the shipped height grids (``canyon_heights.csv``, ``rough_terrain_heights.csv``,
    ``beacon_heights.csv``)."""
    from pathlib import Path

    from dgmc_drake.geometry.scene import scenes_folder
    from dgmc_drake.results import write_text_atomic

    folder = Path(folder) if folder is not None else scenes_folder()
    for name, heights in (
        ("canyon_heights.csv", canyon_heights()),
        ("rough_terrain_heights.csv", rough_terrain_heights()),
        ("beacon_heights.csv", beacon_heights()),
    ):
        text = "\n".join(",".join(f"{v:g}" for v in row) for row in heights) + "\n"
        write_text_atomic(folder / name, text)


if __name__ == "__main__":
    write_builtin()
