"""A Lie-group vehicle's continuous model (2.3) as a Drake continuous-time system, for Drake's own continuous-time
tools: `FiniteHorizonLinearQuadraticRegulator`, `Linearize`, a `Simulator` with an error-controlled integrator.

    plant = ContinuousVehicle(Helicopter())    # state (g entries, ξ), input "control", output "state"

Its state is the discrete vehicle's layout (the n×n entries of g row-major, then ξ), with ġ = g ξ̂ and
ξ̇ = 𝕀⁻¹(ad_ξᵀ 𝕀ξ + F(g, ξ, u)) from the vehicle's own `continuous_dynamics` (one force model for both). It
converts to AutoDiffXd (the vehicle's force terms take AutoDiffXd entries), so Drake linearises it itself:
about the raw 22-entry state of the helicopter, 10 of whose directions are off the group.
"""

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from dgmc_drake.vehicles import LieGroupVehicle


@TemplateSystem.define("ContinuousVehicle_", T_list=(float, AutoDiffXd))
def ContinuousVehicle_(T):
    class Impl(LeafSystem_[T]):
        """ContinuousVehicle(vehicle): the continuous model of a Lie-group ``vehicle`` (module docstring)."""

        def _construct(self, vehicle=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(vehicle, LieGroupVehicle):
                raise TypeError(f"ContinuousVehicle needs a Lie-group vehicle, got {type(vehicle).__name__}")
            self.vehicle = vehicle
            self.n, self.k = vehicle.group.n, vehicle.group.dim
            size = self.n * self.n + self.k
            self.DeclareContinuousState(size)
            self.DeclareVectorInputPort("control", len(vehicle.control_names))
            self.DeclareVectorOutputPort("state", size, self._output, prerequisites_of_calc={self.xc_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.vehicle, converter=converter)

        def _output(self, context, output):
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            u = self.get_input_port(0).Eval(context)
            n = self.n
            g_dot, xi_dot = self.vehicle.continuous_dynamics(x[: n * n].reshape(n, n), x[n * n :], u)
            derivatives.get_mutable_vector().SetFromVector(
                np.concatenate([np.asarray(g_dot).ravel(), np.asarray(xi_dot)])
            )

    return Impl


ContinuousVehicle = ContinuousVehicle_[None]
