"""A tracking controller for the helicopter (`Helicopter`, thesis Sec. 2.10.2) round a nominal path of
its own integrator: an outer translational law gives a commanded acceleration correction, an inner
geometric attitude loop on SO(3) (Lee, Leok & McClamroch, "Geometric tracking control of a quadrotor UAV
on SE(3)", 2010) turns it into a rotor thrust and body moment, and the exact inverse of the rotor's
control map gives the controls. Everything is vectorised over a batch of m states.

Control map (`rotor_wrench`, `rotor_controls`). The rotor forces of `Helicopter.body_force` are
m u_c n(φ) at the hub r_t = (0, 0, d_t) with n(φ) = (sin φ_p cos φ_r, −sin φ_r, cos φ_p cos φ_r), and
m u_ψ along −y at the tail r_r = (−d_r, 0, 0). So the body moment is M = m (d_t u_c sin φ_r,
d_t u_c sin φ_p cos φ_r, d_r u_ψ) and the force along the body z-axis is T = m u_c cos φ_p cos φ_r. The
four controls and (T, M) determine each other: u_c n(φ) = (M_y/(m d_t), −M_x/(m d_t), T/m), so
u_c = |(M_y/(m d_t), M_x/(m d_t), T/m)|, φ_p = atan2(M_y/(m d_t), T/m), φ_r = asin(M_x/(m d_t u_c)) and
u_ψ = M_z/(m d_r): a closed-form inverse (no iteration), exact for u_c > 0 (|φ_p|, |φ_r| < π/2 when
T > 0). The blade tilt that makes a moment also tilts the rotor force (body x and y components M_y/d_t
and −M_x/d_t − m u_ψ); these are not commanded, and the attitude loop absorbs them.

Tracking law (`HelicopterTracker.controls`). At node k with the nominal state (g_k^nom, ν_k^nom) and
controls u_k^nom (whose rotor force per unit mass in the world frame is f^nom = R^nom F_force(u^nom)/m)
and a commanded acceleration correction Δa (world, m/s², e.g. the translational law's
−L(x̂ − x^nom)):

- commanded rotor force per unit mass f = f^nom + Δa; the desired attitude R_d = Rot(f̂^nom → f̂) R^nom
  tilts the nominal attitude by the smallest rotation that turns the nominal force direction onto the
  commanded one (heading kept to first order);
- thrust along the actual body z-axis T = m f·(R e₃) (Lee's projection);
- moment M = M^nom − J(k_R e_R + k_ω e_ω), e_R = ½ vee(R_dᵀR − RᵀR_d), e_ω = ω − RᵀR_d ω^nom, with
  k_R = ω_n², k_ω = 2ζω_n (attitude natural frequency ω_n and damping ζ) and J the rotational inertia;
- controls from (T, M) by the exact inverse.

With zero tracking error (R = R^nom, ω = ω^nom, Δa = 0) the commands are exactly the nominal controls,
so the undisturbed closed loop reproduces the nominal path. The attitude and angular velocity are taken
as measured (an attitude reference); the translational state enters only through Δa.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgmc_drake import checks
from dgmc_drake.lie.so3 import skew, unskew

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from dgmc_drake.vehicles.helicopter import Helicopter


def rotor_wrench(helicopter: Helicopter, controls: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """(T (m,), M (m, 3)): the rotor force along the body z-axis (N) and the body moment (N·m) of
    controls (m, 4) = (u_c, u_ψ, φ_p, φ_r) (module docstring)."""
    u = np.atleast_2d(np.asarray(controls, float))
    m, d_t, d_r = helicopter.mass, helicopter.rotor_height, helicopter.tail_arm
    u_c, u_psi, sp, cp, sr, cr = u[:, 0], u[:, 1], np.sin(u[:, 2]), np.cos(u[:, 2]), np.sin(u[:, 3]), np.cos(u[:, 3])
    return m * u_c * cp * cr, m * np.stack([d_t * u_c * sr, d_t * u_c * sp * cr, d_r * u_psi], -1)


def rotor_controls(helicopter: Helicopter, thrust: ArrayLike, moment: ArrayLike) -> np.ndarray:
    """The controls (m, 4) whose rotor force along body z is ``thrust`` (m,) N and whose body moment is
    ``moment`` (m, 3) N·m: the closed-form inverse of `rotor_wrench` (module docstring)."""
    thrust = np.atleast_1d(np.asarray(thrust, float))
    moment = np.atleast_2d(np.asarray(moment, float))
    m, d_t, d_r = helicopter.mass, helicopter.rotor_height, helicopter.tail_arm
    x, y, z = moment[:, 1] / (m * d_t), moment[:, 0] / (m * d_t), thrust / m
    u_c = np.sqrt(x * x + y * y + z * z)
    roll = np.arcsin(np.clip(y / np.maximum(u_c, 1e-300), -1.0, 1.0))
    return np.stack([u_c, moment[:, 2] / (m * d_r), np.arctan2(x, z), roll], -1)


def _align(a, b):
    """The smallest rotations (m, 3, 3) turning unit vectors a (m, 3) onto b (m, 3) (Rodrigues)."""
    v = np.cross(a, b)
    c = np.sum(a * b, -1)
    V = skew(v)
    return np.eye(3) + V + V @ V / np.maximum(1.0 + c, 1e-12)[:, None, None]


class HelicopterTracker:
    """The helicopter's tracking controller (module docstring).

    Args:
        helicopter: the `Helicopter`.
        attitude_frequency: ω_n, rad/s, of the attitude loop (default 10: ten times the translational
            loop's ≈ 1 rad/s, so the commanded accelerations are realised with little lag; with the
            planning step h = 0.1 s the discrete loop loses stability near ω_n h ≈ 1.5).
        attitude_damping: ζ (default 0.7).
    """

    def __init__(self, helicopter: Helicopter, attitude_frequency: float = 10.0, attitude_damping: float = 0.7) -> None:
        self.helicopter = helicopter
        self.attitude_frequency = checks.positive(attitude_frequency, "attitude_frequency")
        self.attitude_damping = checks.positive(attitude_damping, "attitude_damping")

    def nominal_force(self, configurations: ArrayLike, controls: ArrayLike) -> np.ndarray:
        """The rotor force per unit mass in the world frame (m, 3) of controls (m, 4) at configurations (m, 4, 4)."""
        u = np.atleast_2d(np.asarray(controls, float))
        sp, cp, sr, cr = np.sin(u[:, 2]), np.cos(u[:, 2]), np.sin(u[:, 3]), np.cos(u[:, 3])
        body = np.stack([u[:, 0] * sp * cr, -u[:, 0] * sr - u[:, 1], u[:, 0] * cp * cr], -1)
        return np.einsum("mij,mj->mi", np.asarray(configurations, float)[:, :3, :3], body)

    def controls(
        self,
        configurations: ArrayLike,
        velocities: ArrayLike,
        nominal_configurations: ArrayLike,
        nominal_velocities: ArrayLike,
        nominal_controls: ArrayLike,
        correction: ArrayLike,
    ) -> np.ndarray:
        """The controls (m, 4) at states (configurations (m, 4, 4), node velocities (m, 6)) tracking the
        nominal ones (broadcast against m) with nominal controls and a world acceleration correction
        Δa (m, 3) (module docstring)."""
        heli = self.helicopter
        R = np.asarray(configurations, float)[:, :3, :3]
        m = len(R)
        omega = np.asarray(velocities, float)[:, :3]
        G_nom = np.broadcast_to(np.asarray(nominal_configurations, float), (m, 4, 4))
        R_nom = G_nom[:, :3, :3]
        omega_nom = np.broadcast_to(np.asarray(nominal_velocities, float)[..., :3], (m, 3))
        u_nom = np.broadcast_to(np.asarray(nominal_controls, float), (m, 4))
        f_nom = self.nominal_force(G_nom, u_nom)
        f = f_nom + np.asarray(correction, float)
        R_d = (
            _align(f_nom / np.linalg.norm(f_nom, axis=-1, keepdims=True), f / np.linalg.norm(f, axis=-1, keepdims=True))
            @ R_nom
        )
        thrust = heli.mass * np.sum(f * R[:, :, 2], -1)
        RdT_R = np.swapaxes(R_d, -1, -2) @ R
        e_R = unskew(RdT_R)  # vee of the skew part, ½ vee(R_dᵀR − RᵀR_d)
        e_omega = omega - np.einsum("mji,mj->mi", RdT_R, omega_nom)
        wn, zeta = self.attitude_frequency, self.attitude_damping
        _, M_nom = rotor_wrench(heli, u_nom)
        M = M_nom - (wn * wn * e_R + 2 * zeta * wn * e_omega) @ heli.rotational_inertia.T
        return rotor_controls(heli, thrust, M)
