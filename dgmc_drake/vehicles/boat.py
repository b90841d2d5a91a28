"""A planar boat on SE(2) with two rear thrusters, hydrodynamic damping and wind (thesis Sec. 2.10.3).

Continuous model: M ξ̇ = ad_ξᵀ M ξ + B u − R ξ + f_wind(g), ġ = g ξ̂, with ξ = (ω, v, v⊥) (yaw, surge,
sway), u = (u_l, u_r) the thruster forces, B = [[−c, c], [1, 1], [0, 0]] (thrusters at ±c from the long
axis), R the damping and f_wind the body-frame image of a constant world-frame wind force.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import Box
from pydrake.systems.scalar_conversion import TemplateSystem

from dgmc_drake import checks
from dgmc_drake.lie import SE2
from dgmc_drake.vehicles._lie_group_vehicle import SCALARS, LieGroupVehicle_, force_arrays

if TYPE_CHECKING:
    from typing import Any

    from numpy.typing import ArrayLike
    from pydrake.systems.framework import SystemScalarConverter

    from dgmc_drake.mechanics.lie_group import ForceModel


@TemplateSystem.define("Boat_", T_list=SCALARS)
def Boat_(T: type) -> type:
    class Impl(LieGroupVehicle_(T)):
        """Boat on SE(2).

        Args:
            mass_matrix: M, the combined inertia and added mass (default diag(3, 1, 5), Sec. 2.10.3).
            damping: R, symmetric positive definite (default diag(1, 0.5, 10)), or all zeros for none.
            thruster_offset: c, m (default 0.5; the thesis leaves it symbolic).
            wind: constant world-frame wind force (F_x, F_y), N (default none).
            h: time step, s (default 0.05). map: "cay" or "exp".

        State: g (3×3 row-major, 9 entries) then ξ = (ω, v, v⊥) (3). Control: (u_l, u_r), N.
        """

        group = SE2
        control_names = ("thrust_left", "thrust_right")
        control_affine = True

        def _construct(
            self,
            mass_matrix: ArrayLike = np.diag([3.0, 1.0, 5.0]),
            damping: ArrayLike = np.diag([1.0, 0.5, 10.0]),
            thruster_offset: float = 0.5,
            wind: ArrayLike = (0.0, 0.0),
            h: float = 0.05,
            map: str = "cay",
            converter: SystemScalarConverter | None = None,
        ) -> None:
            zero = np.asarray(damping, dtype=float)
            # All zeros means no damping (the setting of Prop. 3, whose forces may not depend on ξ).
            self.damping = (
                zero.copy() if zero.shape == (3, 3) and not zero.any() else checks.inertia(damping, 3, "damping")
            )
            self.thruster_offset = checks.positive(thruster_offset, "thruster_offset")
            self.set_wind(wind)
            c = self.thruster_offset
            self.thrust_matrix = np.array([[-c, c], [1.0, 1.0], [0.0, 0.0]])
            LieGroupVehicle_(T).__init__(self, mass_matrix, h, map, "boat", converter)

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                other.integrator.inertia,
                other.damping,
                other.thruster_offset,
                other.wind,
                other.h,
                other.map,
                converter=converter,
            )

        @property
        def force_depends_on_velocity(self) -> bool:
            return bool(np.any(self.damping))

        def force_terms(
            self, g: ArrayLike, xi: ArrayLike, control: ArrayLike
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            """F = B u − R ξ + (0, Rᵀw): thrust, damping and the body image of the wind."""
            batch, dtype, dF_dg, dF_dxi, dF_dc = force_arrays(g, xi, control, 3, 3, 2)
            g, xi, control = np.asarray(g), np.asarray(xi), np.asarray(control)
            wind_body = np.einsum("...ai,a->...i", g[..., :2, :2], self.wind)
            F = np.zeros(batch + (3,), dtype)
            F[...] = control @ self.thrust_matrix.T - xi @ self.damping.T
            F[..., 1:] += wind_body
            for i in range(2):  # ∂(Rᵀw)_i/∂R_ai = w_a
                dF_dg[..., 1 + i, :2, i] = self.wind
            dF_dxi[...] = -self.damping
            dF_dc[...] = self.thrust_matrix
            return F, dF_dg, dF_dxi, dF_dc

        disturbance_size = 2
        """The ``disturbance`` input: a world-frame force (F_x, F_y), N, held over each step (e.g. a gusty
        current), beside the constant ``wind``: `world_force_model`."""

        def world_force_model(self, world_force: ArrayLike) -> ForceModel:
            """The force model ``(g, xi) -> (F, dF/dδ, dF/dξ)`` of a world-frame force w (N, (F_x, F_y)) for
            `step`'s ``external``: F = (0, Rᵀw), as the wind; for g·exp(δ) its image turns by −δ_θ."""
            w = np.asarray(world_force, dtype=float)
            if w.shape[-1:] != (2,) or not np.all(np.isfinite(w)):
                raise ValueError(f"world_force must be finite (F_x, F_y), got {world_force!r}")

            def force(g, xi):
                body = np.einsum("...ai,...a->...i", np.asarray(g)[..., :2, :2], w)
                F = np.concatenate([np.zeros_like(body[..., :1]), body], -1)
                d_force_d_g = np.zeros(body.shape[:-1] + (3, 3), dtype=body.dtype)
                d_force_d_g[..., 1, 0], d_force_d_g[..., 2, 0] = body[..., 1], -body[..., 0]
                return F, d_force_d_g, np.zeros(body.shape[:-1] + (3, 3))

            return force

        wind_description = "a world-frame force (F_x, F_y), N"

        def parameters(self) -> dict[str, Any]:
            return {
                "mass_matrix": self.integrator.inertia,
                "damping": self.damping,
                "thruster_offset": self.thruster_offset,
                "wind": self.wind,
                "h": self.h,
                "map": self.map,
            }

        def default_shape(self) -> Box:
            return Box(1.2, 0.5, 0.2)

    return Impl


Boat = Boat_[None]
