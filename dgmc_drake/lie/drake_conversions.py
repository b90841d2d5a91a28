"""Conversions between the numpy group elements used here and Drake's `RotationMatrix`/`RigidTransform`.

SE(2) elements map to planar `RigidTransform`s: rotation about z by θ, translation (x, y, 0).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from dgmc_drake.lie.se2 import SE2
from dgmc_drake.lie.se3 import SE3
from dgmc_drake.lie.so3 import SO3

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from dgmc_drake.lie.group import LieGroup


def to_rotation_matrix(R: ArrayLike) -> RotationMatrix | list[RotationMatrix]:
    """A 3×3 rotation (numpy) as a Drake `RotationMatrix`; a batch gives a list."""
    R = SO3.checked_element(R, "R")
    if R.ndim > 2:
        return [to_rotation_matrix(m) for m in R.reshape(-1, 3, 3)]
    return RotationMatrix(np.array(R, dtype=float))


def from_rotation_matrix(rotation: RotationMatrix) -> np.ndarray:
    """A Drake `RotationMatrix` as a 3×3 numpy array."""
    if not isinstance(rotation, RotationMatrix):
        raise ValueError(f"rotation must be a pydrake RotationMatrix, got {type(rotation).__name__}")
    return rotation.matrix().copy()


def to_rigid_transform(g: ArrayLike) -> RigidTransform | list[RigidTransform]:
    """An SE(3) element (4×4) or SE(2) element (3×3) as a Drake `RigidTransform`; a batch gives a list."""
    g = np.asarray(g)
    if g.ndim >= 2 and g.shape[-2:] == (4, 4):
        g = SE3.checked_element(g, "g")
        if g.ndim > 2:
            return [to_rigid_transform(m) for m in g.reshape(-1, 4, 4)]
        return RigidTransform(RotationMatrix(np.array(g[:3, :3], dtype=float)), np.array(g[:3, 3], dtype=float))
    if g.ndim >= 2 and g.shape[-2:] == (3, 3):
        g = SE2.checked_element(g, "g")
        if g.ndim > 2:
            return [to_rigid_transform(m) for m in g.reshape(-1, 3, 3)]
        theta = np.arctan2(g[1, 0], g[0, 0])
        return RigidTransform(RotationMatrix.MakeZRotation(theta), [g[0, 2], g[1, 2], 0.0])
    raise ValueError(f"g must have shape (..., 4, 4) for SE3 or (..., 3, 3) for SE2, got shape {g.shape}")


def from_rigid_transform(transform: RigidTransform, group: LieGroup = SE3, tolerance: float = 1e-9) -> np.ndarray:
    """A Drake `RigidTransform` as a 4×4 SE(3) element, or as a 3×3 SE(2) element if `group` is SE2.

    For SE2 the transform must be planar (rotation about z, zero z translation) to `tolerance`.
    """
    if not isinstance(transform, RigidTransform):
        raise ValueError(f"transform must be a pydrake RigidTransform, got {type(transform).__name__}")
    matrix = transform.GetAsMatrix4()
    if group is SE3:
        return matrix
    if group is not SE2:
        raise ValueError(f"group must be SE3 or SE2, got {group!r}")
    off_plane = max(np.max(np.abs(matrix[2, :3] - [0, 0, 1])), np.max(np.abs(matrix[:2, 2])), abs(matrix[2, 3]))
    if off_plane > tolerance:
        raise ValueError(
            f"transform is not planar (rotation about z and zero z translation): off-plane part {off_plane:.3g} "
            f"exceeds tolerance {tolerance:g}"
        )
    return np.array(
        [[matrix[0, 0], matrix[0, 1], matrix[0, 3]], [matrix[1, 0], matrix[1, 1], matrix[1, 3]], [0, 0, 1.0]]
    )
