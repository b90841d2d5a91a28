"""The state layout shared by the nonholonomic vehicles on M × SE(2) (thesis Ch. 3).

State: g (3×3, row-major), the body velocity ξ (3), the shape r (2) and the shape velocity u (2), all at
the current node. ξ is fixed by the constraints given (r, u) (and, for the snakeboard, the momentum
along the allowed symmetry direction), so it is an output of the model, not a free input.
"""

import numpy as np

from dgmc_drake.lie import SE2
from dgmc_drake.mechanics import check_positive
from dgmc_drake.vehicles._vehicle_system import VehicleSystem


class NonholonomicVehicle(VehicleSystem):
    """Base of `Car` and `Snakeboard`: shape (r, u) appended to (g, ξ); see `VehicleSystem` for ports."""

    group = SE2
    shape_names = ()

    def __init__(self, h, alpha, name):
        if isinstance(alpha, bool) or not np.isscalar(alpha) or not 0.0 <= float(alpha) <= 1.0:
            raise ValueError(f"alpha must be a number in [0, 1], got {alpha!r}")
        self.alpha = float(alpha)
        super().__init__(check_positive(h, "h"), name)

    def shape(self, state):
        """r from a state vector."""
        return np.asarray(state[12:14], dtype=float)

    def shape_velocity(self, state):
        """u from a state vector."""
        return np.asarray(state[14:16], dtype=float)

    def _pack(self, g, xi, r, u):
        return np.concatenate([np.asarray(g, dtype=float).ravel(), xi, r, u])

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
