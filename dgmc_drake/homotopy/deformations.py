"""The deformations of thesis Sec. 5.3.1, applied to scenes:

- `shrunk(scene, λ, names)`: obstacles shrunk toward their centroids by the factor 1 − λ (Sec. 5.3.1.2:
  O^λ = {q_p + (1 − λ)(q_i − q_p)} for polygons; disks, spheres, cylinders and capsules by radius;
  boxes and meshes by size about their centre). At λ = 1 they would be points; SceneGraph needs a
  shape, so the factor is floored at ``floor`` (default 1 %).
- `smoothed(scene, λ, sigma)`: heightmaps filtered by the Gaussian of standard deviation λσ over
  m = round(2λσ/Δ) cells each side, normalised by η, the terrain homotopy (5.3). Edge cells are replicated
  past the grid's border.
- `mountain_centre(scene)`: q₁ for the distance-function homotopy ρ^λ = λ|q − q₁| + (1 − λ)ρ (Sec.
  5.3.1.1, applied to a program's clearance constraints by `ClearanceConstraints.set_blend`): the tallest
  point of the scene's heightmap at half its height.
"""

import dataclasses

import numpy as np

from dgmc_drake.geometry.meshes import heightmap_grid


def _check_lambda(lam):
    lam = float(lam)
    if not 0 <= lam <= 1:
        raise ValueError(f"lambda must lie in [0, 1], got {lam!r}")
    return lam


def _shrink_shape(shape, factor, planar):
    p = dict(shape.params)
    if shape.type == "polygon":
        P = p["vertices"]
        centre = _polygon_centroid(P)
        p["vertices"] = centre + factor * (P - centre)
    elif shape.type == "box":
        size = p["size"].copy()
        size[: 2 if planar else 3] *= factor
        p["size"] = size
    elif shape.type in ("sphere", "cylinder", "capsule"):
        p["radius"] = p["radius"] * factor
        if shape.type != "sphere" and not planar:
            p["length"] = p["length"] * factor
    elif shape.type == "mesh":
        V = p["vertices"]
        centre = V.mean(axis=0)
        p["vertices"] = centre + factor * (V - centre)
    else:
        raise ValueError(f"a {shape.type} is not shrunk (use smoothed for heightmaps)")
    return dataclasses.replace(shape, params=p)


def _polygon_centroid(P):
    """The area centroid of a simple polygon (its centre of mass, as in the thesis)."""
    x, y = P[:, 0], P[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = cross.sum() / 2
    return np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6 * area)


def shrunk(scene, lam, names=None, floor=0.01):
    """The scene with the named colliding obstacles (default: every one that is not a heightmap) shrunk
    by the factor max(1 − λ, floor) about their centroids."""
    lam = _check_lambda(lam)
    if not 0 < floor <= 1:
        raise ValueError(f"floor must lie in (0, 1], got {floor!r}")
    known = [o.name for o in scene.obstacles]
    if names is None:
        names = [o.name for o in scene.colliding if o.shape.type != "heightmap"]
    for name in names:
        if name not in known:
            raise ValueError(f"scene {scene.name!r} has no obstacle named {name!r}; it has {known}")
    factor = max(1.0 - lam, floor)
    if factor == 1.0:  # λ = 0 is the scene itself, to the last bit (centre + 1·(P − centre) rounds)
        return scene
    obstacles = tuple(
        dataclasses.replace(o, shape=_shrink_shape(o.shape, factor, scene.planar)) if o.name in names else o
        for o in scene.obstacles
    )
    return dataclasses.replace(scene, obstacles=obstacles)


def smooth_heights(heights, resolution, width):
    """(5.3) on a grid: the Gaussian of standard deviation ``width`` (m) over m = round(2·width/Δ) cells."""
    Z = np.asarray(heights, float)
    m = int(np.floor(2 * width / resolution + 0.5))  # halves round up, as scipy's truncate does
    if width <= 0 or m == 0:
        return Z.copy()
    offsets = resolution * np.arange(-m, m + 1)
    kernel = np.exp(-(offsets[:, None] ** 2 + offsets[None, :] ** 2) / (2 * width**2))
    kernel /= kernel.sum()  # η
    padded = np.pad(Z, m, mode="edge")
    out = np.zeros_like(Z)
    for a in range(2 * m + 1):
        for b in range(2 * m + 1):
            out += kernel[a, b] * padded[a : a + Z.shape[0], b : b + Z.shape[1]]
    return out


def smoothed(scene, lam, sigma):
    """The scene with every heightmap smoothed by (5.3) at standard deviation λσ (λ = 0: unchanged)."""
    lam = _check_lambda(lam)
    if not sigma > 0:
        raise ValueError(f"sigma must be positive, got {sigma!r}")
    obstacles = []
    for o in scene.obstacles:
        if o.shape.type == "heightmap":
            p = dict(o.shape.params)
            p["heights"] = smooth_heights(p["heights"], p["resolution"], lam * sigma)
            p["base"] = min(p["base"], float(p["heights"].min()) - 1e-3)
            o = dataclasses.replace(o, shape=dataclasses.replace(o.shape, params=p))
        obstacles.append(o)
    return dataclasses.replace(scene, obstacles=tuple(obstacles))


def mountain_centre(scene, name=None):
    """The tallest point of a heightmap (the first, or the one named) at half its height: (x, y, z/2)."""
    maps = [o for o in scene.colliding if o.shape.type == "heightmap" and (name is None or o.name == name)]
    if not maps:
        raise ValueError(f"scene {scene.name!r} has no heightmap" + (f" named {name!r}" if name else ""))
    X, Y, Z = heightmap_grid(maps[0].shape.params)
    i, j = np.unravel_index(np.argmax(Z), Z.shape)
    return np.array([X[i, j], Y[i, j], Z[i, j] / 2])


def relaxation_weight(lam):
    """w(λ) = (1 − λ)/λ, the price of the relaxed nonholonomic constraint's violation (Sec. 5.3.2): free
    at λ = 1, infinite at λ = 0, where the constraint is imposed instead (this returns 0 there)."""
    lam = _check_lambda(lam)
    return 0.0 if lam == 0 else (1 - lam) / lam
