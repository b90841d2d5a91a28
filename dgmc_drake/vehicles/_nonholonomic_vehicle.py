"""The state layout shared by the nonholonomic vehicles on M × SE(2) (thesis Ch. 3).

State: g (3×3, row-major), the body velocity ξ (3), the shape r (2) and the shape velocity u (2), all at
the current node. ξ is fixed by the constraints given (r, u) (and, for the snakeboard, the momentum
along the allowed symmetry direction), so it is an output of the model, not a free input.

Local coordinates (`retract`, `local`) follow the state layout without the dependent velocity: δ =
(δ_g (3), the free velocity coordinates (`free_velocity_names`: none for the car, the snakeboard's speed
c), δ_r (2), δ_u (2)); g moves by g·τ(δ_g) (default τ = exp, the integrators' map (3.39)), the rest is
added, and ξ is recomputed from the constraints. `step` refuses a configuration off SE(2) by more than
`lie.MEMBERSHIP_TOLERANCE` = 1e-6.
"""

from __future__ import annotations

import math
import warnings
from functools import cache
from typing import TYPE_CHECKING

import numpy as np

from dgmc_drake import checks
from dgmc_drake.lie import SE2
from dgmc_drake.vehicles._vehicle_system import VehicleSystem_, _entries

if TYPE_CHECKING:
    from collections.abc import Sequence
    from types import ModuleType

    from numpy.typing import ArrayLike
    from pydrake.autodiffutils import AutoDiffXd
    from pydrake.systems.framework import SystemScalarConverter

    Scalar = float | AutoDiffXd
    """A scalar of the nonholonomic steps: a float or an AutoDiffXd."""


def scalar_math(x: object) -> ModuleType:
    """`math` for floats (fast), numpy for Drake scalars (AutoDiffXd): the steps run on either."""
    return math if isinstance(x, float) else np


def advance_pose(
    c: Scalar, s: Scalar, x: Scalar, y: Scalar, turn: Scalar, length: Scalar, trig: ModuleType
) -> tuple[Scalar, Scalar, Scalar, Scalar]:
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
def NonholonomicVehicle_(T: type) -> type:
    """The nonholonomic vehicle base class for the scalar type T (float or AutoDiffXd)."""

    class NonholonomicVehicle(VehicleSystem_(T)):
        """Base of `Car` and `Snakeboard`: shape (r, u) appended to (g, ξ); see `VehicleSystem` for ports."""

        group = SE2
        shape_names = ()
        shape_velocity_names = ()
        """The names of the shape rates u, in the order of ``shape_names``."""
        free_velocity_names = ()
        """The body-velocity coordinates the constraints leave free (in `retract`'s δ after δ_g)."""
        map = "exp"
        """The τ of the update's segments g_{k+1} = g_k exp(hξ_k): exponential arcs (3.39)."""
        force_rule = "alpha-quadrature"
        """How `step` applies the controls: at the quadrature point t_k + αh of each step (3.39)."""
        symbolic_reason = (
            "the explicit update branches on values (the exponential arc's small-turn case, float fast "
            "paths), so it has no symbolic form"
        )

        def __init__(self, h: float, alpha: float, name: str, converter: SystemScalarConverter | None = None) -> None:
            self.alpha = checks.fraction(alpha, "alpha")
            VehicleSystem_(T).__init__(self, h, name, converter)

        def state_slices(self) -> dict[str, slice | int]:
            """`VehicleSystem.state_slices` with the shape r (entries 12–13), its rates u (14–15) and each of
            ``shape_names`` and ``shape_velocity_names`` by name."""
            slices = VehicleSystem_(T).state_slices(self)
            slices.update(shape=slice(12, 14), shape_velocity=slice(14, 16))
            slices.update({name: 12 + i for i, name in enumerate(self.shape_names)})
            slices.update({name: 14 + i for i, name in enumerate(self.shape_velocity_names)})
            return slices

        def reduced_dynamics(
            self, y: Sequence[Scalar] | np.ndarray, control: Sequence[Scalar] | np.ndarray
        ) -> tuple[Scalar, ...]:
            """ẏ of the reduced continuous equations in the vehicle's coordinates y (a tuple; see the vehicle)."""
            raise NotImplementedError

        def continuous_dynamics(
            self, y: Sequence[Scalar] | np.ndarray, control: Sequence[Scalar] | np.ndarray
        ) -> tuple[Scalar, ...]:
            """Deprecated: the former name of `reduced_dynamics` (the Lie-group vehicles'
            ``continuous_dynamics(g, xi, control)`` is another function)."""
            warnings.warn(
                "continuous_dynamics(y, control) of a nonholonomic vehicle is now reduced_dynamics(y, control)",
                DeprecationWarning,
                stacklevel=2,
            )
            return self.reduced_dynamics(y, control)

        def shape(self, state: ArrayLike) -> np.ndarray:
            """r from a state vector."""
            return _entries(state[12:14])

        def shape_velocity(self, state: ArrayLike) -> np.ndarray:
            """u from a state vector."""
            return _entries(state[14:16])

        # ------------------------------------------------------------------ local coordinates
        @property
        def tangent_size(self) -> int:
            """Length of δ in `retract` and `local`: 3 + the free velocity coordinates + 4 (module docstring)."""
            return 7 + len(self.free_velocity_names)

        def free_velocity(self, state: ArrayLike) -> np.ndarray:
            """The free body-velocity coordinates of a state (`free_velocity_names`; subclasses)."""
            return _entries(np.zeros(0))

        def constrained_velocity(self, shape: ArrayLike, shape_velocity: ArrayLike, free: ArrayLike) -> np.ndarray:
            """ξ from the shape r, the shape velocity u and the free coordinates (subclasses)."""
            raise NotImplementedError

        def retract(self, state: ArrayLike, delta: ArrayLike, map: str | None = None) -> np.ndarray:
            """state ⊕ δ: g·τ(δ_g) (τ = exp, or ``map``), the free velocity, r and u moved by their parts of
            δ (module docstring), and ξ recomputed from the constraints: a consistent state for any δ."""
            state, g = self._element_of(state, "state")
            delta, f = self._delta_argument(delta), len(self.free_velocity_names)
            moved = g @ self._chart(map, "exp")(delta[:3])
            free = self.free_velocity(state) + delta[3 : 3 + f]
            r, u = self.shape(state) + delta[3 + f : 5 + f], self.shape_velocity(state) + delta[5 + f :]
            return self._pack(moved, _entries(self.constrained_velocity(r, u, free)), _entries(r), _entries(u))

        def local(self, state: ArrayLike, reference: ArrayLike, map: str | None = None) -> np.ndarray:
            """state ⊖ reference = (τ⁻¹(g_ref⁻¹ g), the differences of the free velocity, r and u): the δ
            with ``retract(reference, δ) == state`` for states whose ξ satisfies the constraints (as every
            state `initial_state` and `step` make does), while the relative turn stays below a half turn."""
            state, g = self._element_of(state, "state")
            reference, g_ref = self._element_of(reference, "reference")
            relative = self.group.inverse(g_ref) @ g
            return np.concatenate(
                [
                    _entries(self._chart(map, "exp").inv(relative)),
                    self.free_velocity(state) - self.free_velocity(reference),
                    self.shape(state) - self.shape(reference),
                    self.shape_velocity(state) - self.shape_velocity(reference),
                ]
            )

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
