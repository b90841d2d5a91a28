"""A planar boat on SE(2) with two rear thrusters, hydrodynamic damping and wind (thesis Sec. 2.10.3).

Continuous model: M ξ̇ = ad_ξᵀ M ξ + B u − R ξ + f_wind(g), ġ = g ξ̂, with ξ = (ω, v, v⊥) (yaw, surge,
sway), u = (u_l, u_r) the thruster forces, B = [[−c, c], [1, 1], [0, 0]] (thrusters at ±c from the long
axis), R the damping and f_wind the body-frame image of a constant world-frame wind force.
"""

import numpy as np
from pydrake.systems.scalar_conversion import TemplateSystem
from pydrake.geometry import Box

from dgmc_drake.lie import SE2
from dgmc_drake.mechanics import check_inertia, check_positive
from dgmc_drake.vehicles._lie_group_vehicle import SCALARS, LieGroupVehicle_

_J = np.array([[0.0, -1.0], [1.0, 0.0]])


@TemplateSystem.define("Boat_", T_list=SCALARS)
def Boat_(T):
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

        def _construct(self, mass_matrix=np.diag([3.0, 1.0, 5.0]), damping=np.diag([1.0, 0.5, 10.0]),
                       thruster_offset=0.5, wind=(0.0, 0.0), h=0.05, map="cay", converter=None):
            zero = np.asarray(damping, dtype=float)
            # All zeros means no damping (the setting of Prop. 3, whose forces may not depend on ξ).
            self.damping = zero.copy() if zero.shape == (3, 3) and not zero.any() else check_inertia(damping, 3, "damping")
            self.thruster_offset = check_positive(thruster_offset, "thruster_offset")
            wind = np.asarray(wind, dtype=float)
            if wind.shape != (2,) or not np.all(np.isfinite(wind)):
                raise ValueError(f"wind must be a finite (F_x, F_y) pair, got {wind.tolist()}")
            self.wind = wind
            c = self.thruster_offset
            self.thrust_matrix = np.array([[-c, c], [1.0, 1.0], [0.0, 0.0]])
            LieGroupVehicle_(T).__init__(self, mass_matrix, h, map, "boat", converter)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.integrator.inertia, other.damping, other.thruster_offset, other.wind, other.h, other.map, converter=converter)

        def body_force(self, g, xi, control):
            rotation_t = g[:2, :2].T
            wind_body = rotation_t @ self.wind
            force = self.thrust_matrix @ control - self.damping @ xi + np.concatenate([[0.0], wind_body])
            # Along g·exp(δ), the body image of the wind turns by −δ_θ: d(Rᵀw)/dδ_θ = −J Rᵀw.
            d_force_d_g = np.zeros((3, 3), dtype=wind_body.dtype)
            d_force_d_g[1:, 0] = -_J @ wind_body
            return force, d_force_d_g, -self.damping

        def parameters(self):
            return {"mass_matrix": self.integrator.inertia, "damping": self.damping, "thruster_offset": self.thruster_offset,
                    "wind": self.wind, "h": self.h, "map": self.map}

        def default_shape(self):
            return Box(1.2, 0.5, 0.2)

    return Impl


Boat = Boat_[None]
