"""The snakeboard on S¹ × S¹ × SE(2) (thesis Sec. 3.4.2), and its nonholonomic integrator.

Shape r = (ψ, φ): rotor angle and steering angle (both wheel pairs steer by ±φ). Mass m, half length l,
rotor inertia I, steering inertia J (each wheel pair). Lagrangian ½ q̇ᵀ𝕄q̇ in q = (ψ, φ, θ, x, y) with
𝕄 = [[I, 0, I, 0, 0], [0, 2J, 0, 0, 0], [I, 0, ml², 0, 0], [0, 0, 0, m, 0], [0, 0, 0, 0, m]], so the
reduced Lagrangian is ℓ = ½(I u_ψ² + 2I u_ψ ξ¹ + 2J u_φ² + ml²(ξ¹)² + m((ξ²)² + (ξ³)²)) with ξ = (ω, v_x, v_y).

The constraints (wheels roll along their heading) leave one symmetry direction,
e₁(r) = 2l cos²φ (tan φ/l, −1, 0) (3.42), and the body velocity is ξ = c·(tan φ/l, −1, 0) for a scalar c
(the board moves on a circle about its instantaneous rotation centre). The momentum along it is
μ₁ = ⟨∂ℓ/∂ξ, e₁(r)⟩ = I sin 2φ ψ̇ + 2ml c, with ∂ℓ/∂ξ = (Iψ̇ + ml²ξ¹, mξ², mξ³). (The thesis prints
(3.43) with μ₁ − sin 2φ ψ̇ and ∂ℓ/∂ξ with I u^φ: the rotor inertia I and u^ψ belong there, as this
derivation and the unreduced reference in the tests show.)

Discrete equations (3.40, τ = exp, as the thesis simplifies them: the bracket terms of dexp⁻¹ vanish to
first order because both velocities lie along e₁ and μ has no v⊥ component), with r_{k+α} the quadrature
point and ξ_k = c_k (tan φ_{k+α}/l, −1, 0):
    g_{k+1} = g_k exp(hξ_k),  r_{k+1} = r_k + h u_k,
    ⟨μ_k − μ_{k−1}, e₁(r_k)⟩ = 0                                    (momentum equation)
    ∂ℓ_{k+α}/∂u − ∂ℓ_{k−1+α}/∂u = h(α f_{k−1} + (1−α) f_k)          (shape equations)
with ∂ℓ/∂u = (I(u_ψ + ξ¹), 2J u_φ). Each step is explicit: u_φ first, then a 2×2 linear solve for
(u_ψ, c). Node velocities in the state are the continuous Legendre images of the node momenta
(μ₁ along e₁(r_k), and ∂ℓ/∂u), as for the first node. With the steering locked (φ constant) μ₁ is
conserved exactly, as it is in the continuous system (3.44).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import Box
from pydrake.systems.scalar_conversion import TemplateSystem

from dgmc_drake import checks
from dgmc_drake.lie import SE2
from dgmc_drake.mechanics import NonholonomicModel
from dgmc_drake.vehicles._lie_group_vehicle import SCALARS
from dgmc_drake.vehicles._nonholonomic_vehicle import NonholonomicVehicle_, advance_pose, scalar_math

if TYPE_CHECKING:
    from collections.abc import Sequence
    from typing import Any

    from numpy.typing import ArrayLike
    from pydrake.systems.framework import SystemScalarConverter

    from dgmc_drake.vehicles._nonholonomic_vehicle import Scalar


@TemplateSystem.define("Snakeboard_", T_list=SCALARS)
def Snakeboard_(T: type) -> type:
    class Impl(NonholonomicVehicle_(T)):
        """Snakeboard (Sec. 3.4.2).

        Args:
            mass: m, kg (default 1). half_length: l, m (default 0.5). rotor_inertia: I (default 0.1, must be
            below ml² for the rotor dynamics to be regular). steering_inertia: J (default 0.05) — the thesis
            gives no numbers. h: time step, s (default 0.05). alpha: quadrature point (default ½).

        State (16): g (3×3 row-major), ξ = (ω, v_x, v_y), r = (ψ, φ), u = (ψ̇, φ̇). The steering must stay
        away from ±π/2, where the constraints degenerate.
        Control: (f_ψ rotor torque, f_φ steering torque), N·m.
        Local coordinates (`retract`, `local`): δ = (δ_g, δ_c, δ_r, δ_u) ∈ R⁸, c the speed along the
        allowed direction, ξ = c (tan φ/l, −1, 0) (3.42).
        """

        control_names = ("rotor_torque", "steering_torque")
        shape_names = ("rotor_angle", "steering_angle")
        shape_velocity_names = ("rotor_rate", "steering_rate")
        free_velocity_names = ("speed",)

        def _construct(
            self,
            mass: float = 1.0,
            half_length: float = 0.5,
            rotor_inertia: float = 0.1,
            steering_inertia: float = 0.05,
            h: float = 0.05,
            alpha: float = 0.5,
            converter: SystemScalarConverter | None = None,
        ) -> None:
            self.mass = checks.positive(mass, "mass")
            self.half_length = checks.positive(half_length, "half_length")
            self.rotor_inertia = checks.positive(rotor_inertia, "rotor_inertia")
            self.steering_inertia = checks.positive(steering_inertia, "steering_inertia")
            if self.rotor_inertia >= self.mass * self.half_length**2:
                raise ValueError(
                    f"rotor_inertia must be below mass·half_length² = {self.mass * self.half_length**2:g}, "
                    f"got {self.rotor_inertia:g}"
                )
            NonholonomicVehicle_(T).__init__(self, h, alpha, "snakeboard", converter)

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                other.mass,
                other.half_length,
                other.rotor_inertia,
                other.steering_inertia,
                other.h,
                other.alpha,
                converter=converter,
            )

        # ------------------------------------------------------------------ model pieces
        def direction(self, steering: Scalar) -> np.ndarray:
            """(tan φ/l, −1, 0): the body velocity per unit c."""
            return np.array([np.tan(steering) / self.half_length, -1.0, 0.0])

        def symmetry_direction(self, steering: Scalar) -> np.ndarray:
            """e₁(r) = 2l cos²φ (tan φ/l, −1, 0) = (sin 2φ, −2l cos²φ, 0) (3.42)."""
            return np.array([np.sin(2 * steering), -2 * self.half_length * np.cos(steering) ** 2, 0.0])

        def group_momentum(self, rotor_rate: Scalar, c: Scalar, steering: Scalar) -> np.ndarray:
            """∂ℓ/∂ξ = (I u_ψ + ml²ξ¹, mξ², mξ³) at ξ = c (tan φ/l, −1, 0)."""
            m, l, I = self.mass, self.half_length, self.rotor_inertia
            return np.array([I * rotor_rate + m * l * c * np.tan(steering), -m * c, 0.0])

        def _solve(self, momentum, rotor_momentum, velocity_steering, projection_steering):
            """(u_ψ, c) with ⟨∂ℓ/∂ξ, e₁(φ_p)⟩ = momentum and I(u_ψ + c tan φ_v/l) = rotor_momentum, for the
            velocity along φ_v: a 2×2 linear system, solved by Cramer's rule."""
            m, l, I = self.mass, self.half_length, self.rotor_inertia
            trig = scalar_math(velocity_steering)
            t = trig.tan(velocity_steering)
            e0, e1 = trig.sin(2 * projection_steering), -2 * l * trig.cos(projection_steering) ** 2
            a11, a12, a21, a22 = I * e0, m * l * t * e0 - m * e1, I, I * t / l
            determinant = a11 * a22 - a12 * a21
            return (
                (momentum * a22 - a12 * rotor_momentum) / determinant,
                (a11 * rotor_momentum - a21 * momentum) / determinant,
            )

        def free_velocity(self, state: ArrayLike) -> np.ndarray:
            """(c,): the speed along the allowed direction, ξ = c (tan φ/l, −1, 0), so c = −v_x."""
            return -self.velocity(state)[1:2]

        def constrained_velocity(self, shape: ArrayLike, shape_velocity: ArrayLike, free: ArrayLike) -> np.ndarray:
            """ξ = c (tan φ/l, −1, 0) for the steering φ = r[1] and the free speed c = free[0] (3.42)."""
            phi, c = shape[1], free[0]
            return np.array([c * scalar_math(phi).tan(phi) / self.half_length, -c, 0.0 * c])

        def momentum(self, state: ArrayLike) -> Scalar:
            """μ₁ = ⟨∂ℓ/∂ξ, e₁(r)⟩ at the node of `state`."""
            state = self._state_argument(state)
            steering, c = self.shape(state)[1], -self.velocity(state)[1]
            rotor_rate = self.shape_velocity(state)[0]
            return self.group_momentum(rotor_rate, c, steering) @ self.symmetry_direction(steering)

        def initial_state(
            self,
            configuration: ArrayLike | None = None,
            shape: ArrayLike | None = None,
            shape_velocity: ArrayLike | None = None,
            momentum: float = 0.0,
        ) -> np.ndarray:
            """The state for pose g, shape (ψ, φ), shape velocity (ψ̇, φ̇) and momentum μ₁ (defaults 0)."""
            g = self._configuration_argument(configuration)
            r, u = self._pair(shape, "shape"), self._pair(shape_velocity, "shape_velocity")
            if abs(np.cos(r[1])) < 1e-6:
                raise ValueError(f"shape: the steering angle must stay away from ±π/2, got {r[1]!r}")
            return self._pack(g, self.speed(float(momentum), r[1], u[0]) * self.direction(r[1]), r, u)

        def speed(self, momentum: Scalar, steering: Scalar, rotor_rate: Scalar) -> Scalar:
            """c (ξ = c (tan φ/l, −1, 0)) from μ₁ = I sin 2φ ψ̇ + 2ml c."""
            return (momentum - self.rotor_inertia * scalar_math(steering).sin(2 * steering) * rotor_rate) / (
                2 * self.mass * self.half_length
            )

        def step(self, state: ArrayLike, control: ArrayLike | None = None) -> np.ndarray:
            """One step of the snakeboard integrator (module docstring)."""
            state = self._state_argument(state)
            f_psi, f_phi = self._control(control)
            g, r, u = (
                SE2.checked_element(self.configuration(state), "configuration"),
                self.shape(state),
                self.shape_velocity(state),
            )
            c_, s_, x, y, psi, phi, psi_dot, phi_dot, c = self.advance(
                (g[0, 0], g[1, 0], g[0, 2], g[1, 2], r[0], r[1], u[0], u[1], -self.velocity(state)[1]), (f_psi, f_phi)
            )
            g_next = np.array([[c_, -s_, x], [s_, c_, y], [0.0, 0.0, 1.0]])
            return self._next_state(
                self._pack(g_next, c * self.direction(phi), np.array([psi, phi]), np.array([psi_dot, phi_dot]))
            )

        def advance(
            self, reduced: Sequence[Scalar] | np.ndarray, control: Sequence[Scalar] | np.ndarray
        ) -> tuple[Scalar, ...]:
            """The step on scalars: ``reduced`` = (cos θ, sin θ, x, y, ψ, φ, ψ̇, φ̇, c), the pose, the shape and
            the node velocities at node k, to node k+1 under ``control`` = (f_ψ, f_φ), as a tuple. This is the
            integrator itself; `step` wraps it for state vectors."""
            cos_theta, sin_theta, x, y, psi, phi, psi_dot, phi_dot, c = reduced
            f_psi, f_phi = control
            h, a = self.h, self.alpha
            m, l, I, J = self.mass, self.half_length, self.rotor_inertia, self.steering_inertia
            trig = scalar_math(phi)
            # Momenta arriving at node k: μ₁ along e₁(φ_k) and the rotor momentum ∂ℓ/∂u_ψ.
            t = trig.tan(phi)
            momentum = (I * psi_dot + m * l * c * t) * trig.sin(2 * phi) + m * c * 2 * l * trig.cos(phi) ** 2
            rotor_momentum = I * (psi_dot + c * t / l)
            steering_rate = phi_dot + h * (1 - a) * f_phi / (2 * J)
            phi_next = phi + h * steering_rate
            phi_mid = phi + a * h * steering_rate
            rotor_rate, c = self._solve(momentum, rotor_momentum + h * (1 - a) * f_psi, phi_mid, phi)
            t_mid = trig.tan(phi_mid)
            # h ξ_k = h c (tan φ_{k+α}/l, −1, 0).
            cos_theta, sin_theta, x, y = advance_pose(
                cos_theta, sin_theta, x, y, h * c * t_mid / l, -h * c, scalar_math(c)
            )
            # Momenta arriving at node k+1, and the node velocities they mean there.
            momentum = (I * rotor_rate + m * l * c * t_mid) * trig.sin(2 * phi_next) + m * c * 2 * l * trig.cos(
                phi_next
            ) ** 2
            rotor_momentum = I * (rotor_rate + c * t_mid / l) + h * a * f_psi
            rotor_rate_next, c_next = self._solve(momentum, rotor_momentum, phi_next, phi_next)
            return (
                cos_theta,
                sin_theta,
                x,
                y,
                psi + h * rotor_rate,
                phi_next,
                rotor_rate_next,
                steering_rate + h * a * f_phi / (2 * J),
                c_next,
            )

        def reduced_dynamics(
            self, y: Sequence[Scalar] | np.ndarray, control: Sequence[Scalar] | np.ndarray
        ) -> tuple[Scalar, ...]:
            """ẏ (a tuple) for y = (x, y, θ, ψ, φ, μ₁, ψ̇, φ̇) from the thesis' reduced equations (3.43)–(3.46):

                (ẋ, ẏ, θ̇) = (R(θ) (v_x, 0), ω) with (v_x, ω) = c (−1, tan φ/l), c = (μ₁ − I sin 2φ ψ̇)/(2ml),
                μ̇₁ = 2I cos²φ ψ̇ φ̇ − μ₁ tan φ φ̇,
                (1 − (I/ml²) sin²φ) ψ̈ = (I/2ml²) sin 2φ ψ̇ φ̇ − (1/2ml²) φ̇ μ₁ + f_ψ/I,
                φ̈ = f_φ/(2J).

            ((3.43) is printed without I and (3.45) with p for μ₁; the tests check this form against the
            unreduced Lagrange–d'Alembert equations of the constrained Lagrangian.)
            """
            _, _, theta, _, phi, mu, psi_dot, phi_dot = y
            f_psi, f_phi = control
            m, l, I, J = self.mass, self.half_length, self.rotor_inertia, self.steering_inertia
            trig = scalar_math(phi)
            sin2, tan = trig.sin(2 * phi), trig.tan(phi)
            c = (mu - I * sin2 * psi_dot) / (2 * m * l)
            mu_dot = 2 * I * trig.cos(phi) ** 2 * psi_dot * phi_dot - mu * tan * phi_dot
            psi_ddot = ((I / (2 * m * l**2)) * sin2 * psi_dot * phi_dot - phi_dot * mu / (2 * m * l**2) + f_psi / I) / (
                1 - I / (m * l**2) * trig.sin(phi) ** 2
            )
            return (
                -c * trig.cos(theta),
                -c * trig.sin(theta),
                c * tan / l,
                psi_dot,
                phi_dot,
                mu_dot,
                psi_ddot,
                f_phi / (2 * J),
            )

        def model(self) -> NonholonomicModel:
            """The snakeboard as a `NonholonomicModel` (z = (u_ψ, u_φ, ξ), 𝕄 as above, 𝔰 = span e₁(r),
            𝒜(r) = [[(I/ml²) sin²φ, 0], [−(I/2ml) sin 2φ, 0], [0, 0]]), for the generic integrator."""
            return _SnakeboardModel(self)

        def parameters(self) -> dict[str, Any]:
            return {
                "mass": self.mass,
                "half_length": self.half_length,
                "rotor_inertia": self.rotor_inertia,
                "steering_inertia": self.steering_inertia,
                "h": self.h,
                "alpha": self.alpha,
            }

        def default_shape(self) -> Box:
            return Box(2 * self.half_length, 0.3 * self.half_length, 0.05)

    return Impl


Snakeboard = Snakeboard_[None]


class _SnakeboardModel(NonholonomicModel):
    group = SE2
    shape_dim = 2
    symmetry_dim = 1
    kinematic = ()

    def __init__(self, board):
        self.board = board
        m, l, I, J = board.mass, board.half_length, board.rotor_inertia, board.steering_inertia
        self._M = np.array(
            [[I, 0, I, 0, 0], [0, 2 * J, 0, 0, 0], [I, 0, m * l**2, 0, 0], [0, 0, 0, m, 0], [0, 0, 0, 0, m]]
        )

    def mass_matrix(self, r):
        return self._M

    def connection(self, r):
        m, l, I = self.board.mass, self.board.half_length, self.board.rotor_inertia
        phi = r[1]
        zero = 0.0 * phi
        return np.array(
            [[I / (m * l**2) * np.sin(phi) ** 2, zero], [-I / (2 * m * l) * np.sin(2 * phi), zero], [zero, zero]]
        )

    def symmetry_basis(self, r):
        phi, l = r[1], self.board.half_length
        return np.array([[np.sin(2 * phi)], [-2 * l * np.cos(phi) ** 2], [0.0 * phi]])
