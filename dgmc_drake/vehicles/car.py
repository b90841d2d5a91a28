"""A car with simple dynamics on S¹ × S¹ × SE(2) (thesis Sec. 3.4.1), and its explicit integrator.

Shape r = (ψ, σ): the rear-wheel rolling angle and σ = tan(steering angle). Mass m, rear-wheel inertia
I, rotational inertia K, wheel radius ρ, axle distance l; steering inertia negligible, so the steering
rate u^σ is a kinematic control and the wheel torque f^ψ the dynamic one. The constraints (no side
slip, rolling, steering) make the body velocity ξ = −𝒜(r)u = ((ρ/l)σψ̇, ρψ̇, 0), (3.41).

Continuous equations (Sec. 3.4.1):
    ẋ = ρ cos θ ψ̇,  ẏ = ρ sin θ ψ̇,  θ̇ = (ρ/l) σ ψ̇,  σ̇ = u^σ,
    (I + mρ² + Kρ²σ²/l²) ψ̈ = −(Kρ²/l²) σ ψ̇ σ̇ + f^ψ.

Discrete equations (3.39 with τ = exp, in the form the thesis derives): with σ_{k+α} = (1−α)σ_k + ασ_{k+1},
    g_{k+1} = g_k exp(h ξ_k),  ξ_k = ((ρ/l)σ_{k+α}u_k, ρu_k, 0),  r_{k+1} = r_k + h u_k,
    (I + ρ²m)(u_k − u_{k−1}) + (ρ²K/l²) σ_k (σ_{k+α}u_k − σ_{k−1+α}u_{k−1}) = h(α f_{k−1} + (1−α) f_k),
which is explicit in u_k = u^ψ_k. Written as momentum matching at node k, the left side's u_k terms are
the momentum leaving node k and the u_{k−1} terms the momentum arriving; the node velocity ψ̇_k in the
state is the continuous Legendre image of that node momentum, P_k = (I + mρ² + Kρ²σ_k²/l²) ψ̇_k, exactly
as the boundary conditions (2.11) treat the first node. The constraints hold exactly along every
segment (each is an exponential arc with no side velocity).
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


@TemplateSystem.define("Car_", T_list=SCALARS)
def Car_(T: type) -> type:
    class Impl(NonholonomicVehicle_(T)):
        """Car with simple dynamics (Sec. 3.4.1).

        Args:
            mass: m, kg (default 1). wheel_inertia: I (default 0.05). rotational_inertia: K (default 0.3).
            wheel_radius: ρ, m (default 0.1). axle_distance: l, m (default 0.5) — the thesis gives no numbers.
            h: time step, s (default 0.05). alpha: quadrature point α ∈ [0, 1] (default ½, second order).

        State (16): g (3×3 row-major), ξ = (ω, v, v⊥), r = (ψ, σ), u = (ψ̇, σ̇).
        Control: (f^ψ rear-wheel torque N·m, u^σ rate of σ = tan(steering) in 1/s).
        Local coordinates (`retract`, `local`): δ = (δ_g, δ_r, δ_u) ∈ R⁷; ξ follows from (r, u) by (3.41).
        """

        control_names = ("wheel_torque", "steering_rate")
        shape_names = ("wheel_angle", "steering")
        shape_velocity_names = ("wheel_rate", "steering_rate")

        def _construct(
            self,
            mass: float = 1.0,
            wheel_inertia: float = 0.05,
            rotational_inertia: float = 0.3,
            wheel_radius: float = 0.1,
            axle_distance: float = 0.5,
            h: float = 0.05,
            alpha: float = 0.5,
            converter: SystemScalarConverter | None = None,
        ) -> None:
            self.mass = checks.positive(mass, "mass")
            self.wheel_inertia = checks.positive(wheel_inertia, "wheel_inertia")
            self.rotational_inertia = checks.positive(rotational_inertia, "rotational_inertia")
            self.wheel_radius = checks.positive(wheel_radius, "wheel_radius")
            self.axle_distance = checks.positive(axle_distance, "axle_distance")
            rho, l = self.wheel_radius, self.axle_distance
            self._base = self.wheel_inertia + rho**2 * self.mass
            self._coupling = rho**2 * self.rotational_inertia / l**2
            NonholonomicVehicle_(T).__init__(self, h, alpha, "car", converter)
            h, a = self.h, self.alpha
            self._constants = (h, a, h * rho, h * rho / l, h * (1 - a), h * a, self._base, self._coupling)
            self._rhs_constants = (rho, rho / l, self._base, self._coupling)

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                other.mass,
                other.wheel_inertia,
                other.rotational_inertia,
                other.wheel_radius,
                other.axle_distance,
                other.h,
                other.alpha,
                converter=converter,
            )

        def body_velocity(self, shape: ArrayLike, shape_velocity: ArrayLike) -> np.ndarray:
            """ξ = −𝒜(r)u = ((ρ/l)σψ̇, ρψ̇, 0) (3.41)."""
            rho, l = self.wheel_radius, self.axle_distance
            return np.array([rho / l * shape[1] * shape_velocity[0], rho * shape_velocity[0], 0.0])

        def constrained_velocity(self, shape: ArrayLike, shape_velocity: ArrayLike, free: ArrayLike) -> np.ndarray:
            """ξ = −𝒜(r)u (3.41): the car's constraints leave no velocity free."""
            return self.body_velocity(shape, shape_velocity)

        def initial_state(
            self,
            configuration: ArrayLike | None = None,
            shape: ArrayLike | None = None,
            shape_velocity: ArrayLike | None = None,
        ) -> np.ndarray:
            """The state for pose g (default identity), shape (ψ, σ) and shape velocity (ψ̇, σ̇) (default 0)."""
            g = self._configuration_argument(configuration)
            r, u = self._pair(shape, "shape"), self._pair(shape_velocity, "shape_velocity")
            return self._pack(g, self.body_velocity(r, u), r, u)

        def step(self, state: ArrayLike, control: ArrayLike | None = None) -> np.ndarray:
            """One explicit step of the car integrator (module docstring)."""
            state = self._state_argument(state)
            torque, steering_rate = self._control(control)
            g, r, u = (
                SE2.checked_element(self.configuration(state), "configuration"),
                self.shape(state),
                self.shape_velocity(state),
            )
            c, s, x, y, psi, sigma, psi_dot = self.advance(
                (g[0, 0], g[1, 0], g[0, 2], g[1, 2], r[0], r[1], u[0]), (torque, steering_rate)
            )
            g_next = np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])
            r_next, u_next = np.array([psi, sigma]), np.array([psi_dot, steering_rate])
            return self._next_state(self._pack(g_next, self.body_velocity(r_next, u_next), r_next, u_next))

        def advance(
            self, reduced: Sequence[Scalar] | np.ndarray, control: Sequence[Scalar] | np.ndarray
        ) -> tuple[Scalar, ...]:
            """The step on scalars (3.39): ``reduced`` = (cos θ, sin θ, x, y, ψ, σ, ψ̇) at node k to node k+1
            under ``control`` = (f^ψ, u^σ), as a tuple. This is the integrator itself; `step` wraps it for
            state vectors."""
            c, s, x, y, psi, sigma, psi_dot = reduced
            torque, steering_rate = control
            h, a, h_rho, h_rho_l, h_leave, h_arrive, base, coupling = self._constants
            sigma_next = sigma + h * steering_rate
            sigma_mid = sigma + a * h * steering_rate
            wheel_rate = ((base + coupling * sigma * sigma) * psi_dot + h_leave * torque) / (
                base + coupling * sigma * sigma_mid
            )
            c, s, x, y = advance_pose(
                c, s, x, y, h_rho_l * sigma_mid * wheel_rate, h_rho * wheel_rate, scalar_math(wheel_rate)
            )
            momentum = (base + coupling * sigma_next * sigma_mid) * wheel_rate + h_arrive * torque
            return c, s, x, y, psi + h * wheel_rate, sigma_next, momentum / (base + coupling * sigma_next * sigma_next)

        def reduced_dynamics(
            self, y: Sequence[Scalar] | np.ndarray, control: Sequence[Scalar] | np.ndarray
        ) -> tuple[Scalar, ...]:
            """ẏ for y = (θ, x, y, ψ, σ, ψ̇) under control (f^ψ, u^σ): the continuous equations above (a tuple)."""
            theta, _, _, _, sigma, psi_dot = y
            torque, steering_rate = control
            rho, rho_l, base, coupling = self._rhs_constants
            psi_ddot = (torque - coupling * sigma * psi_dot * steering_rate) / (base + coupling * sigma * sigma)
            v, trig = rho * psi_dot, scalar_math(theta)
            return (rho_l * sigma * psi_dot, v * trig.cos(theta), v * trig.sin(theta), psi_dot, steering_rate, psi_ddot)

        def model(self) -> NonholonomicModel:
            """The car as a `NonholonomicModel` (z = (u_ψ, u_σ, ξ), 𝕄 = diag(I, 0, K, m, m), σ kinematic), for
            the generic integrator of `dgmc_drake.mechanics` (3.36)/(3.40)."""
            return _CarModel(self)

        def parameters(self) -> dict[str, Any]:
            return {
                "mass": self.mass,
                "wheel_inertia": self.wheel_inertia,
                "rotational_inertia": self.rotational_inertia,
                "wheel_radius": self.wheel_radius,
                "axle_distance": self.axle_distance,
                "h": self.h,
                "alpha": self.alpha,
            }

        def default_shape(self) -> Box:
            return Box(self.axle_distance * 1.4, self.axle_distance * 0.6, 0.15)

    return Impl


Car = Car_[None]


class _CarModel(NonholonomicModel):
    group = SE2
    shape_dim = 2
    symmetry_dim = 0
    kinematic = (1,)

    def __init__(self, car):
        self.car = car

    def mass_matrix(self, r):
        car = self.car
        return np.diag([car.wheel_inertia, 0.0, car.rotational_inertia, car.mass, car.mass])

    def connection(self, r):
        rho, l = self.car.wheel_radius, self.car.axle_distance
        return np.array([[-rho / l * r[1], 0.0], [-rho, 0.0], [0.0, 0.0]], dtype=np.asarray(r).dtype)

    def symmetry_basis(self, r):
        return np.zeros((3, 0))
