"""Round trips between numpy group elements and Drake's RotationMatrix / RigidTransform."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from dgmc_drake.lie import (
    SE2,
    SE3,
    SO3,
    from_rigid_transform,
    from_rotation_matrix,
    to_rigid_transform,
    to_rotation_matrix,
)


def test_rotation_round_trip_and_composition():
    R = SO3.exp(np.array([0.3, -1.2, 2.0]))
    drake = to_rotation_matrix(R)
    np.testing.assert_allclose(drake.matrix(), R, atol=1e-15)
    np.testing.assert_allclose(from_rotation_matrix(drake), R)
    other = RotationMatrix(RollPitchYaw(0.1, 0.2, 0.3))
    np.testing.assert_allclose((drake @ other).matrix(), R @ other.matrix(), atol=1e-15)
    assert len(to_rotation_matrix(SO3.exp(np.ones((3, 3))))) == 3


def test_se3_round_trip_and_action_on_points():
    g = SE3.exp(np.array([0.3, -1.2, 2.0, 1.0, 2.0, -3.0]))
    X = to_rigid_transform(g)
    np.testing.assert_allclose(X.GetAsMatrix4(), g, atol=1e-15)
    np.testing.assert_allclose(from_rigid_transform(X), g, atol=1e-15)
    point = np.array([0.5, -0.2, 4.0])
    np.testing.assert_allclose(X @ point, (g @ np.append(point, 1.0))[:3], atol=1e-14)


def test_se2_embeds_in_the_plane():
    g = SE2.exp(np.array([2.5, 1.0, -2.0]))
    X = to_rigid_transform(g)
    np.testing.assert_allclose(X.translation()[2], 0.0)
    np.testing.assert_allclose(RollPitchYaw(X.rotation()).yaw_angle(), 2.5, atol=1e-14)
    np.testing.assert_allclose(from_rigid_transform(X, group=SE2), g, atol=1e-15)
    with pytest.raises(ValueError, match="transform is not planar"):
        from_rigid_transform(RigidTransform(RollPitchYaw(0.1, 0, 0), [0, 0, 0]), group=SE2)


def test_bad_input():
    with pytest.raises(ValueError, match=r"R with shape \(3, 3\) is not an element of SO3"):
        to_rotation_matrix(np.ones((3, 3)))
    with pytest.raises(
        ValueError, match=r"g must have shape \(\.\.\., 4, 4\) for SE3 or \(\.\.\., 3, 3\) for SE2, got shape \(5, 5\)"
    ):
        to_rigid_transform(np.eye(5))
    with pytest.raises(ValueError, match="transform must be a pydrake RigidTransform, got ndarray"):
        from_rigid_transform(np.eye(4))
    with pytest.raises(ValueError, match="rotation must be a pydrake RotationMatrix"):
        from_rotation_matrix(np.eye(3))
