"""`dgmc_drake.checks`, the argument checks every package uses: each refuses with one `ValueError` that
names the argument."""

import math

import numpy as np
import pytest

from dgmc_drake import checks
from dgmc_drake.limits import MAX_MAGNITUDE


def test_nonnegative_numbers():
    assert checks.nonnegative(0, "w") == 0.0 and isinstance(checks.nonnegative(2, "w"), float)
    assert checks.nonnegative(np.float32(1.5), "w") == 1.5
    for bad in (-1e-12, math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match=r"^w must be finite and non-negative, got"):
            checks.nonnegative(bad, "w")
    for bad in ("text", None, [1.0, 2.0], object()):
        with pytest.raises(ValueError, match=r"^w must be (a number|finite and non-negative)"):
            checks.nonnegative(bad, "w")


def test_nonnegative_arrays_broadcast_to_the_shape_and_are_copies():
    given = np.array([1.0, 2.0, 3.0])
    out = checks.nonnegative(given, "sigma", (3,))
    out[0] = 7.0
    assert given[0] == 1.0 and out.flags.writeable
    assert checks.nonnegative(0.5, "sigma", (2,)).tolist() == [0.5, 0.5]
    with pytest.raises(ValueError, match=r"^sigma must be finite and non-negative"):
        checks.nonnegative([1.0, -1.0, 0.0], "sigma", (3,))
    with pytest.raises(ValueError, match=r"^sigma must be a number or an array of shape \(3,\)"):
        checks.nonnegative([1.0, 2.0], "sigma", (3,))


def test_inertia_is_symmetric_positive_definite_and_bounded():
    matrix = checks.inertia(np.diag([1.0, 2.0, 3.0]), 3)
    assert matrix.dtype == float and matrix.shape == (3, 3)
    with pytest.raises(ValueError, match=r"^J must be a \(3, 3\) float matrix, got shape \(2, 2\)"):
        checks.inertia(np.eye(2), 3, "J")
    with pytest.raises(ValueError, match=r"^J must be symmetric"):
        checks.inertia([[1.0, 0.5], [0.0, 1.0]], 2, "J")
    with pytest.raises(ValueError, match=r"^J must be positive definite, but has eigenvalue -1"):
        checks.inertia(np.diag([1.0, -1.0]), 2, "J")
    with pytest.raises(ValueError, match=r"^J must have entries of magnitude at most"):
        checks.inertia(np.eye(2) * 2 * MAX_MAGNITUDE, 2, "J")
    with pytest.raises(ValueError, match=r"NaN or infinite"):
        checks.inertia([[math.nan, 0.0], [0.0, 1.0]], 2, "J")


def test_the_constructors_share_the_checks():
    """The vehicles and planners refuse through the same functions (one wording per check)."""
    from dgmc_drake.control import OrnsteinUhlenbeckForce
    from dgmc_drake.geometry.constraints import _distances
    from dgmc_drake.planning import PointMassModel
    from dgmc_drake.vehicles import Boat, Helicopter

    with pytest.raises(ValueError, match=r"^inertia must be positive definite"):
        Helicopter(inertia=np.diag([0.1, -0.1, 0.1]))
    with pytest.raises(ValueError, match=r"^damping must be symmetric"):
        Boat(damping=np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))
    with pytest.raises(ValueError, match=r"^sigma must be finite and non-negative"):
        OrnsteinUhlenbeckForce(3, [0.1, -0.1, 0.1], 1.0, 0.1)
    with pytest.raises(ValueError, match=r"^safety_distance must be finite and non-negative"):
        _distances(-0.5, None)
    with pytest.raises(ValueError, match=r"^time_weight must be finite and non-negative"):
        PointMassModel(time_weight=math.inf)


def test_the_former_names_in_mechanics_warn_and_forward():
    import dgmc_drake.mechanics as mechanics

    for former, now in (("check_positive", checks.positive), ("check_inertia", checks.inertia)):
        with pytest.warns(DeprecationWarning, match="dgmc_drake.checks"):
            assert getattr(mechanics, former) is now
    with pytest.raises(AttributeError):
        mechanics.check_nothing  # noqa: B018
