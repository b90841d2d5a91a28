"""The state layout shared by the nonholonomic vehicles on M × SE(2) (thesis Ch. 3).

State: g (3×3, row-major), the body velocity ξ (3), the shape r (2) and the shape velocity u (2), all at
the current node. ξ is fixed by the constraints given (r, u) (and, for the snakeboard, the momentum
along the allowed symmetry direction), so it is an output of the model, not a free input.
"""

import math
from functools import cache

import numpy as np

from dgmc_drake.lie import SE2
from dgmc_drake.mechanics import check_fraction
from dgmc_drake.vehicles._vehicle_system import VehicleSystem_, _entries


def scalar_math(x):
    """`math` for floats (fast), numpy for Drake scalars (AutoDiffXd): the steps run on either."""
    return math if isinstance(x, float) else np


def advance_pose(c, s, x, y, turn, length, trig):
    """(cos θ, sin θ, x, y) moved along the SE(2) exponential arc with body displacement (hω, hv, 0) =
    (turn, length, 0) (Sec. 2.6.2): in the body frame (sin t, 1 − cos t)·hv/t, with 1 − cos t written
    sin²t/(1 + cos t) so that nothing cancels as t → 0; one sine and one cosine per step."""
    st, ct = trig.sin(turn), trig.cos(turn)
    if turn != 0.0:
        forward, side = length * st / turn, length * st * st / ((1 + ct) * turn)
    else:
        forward, side = length, 0.0 * length
    return c * ct - s * st, s * ct + c * st, x + c * forward - s * side, y + s * forward + c * side


@cache
def NonholonomicVehicle_(T):
    """The nonholonomic vehicle base class for the scalar type T (float or AutoDiffXd)."""

    class NonholonomicVehicle(VehicleSystem_(T)):
        """Base of `Car` and `Snakeboard`: shape (r, u) appended to (g, ξ); see `VehicleSystem` for ports."""

        group = SE2
        shape_names = ()

        def __init__(self, h, alpha, name, converter=None):
            self.alpha = check_fraction(alpha, "alpha")
            VehicleSystem_(T).__init__(self, h, name, converter)

        def shape(self, state):
            """r from a state vector."""
            return _entries(state[12:14])

        def shape_velocity(self, state):
            """u from a state vector."""
            return _entries(state[14:16])

        def _pack(self, g, xi, r, u):
            return np.concatenate([_entries(np.asarray(g).ravel()), xi, r, u])

        def _configuration_argument(self, configuration):
            g = SE2.identity() if configuration is None else SE2.checked_element(configuration, "configuration")
            if g.ndim != 2:
                raise ValueError(f"configuration must be one 3x3 SE(2) element, got shape {g.shape}")
            return np.asarray(g, dtype=float)

        @staticmethod
        def _pair(value, name):
            array = np.zeros(2) if value is None else np.asarray(value, dtype=float)
            if array.shape != (2,) or not np.all(np.isfinite(array)):
                raise ValueError(f"{name} must be two finite numbers, got {np.asarray(value).tolist()}")
            return array

    return NonholonomicVehicle


NonholonomicVehicle = NonholonomicVehicle_(float)
