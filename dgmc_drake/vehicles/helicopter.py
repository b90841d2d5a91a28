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

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import Box
from pydrake.systems.scalar_conversion import TemplateSystem

from dgmc_drake import checks
from dgmc_drake.lie import SE3
from dgmc_drake.lie.so3 import skew
from dgmc_drake.vehicles._lie_group_vehicle import SCALARS, LieGroupVehicle_, force_arrays

if TYPE_CHECKING:
    from typing import Any

    from numpy.typing import ArrayLike
    from pydrake.systems.framework import SystemScalarConverter

    from dgmc_drake.mechanics.lie_group import ForceModel

GRAVITY = 9.81

CONTROL_BOUNDS = (np.array([0.0, -5.0, -0.5, -0.5]), np.array([25.0, 5.0, 0.5, 0.5]))
for _bound in CONTROL_BOUNDS:
    _bound.setflags(write=False)  # shared by the planning model and the programs
"""(lower, upper) of (collective N, yaw N·m, blade pitch rad, blade roll rad): the flights' control box."""


@TemplateSystem.define("Helicopter_", T_list=SCALARS)
def Helicopter_(T: type) -> type:
    class Impl(LieGroupVehicle_(T)):
        """Helicopter on SE(3) with control parameters (blade angles).

        Args:
            mass: m, kg (default 1; the thesis gives no numbers).
            inertia: J, principal rotational inertia (default diag(0.1, 0.15, 0.08) kg·m²).
            rotor_height: d_t, m (default 0.2). tail_arm: d_r, m (default 0.6).
            gravity: g, m/s² (default 9.81).
            wind: a constant world-frame force per unit mass w, m/s² (default none): f_g(R) becomes
                (0, Rᵀ m((0, 0, −g) + w)); `set_wind`.
            h: time step, s (default 0.02). map: "cay" or "exp".

        State: g (4×4 row-major, 16 entries) then ξ = (ω, v) (6). Control: (u_c, u_ψ, φ_p, φ_r):
        collective and yaw per unit mass (m/s²), blade pitch and roll (rad).
        """

        group = SE3
        control_names = ("collective", "yaw", "blade_pitch", "blade_roll")
        control_parameter_names = ("blade_pitch", "blade_roll")
        control_affine = True

        def _construct(
            self,
            mass: float = 1.0,
            inertia: ArrayLike = np.diag([0.1, 0.15, 0.08]),
            rotor_height: float = 0.2,
            tail_arm: float = 0.6,
            gravity: float = GRAVITY,
            h: float = 0.02,
            map: str = "cay",
            wind: ArrayLike = (0.0, 0.0, 0.0),
            converter: SystemScalarConverter | None = None,
        ) -> None:
            self.mass = checks.positive(mass, "mass")
            self.rotational_inertia = checks.inertia(inertia, 3, "inertia")
            self.rotor_height = checks.positive(rotor_height, "rotor_height")
            self.tail_arm = checks.positive(tail_arm, "tail_arm")
            self.gravity = checks.positive(gravity, "gravity")
            self.set_wind(wind)
            full = np.zeros((6, 6))
            full[:3, :3] = self.rotational_inertia
            full[3:, 3:] = self.mass * np.eye(3)
            LieGroupVehicle_(T).__init__(self, full, h, map, "helicopter", converter)

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                other.mass,
                other.rotational_inertia,
                other.rotor_height,
                other.tail_arm,
                other.gravity,
                other.h,
                other.map,
                other.wind,
                converter=converter,
            )

        def control_covectors(self, blade_pitch: ArrayLike, blade_roll: ArrayLike) -> np.ndarray:
            """(f¹(φ), f²) as the columns of a (..., 6, 2) matrix (leading axes: those of the blade angles)."""
            sp, cp, sr, cr = np.sin(blade_pitch), np.cos(blade_pitch), np.sin(blade_roll), np.cos(blade_roll)
            d_t, d_r = self.rotor_height, self.tail_arm
            zero, one = 0.0 * sp, 0.0 * sp + 1.0
            main = np.stack([d_t * sr, d_t * sp * cr, zero, sp * cr, -sr, cp * cr], -1)
            tail = np.stack([zero, zero, d_r * one, zero, -one, zero], -1)
            return self.mass * np.stack([main, tail], -1)

        def control_covector_derivatives(self, blade_pitch: ArrayLike, blade_roll: ArrayLike) -> np.ndarray:
            """∂f^i/∂φ_j as a (..., 6, 2, 2) array [entry, covector i, parameter j] (the tail rotor's is zero)."""
            sp, cp, sr, cr = np.sin(blade_pitch), np.cos(blade_pitch), np.sin(blade_roll), np.cos(blade_roll)
            d_t = self.rotor_height
            zero = 0.0 * sp
            d_pitch = np.stack([zero, d_t * cp * cr, zero, cp * cr, zero, -sp * cr], -1)
            d_roll = np.stack([d_t * cr, -d_t * sp * sr, zero, -sp * sr, -cr, -cp * sr], -1)
            main = np.stack([d_pitch, d_roll], -1)  # (..., 6, 2): ∂f¹/∂φ_j
            return self.mass * np.stack([main, np.zeros_like(main)], -2)

        def force_terms(
            self, g: ArrayLike, xi: ArrayLike, control: ArrayLike
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            """F = u_c f¹(φ) + u_ψ f² + (0, Rᵀ m((0, 0, −g) + w)): the rotors, gravity and the wind w."""
            batch, dtype, dF_dg, dF_dxi, dF_dc = force_arrays(g, xi, control, 6, 4, 4)
            g, control = np.asarray(g), np.asarray(control)
            u, phi = control[..., :2], control[..., 2:]
            B = self.control_covectors(phi[..., 0], phi[..., 1])
            D = self.control_covector_derivatives(phi[..., 0], phi[..., 1])
            weight = self.mass * (np.array([0.0, 0.0, -self.gravity]) + self.wind)
            F = np.zeros(batch + (6,), dtype)
            F[...] = np.einsum("...ij,...j->...i", B, u)
            F[..., 3:] += np.einsum(
                "...ai,a->...i", g[..., :3, :3], weight
            )  # (Rᵀa)_i = Σ_a R_ai a_a, a = m((0, 0, −g) + w)
            for i in range(3):
                dF_dg[..., 3 + i, :3, i] = weight
            dF_dc[..., :2] = B
            dF_dc[..., 2:] = np.einsum("...icj,...c->...ij", D, u)
            return F, dF_dg, dF_dxi, dF_dc

        disturbance_size = 3
        """The ``disturbance`` input: a world-frame force per unit mass (m/s², e.g. a gust), `world_force_model`."""

        def world_force_model(self, world_force: ArrayLike) -> ForceModel:
            """The force model ``(g, xi) -> (F, dF/dδ, dF/dξ)`` of a constant world-frame force per unit mass
            ``world_force`` (m/s², a 3-vector, e.g. wind, or one per state of a batch), for `step`'s
            ``external``: F = (0, Rᵀ m w) at the segment midpoint, like gravity."""
            w = self.mass * np.asarray(world_force, dtype=float)

            def force(g, xi):
                body = np.einsum("...ai,...a->...i", g[..., :3, :3], w)
                F = np.concatenate([np.zeros_like(body), body], -1)
                d_force_d_g = np.zeros(body.shape[:-1] + (6, 6), dtype=body.dtype)
                d_force_d_g[..., 3:, :3] = skew(body)
                return F, d_force_d_g, np.zeros(body.shape[:-1] + (6, 6))

            return force

        def step_batch(
            self,
            configurations: ArrayLike,
            velocities: ArrayLike,
            controls: ArrayLike,
            world_force: ArrayLike | None = None,
        ) -> tuple[np.ndarray, np.ndarray]:
            """`step` for m states at once, vectorised (floats): configurations (m, 4, 4), node velocities
            (m, 6), controls (m, 4) and optional world forces per unit mass (m, 3) held over the step (as
            `world_force_model`). Returns the next (configurations, velocities)."""
            from dgmc_drake.mechanics.lie_group import step_batch

            controls = checks.vector(controls, "controls", len(self.control_names))
            wind = None if world_force is None else self.world_force_model(checks.vector(world_force, "world_force", 3))
            force = self.force_model(controls, wind)
            g_next, nu_next, _ = step_batch(self.integrator, configurations, velocities, force)
            return g_next, nu_next

        wind_description = "a world-frame force per unit mass (w_x, w_y, w_z), m/s²"

        def parameters(self) -> dict[str, Any]:
            return {
                "mass": self.mass,
                "inertia": self.rotational_inertia,
                "rotor_height": self.rotor_height,
                "tail_arm": self.tail_arm,
                "gravity": self.gravity,
                "h": self.h,
                "map": self.map,
                "wind": self.wind,
            }

        def default_shape(self) -> Box:
            return Box(0.8, 0.25, 0.3)

        def trim(self, v: ArrayLike, omega_z: float, model: str = "thesis") -> HelicopterTrim:
            """The trim (steady motion) with body linear velocity ``v`` (m/s, a 3-vector) turning at ``omega_z``
            (rad/s), as a `HelicopterTrim`.

            ``model`` picks the invariance conditions (the exact ones with the vehicle's force model, its
            ``wind`` included; the thesis' closed form without it):

            - ``"thesis"``: the closed form of Sec. 4.4.3, ξ = (0, 0, ω_z, v): pitch θ = −asin(v_y ω_z / g),
              roll φ = −asin(v_x ω_z / (g cos θ)), collective u_c = g cos θ cos φ, yaw input and blade
              angles 0. Requests with |v_y ω_z| ≥ g or |v_x ω_z| ≥ g cos θ are refused. It balances the
              forces at the initial attitude only: turning about the tilted body z-axis rotates gravity in
              the body frame, so unless ω_z = 0 (or the attitude is level) the body velocity drifts.
            - ``"continuous"``: the exact relative equilibrium of the continuous model (2.3) under the
              symmetry G' = SO(2) × R³ (yaw about the world vertical, translations): ω_z is the yaw rate
              about the world z-axis, so the body angular velocity is ω_z Rᵀe_z, and the six conditions
              ad_ξᵀ𝕀ξ + F(R, u) = 0 are solved for pitch, roll, collective, yaw input and blade angles.
            - ``"discrete"``: the same for this vehicle's integrator (map τ, step h): constant segment
              velocity ξ and controls with equal leaving and arriving momenta at every node,
              (dτ⁻¹_{hξ} − dτ⁻¹_{−hξ})ᵀ𝕀ξ = h F. Stepping the vehicle from `HelicopterTrim.state` with
              `HelicopterTrim.controls` keeps the node velocity constant to round-off: the trims a
              planner can concatenate exactly.
            """
            return helicopter_trim(self, v, omega_z, model)

    return Impl


Helicopter = Helicopter_[None]


TRIM_MODELS = ("thesis", "continuous", "discrete")


@dataclass(frozen=True)
class HelicopterTrim:
    """A helicopter trim (`Helicopter.trim`): attitude, constant controls and body velocity.

    Attributes:
        v, omega_z, model: the request.
        pitch, roll: θ, φ (rad) of the attitude R = R_z(ψ) R_y(θ) R_x(φ) (any heading ψ).
        collective, yaw_input: u_c, u_ψ per unit mass (m/s²). blade_pitch, blade_roll: φ_p, φ_r (rad).
        xi: the constant body velocity (ω, v): the segment velocity of the discrete trim.
        node_velocity: the vehicle state's velocity ν at every node (= xi except for ``"discrete"``).
    """

    v: np.ndarray
    omega_z: float
    model: str
    pitch: float
    roll: float
    collective: float
    yaw_input: float
    blade_pitch: float
    blade_roll: float
    xi: np.ndarray
    node_velocity: np.ndarray

    @property
    def controls(self) -> np.ndarray:
        """The control vector (u_c, u_ψ, φ_p, φ_r), held constant along the trim."""
        return np.array([self.collective, self.yaw_input, self.blade_pitch, self.blade_roll])

    def rotation(self, heading: float = 0.0) -> np.ndarray:
        """R_z(heading) R_y(pitch) R_x(roll)."""
        return _rz(heading) @ _ry(self.pitch) @ _rx(self.roll)

    def configuration(self, heading: float = 0.0, position: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
        """The 4×4 configuration of the trim's attitude at a heading (rad) and position (m)."""
        g = np.eye(4)
        g[:3, :3], g[:3, 3] = self.rotation(heading), np.asarray(position, float)
        return g

    def state(self, heading: float = 0.0, position: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
        """The vehicle state vector (g, ν) at the trim."""
        return np.concatenate([self.configuration(heading, position).ravel(), self.node_velocity])


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def helicopter_trim(helicopter: Helicopter, v: ArrayLike, omega_z: float, model: str = "thesis") -> HelicopterTrim:
    """`Helicopter.trim` (see there)."""
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"v must be a finite 3-vector (m/s), got {np.asarray(v).tolist()!r}")
    omega_z = checks.finite(omega_z, "omega_z (rad/s)")
    if model not in TRIM_MODELS:
        raise ValueError(f"model must be one of {TRIM_MODELS}, got {model!r}")
    g = helicopter.gravity
    if model == "thesis":
        if abs(v[1] * omega_z) >= g:
            raise ValueError(
                f"infeasible trim: |v_y omega_z| = {abs(v[1] * omega_z):.6g} >= g = {g} "
                f"(v={v.tolist()}, omega_z={omega_z})"
            )
        pitch = -np.arcsin(v[1] * omega_z / g)
        if abs(v[0] * omega_z) >= g * np.cos(pitch):
            raise ValueError(
                f"infeasible trim: |v_x omega_z| = {abs(v[0] * omega_z):.6g} >= g cos(pitch) = "
                f"{g * np.cos(pitch):.6g} (v={v.tolist()}, omega_z={omega_z})"
            )
        roll = -np.arcsin(v[0] * omega_z / (g * np.cos(pitch)))
        xi = np.array([0.0, 0.0, omega_z, *v])
        return HelicopterTrim(
            v,
            omega_z,
            model,
            float(pitch),
            float(roll),
            float(g * np.cos(pitch) * np.cos(roll)),
            0.0,
            0.0,
            0.0,
            xi,
            xi.copy(),
        )
    return _exact_trim(helicopter, v, omega_z, model)


def _exact_trim(helicopter, v, omega_z, model):
    from scipy.optimize import fsolve

    group, I, h = helicopter.group, helicopter.integrator.inertia, helicopter.h
    tau = helicopter.integrator.tau

    def velocity(pitch, roll):
        up = (_ry(pitch) @ _rx(roll)).T @ np.array([0.0, 0.0, 1.0])  # the world vertical in the body frame
        return np.concatenate([omega_z * up, v])

    def configuration(pitch, roll):
        return _trim_configuration(pitch, roll)

    def residual(x):
        pitch, roll, u_c, u_psi, b_p, b_r = x
        xi = velocity(pitch, roll)
        g0 = configuration(pitch, roll)
        if model == "continuous":
            force = helicopter.body_force(g0, xi, (u_c, u_psi, b_p, b_r))[0]
            return group.ad(xi).T @ (I @ xi) + force
        force = helicopter.body_force(g0 @ tau(h / 2 * xi), xi, (u_c, u_psi, b_p, b_r))[0]
        return (tau.d_inv(h * xi) - tau.d_inv(-h * xi)).T @ (I @ xi) - h * force

    g = helicopter.gravity
    lateral = omega_z * v[0]
    guess = np.array([0.0, -np.arctan2(lateral, g), np.hypot(g, lateral), 0.0, 0.0, 0.0])
    scale = helicopter.mass * max(g, np.abs(v).max() * max(abs(omega_z), 1e-3))
    x, info, flag, message = fsolve(residual, guess, xtol=1e-14, full_output=True)
    error = np.abs(residual(x)).max()
    if flag != 1 and error > 1e-10 * scale or error > 1e-8 * scale or abs(x[4]) >= np.pi / 2 or abs(x[5]) >= np.pi / 2:
        raise ValueError(
            f"no {model} trim for v={v.tolist()}, omega_z={omega_z}: the invariance conditions have no "
            f"solution near the coordinated turn (residual {error:.3g}; {message.strip()})"
        )
    pitch, roll = (float(np.arctan2(np.sin(a), np.cos(a))) for a in x[:2])
    xi = velocity(pitch, roll)
    controls = x[2:]
    if model == "continuous":
        node = xi.copy()
    else:
        g0 = configuration(pitch, roll)
        force = helicopter.body_force(g0 @ tau(h / 2 * xi), xi, controls)[0]
        node = np.linalg.solve(I, tau.d_inv(h * xi).T @ (I @ xi) - h / 2 * force)
    return HelicopterTrim(
        v,
        omega_z,
        model,
        pitch,
        roll,
        float(controls[0]),
        float(controls[1]),
        float(controls[2]),
        float(controls[3]),
        xi,
        node,
    )


def _trim_configuration(pitch, roll):
    g = np.eye(4)
    g[:3, :3] = _ry(pitch) @ _rx(roll)
    return g
