"""A simple helicopter on SE(3) (thesis Sec. 2.10.2): collective and yaw controls, blade pitch and roll.

Continuous model (2.3) on SE(3) with ξ = (ω, v): 𝕀ξ̇ = ad_ξᵀ 𝕀ξ + u_c f¹(φ) + u_ψ f² + f_g(R), 𝕀 =
diag(J, m I₃), and gravity f_g(R) = (0, Rᵀ(0, 0, −m g)).

Control covectors, derived from the rotor geometry (the thesis prints f¹ with five entries; its torque
part is confirmed below, its force part is missing the sideways component):

- Main rotor: hub at r_t = (0, 0, d_t) above the centre of mass; its thrust has magnitude m·u_c along the
  rotor axis tilted forward by the blade pitch φ_p and sideways by the blade roll φ_r,
  n(φ) = R_y(φ_p) R_x(φ_r) e_z = (sin φ_p cos φ_r, −sin φ_r, cos φ_p cos φ_r), a unit vector. The torque is
  r_t × n = (d_t sin φ_r, d_t sin φ_p cos φ_r, 0): the thesis' torque entries. So
  f¹(φ) = m (d_t sin φ_r, d_t sin φ_p cos φ_r, 0, sin φ_p cos φ_r, −sin φ_r, cos φ_p cos φ_r).
- Tail rotor: at r_r = (−d_r, 0, 0), pushing along −y with magnitude m·u_ψ: torque r_r × (−e_y) = d_r e_z.
  So f² = m (0, 0, d_r, 0, −1, 0), as printed.

Controls are per unit mass (accelerations, m/s²), as in the trim numbers of Sec. 4.4.3
(u_c = 5.89 for v = 15 m/s, ω_z = 30°/s).
"""

import numpy as np
from pydrake.systems.scalar_conversion import TemplateSystem
from pydrake.geometry import Box

from dgmc_drake.lie import SE3
from dgmc_drake.lie.so3 import skew
from dgmc_drake.mechanics import check_inertia, check_positive
from dgmc_drake.vehicles._lie_group_vehicle import SCALARS, LieGroupVehicle_

GRAVITY = 9.81


@TemplateSystem.define("Helicopter_", T_list=SCALARS)
def Helicopter_(T):
    class Impl(LieGroupVehicle_(T)):
        """Helicopter on SE(3) with control parameters (blade angles).

        Args:
            mass: m, kg (default 1; the thesis gives no numbers).
            inertia: J, principal rotational inertia (default diag(0.1, 0.15, 0.08) kg·m²).
            rotor_height: d_t, m (default 0.2). tail_arm: d_r, m (default 0.6).
            gravity: g, m/s² (default 9.81).
            h: time step, s (default 0.02). map: "cay" or "exp".

        State: g (4×4 row-major, 16 entries) then ξ = (ω, v) (6). Control: (u_c, u_ψ, φ_p, φ_r):
        collective and yaw per unit mass (m/s²), blade pitch and roll (rad).
        """

        group = SE3
        control_names = ("collective", "yaw", "blade_pitch", "blade_roll")
        control_parameter_names = ("blade_pitch", "blade_roll")

        def _construct(self, mass=1.0, inertia=np.diag([0.1, 0.15, 0.08]), rotor_height=0.2, tail_arm=0.6,
                       gravity=GRAVITY, h=0.02, map="cay", converter=None):
            self.mass = check_positive(mass, "mass")
            self.rotational_inertia = check_inertia(inertia, 3, "inertia")
            self.rotor_height = check_positive(rotor_height, "rotor_height")
            self.tail_arm = check_positive(tail_arm, "tail_arm")
            self.gravity = check_positive(gravity, "gravity")
            full = np.zeros((6, 6))
            full[:3, :3] = self.rotational_inertia
            full[3:, 3:] = self.mass * np.eye(3)
            LieGroupVehicle_(T).__init__(self, full, h, map, "helicopter", converter)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.mass, other.rotational_inertia, other.rotor_height, other.tail_arm, other.gravity, other.h, other.map, converter=converter)

        def control_covectors(self, blade_pitch, blade_roll):
            """(f¹(φ), f²) as the columns of a (6, 2) matrix."""
            sp, cp, sr, cr = np.sin(blade_pitch), np.cos(blade_pitch), np.sin(blade_roll), np.cos(blade_roll)
            d_t, d_r = self.rotor_height, self.tail_arm
            main = np.array([d_t * sr, d_t * sp * cr, 0.0, sp * cr, -sr, cp * cr])
            tail = np.array([0.0, 0.0, d_r, 0.0, -1.0, 0.0])
            return self.mass * np.stack([main, tail], -1)

        def control_covector_derivatives(self, blade_pitch, blade_roll):
            """∂f^i/∂φ_j as a (6, 2, 2) array [entry, covector i, parameter j] (the tail rotor's is zero);
            for the indirect method's (2.43)."""
            sp, cp, sr, cr = np.sin(blade_pitch), np.cos(blade_pitch), np.sin(blade_roll), np.cos(blade_roll)
            d_t = self.rotor_height
            zero = 0.0 * sp
            d_pitch = np.array([zero, d_t * cp * cr, zero, cp * cr, zero, -sp * cr])
            d_roll = np.array([d_t * cr, -d_t * sp * sr, zero, -sp * sr, -cr, -cp * sr])
            out = np.zeros((6, 2, 2), dtype=d_pitch.dtype)
            out[:, 0, 0], out[:, 0, 1] = d_pitch, d_roll
            return self.mass * out

        def body_force(self, g, xi, control):
            u_c, u_psi, blade_pitch, blade_roll = control
            weight = g[:3, :3].T @ np.array([0.0, 0.0, -self.mass * self.gravity])
            force = self.control_covectors(blade_pitch, blade_roll) @ np.array([u_c, u_psi])
            force = force + np.concatenate([np.zeros(3), weight])  # a new array: weight may be AutoDiffXd with float controls
            # Along g·exp(δ), Rᵀa turns to exp(−δ̂_ω)Rᵀa: d(Rᵀa)/dδ_ω = skew(Rᵀa).
            d_force_d_g = np.zeros((6, 6), dtype=weight.dtype)
            d_force_d_g[3:, :3] = skew(weight)
            return force, d_force_d_g, np.zeros((6, 6))

        def parameters(self):
            return {"mass": self.mass, "inertia": self.rotational_inertia, "rotor_height": self.rotor_height,
                    "tail_arm": self.tail_arm, "gravity": self.gravity, "h": self.h, "map": self.map}

        def default_shape(self):
            return Box(0.8, 0.25, 0.3)

    return Impl


Helicopter = Helicopter_[None]
