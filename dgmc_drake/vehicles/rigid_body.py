"""A fully actuated rigid body on SO(3) (thesis Sec. 2.10.1): body torques about its principal axes.

Continuous model (2.3): 𝕀ω̇ = (𝕀ω) × ω + u, Ṙ = R ω̂, with u ∈ R³ the body torque.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import Ellipsoid
from pydrake.systems.scalar_conversion import TemplateSystem

from dgmc_drake.lie import SO3
from dgmc_drake.vehicles._lie_group_vehicle import SCALARS, LieGroupVehicle_, applied_force_terms

if TYPE_CHECKING:
    from typing import Any

    from numpy.typing import ArrayLike
    from pydrake.systems.framework import SystemScalarConverter


@TemplateSystem.define("RigidBody_", T_list=SCALARS)
def RigidBody_(T: type) -> type:
    class Impl(LieGroupVehicle_(T)):
        """Rigid body on SO(3) driven by body torques.

        Args:
            inertia: principal (or full) inertia 𝕀, symmetric positive definite, kg·m² (default diag(1, 2, 3),
                an asymmetric body as in Sec. 2.10.1).
            h: time step, s (default 0.01).
            map: "cay" or "exp".

        State: R (3×3, row-major, 9 entries) then the body angular velocity ω (3). Control: torque (3), N·m.
        """

        group = SO3
        control_names = ("torque_x", "torque_y", "torque_z")
        force_depends_on_configuration = False
        force_is_control = control_affine = True

        def _construct(
            self,
            inertia: ArrayLike = np.diag([1.0, 2.0, 3.0]),
            h: float = 0.01,
            map: str = "cay",
            converter: SystemScalarConverter | None = None,
        ) -> None:
            LieGroupVehicle_(T).__init__(self, inertia, h, map, "rigid_body", converter)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.integrator.inertia, other.h, other.map, converter=converter)

        def force_terms(
            self, g: ArrayLike, xi: ArrayLike, control: ArrayLike
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            """F = u, the body torque."""
            return applied_force_terms(g, xi, control, 3)

        def continuous_dynamics(self, g: ArrayLike, xi: ArrayLike, control: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
            """(ġ, ξ̇) of (2.3), for reference integrators."""
            I = self.integrator.inertia
            return g @ SO3.hat(xi), self.integrator.inertia_inv @ (np.cross(I @ xi, xi) + control)

        def parameters(self) -> dict[str, Any]:
            return {"inertia": self.integrator.inertia, "h": self.h, "map": self.map}

        def default_shape(self) -> Ellipsoid:
            # The uniform ellipsoid with these principal moments, I₁ ∝ b² + c², …: semi-axes ∝
            # √(I₂ + I₃ − I₁), …, scaled so the longest is 0.5 m and none thinner than 2 cm (the default
            # diag(1, 2, 3) is a lamina, I₃ = I₁ + I₂), drawn in the body axes.
            moments = np.diag(self.integrator.inertia)
            axes = np.sqrt(np.maximum(moments.sum() - 2 * moments, 0.0))
            return Ellipsoid(*np.maximum(0.5 * axes / axes.max(), 0.02))

    return Impl


RigidBody = RigidBody_[None]
