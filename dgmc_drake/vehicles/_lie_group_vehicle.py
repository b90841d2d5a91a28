"""The vehicles on a Lie group: their discrete update is `LieGroupIntegrator` (Sec. 2.3, 2.7).

A vehicle subclass supplies its group, inertia, control names and one method, ``force_terms(g, xi,
control)``: the body force F ∈ 𝔤* with its derivatives, batched. The integrator, the state layout and
the Drake system come from here and `VehicleSystem`, so the LeafSystem, DMOC constraints and planners
all use that one force model.
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

from dgmc_drake.mechanics import LieGroupIntegrator
from dgmc_drake.vehicles._vehicle_system import VehicleSystem_, _entries

if TYPE_CHECKING:
    from numpy.typing import ArrayLike
    from pydrake.systems.framework import SystemScalarConverter

    from dgmc_drake.mechanics.lie_group import ForceModel

SCALARS = (float, AutoDiffXd)
"""Scalar types of the Lie-group vehicles: the Newton solve is numeric (no symbolic), and AutoDiffXd
derivatives come from the implicit function theorem (`LieGroupIntegrator.step`)."""


@cache
def LieGroupVehicle_(T: type) -> type:
    """The Lie-group vehicle base class for the scalar type T (float or AutoDiffXd)."""

    class LieGroupVehicle(VehicleSystem_(T)):
        """A vehicle on a Lie group G whose discrete update is `LieGroupIntegrator.step`.

        Discrete state: the configuration g (n×n) flattened row-major, followed by the body velocity ν (k)
        at the current node — the velocity whose momentum 𝕀ν the discrete Euler–Poincaré equations carry
        from node to node. Ports: see `VehicleSystem`.

        Local coordinates δ = (δ_g, δ_ν) ∈ R^{2k} (`retract`, `local`): the configuration moves by
        g·τ(δ_g) with the vehicle's own map τ (``map``; the integrator's g_{k+1} = g_k τ(hξ_k), (2.7)), the
        velocity by ν + δ_ν. `step` refuses a configuration off the group by more than
        `lie.MEMBERSHIP_TOLERANCE` = 1e-6 (e.g. max |RᵀR − I|), so perturb states with `retract`.
        """

        disturbance_size = 0
        """Length of the optional ``disturbance`` input port: a world-frame force held over each step
        (`world_force_model`); 0: the vehicle has none."""

        def __init__(
            self, inertia: ArrayLike, h: float, map: str, name: str, converter: SystemScalarConverter | None = None
        ) -> None:
            self.integrator = LieGroupIntegrator(self.group, inertia, h, map)
            self.map = map
            VehicleSystem_(T).__init__(self, h, name, converter)
            if self.disturbance_size:
                self.DeclareVectorInputPort("disturbance", self.disturbance_size)

        wind_description = None
        """What the constant ``wind`` is (subclasses with one: a world-frame force of ``disturbance_size``)."""

        def set_wind(self, wind: ArrayLike) -> None:
            """Changes the constant world-frame wind (``wind_description``): for this system and for every program
            built on it, which read the force model at each evaluation (e.g. `DmocMpc`'s disturbance estimate)."""
            if self.wind_description is None:
                raise NotImplementedError(f"{self.get_name()} has no wind")
            try:
                value = np.asarray(wind, dtype=float)
            except (TypeError, ValueError):
                value = None
            if value is None or value.shape != (self.disturbance_size,) or not np.all(np.isfinite(value)):
                raise ValueError(f"wind must be a finite {self.wind_description}, got {wind!r}")
            self.wind = value

        def world_force_model(self, world_force: ArrayLike) -> ForceModel:
            """The force model ``(g, xi) -> (F, dF/dδ, dF/dξ)`` of a world-frame force held over a step, for
            `step`'s ``external`` (subclasses with a ``disturbance`` port)."""
            raise NotImplementedError(f"{self.get_name()} takes no world-frame disturbance")

        def _update(self, context, discrete_state):
            """The periodic update: `step` under the control and, when the optional ``disturbance`` port is
            connected (or fixed), its world-frame force (unconnected: none)."""
            state, control = self._state(context), self._input(context)
            if self.disturbance_size and self.get_input_port(1).HasValue(context):
                external = self.world_force_model(self.get_input_port(1).Eval(context))
                discrete_state.set_value(self.step(state, control, external))
            else:
                discrete_state.set_value(self.step(state, control))

        symbolic_reason = "the discrete update is implicit (Newton iterations) and has no symbolic form"

        force_rule = "midpoint"
        """How `step` applies the controls: held over the step, at its midpoint (2.7)."""
        force_depends_on_velocity = False
        """Whether F depends on ξ (damping): the nodal force rule refuses such vehicles."""
        force_depends_on_configuration = True
        """Whether F depends on g (gravity, wind): when not, DMOC's node equations do not read g."""
        force_is_control = False
        """Whether F(g, ξ, c) = c: a control per dimension and no other force (Prop. 2's fully actuated case)."""
        control_affine = False
        """Whether F(g, ξ, c) = Σ_i u_i f^i(φ) + f_ext(g, ξ) with control directions f^i that depend on the
        control parameters φ only, and f_ext on neither u nor φ (Sec. 2.7; Props. 3–4): `control_covectors`."""

        def control_covectors(self, *parameters) -> np.ndarray:
            """The control directions f^i(φ) as the columns of a (k, inputs) matrix (Sec. 2.7), for a
            `control_affine` vehicle; without control parameters they are constant, F(e, 0, u) − F(e, 0, 0).
            A vehicle with control parameters defines it, and ``control_covector_derivatives`` (2.43)."""
            if not self.control_affine:
                raise TypeError(f"{self.get_name()}'s force is not control-affine (control_affine is False)")
            if self.control_parameter_names or parameters:
                raise NotImplementedError(f"{self.get_name()} has control parameters but no control_covectors")
            identity, rest = self.group.identity(), np.zeros(self.group.dim)
            zero = np.zeros(len(self.control_names))
            unforced = self.body_force(identity, rest, zero)[0]
            return np.stack([self.body_force(identity, rest, e)[0] - unforced for e in np.eye(len(zero))], -1)

        def control_covector_derivatives(self, *parameters) -> np.ndarray:
            """∂f^i/∂φ_j as a (k, inputs, parameters) array [entry, covector i, parameter j] (2.43)."""
            raise NotImplementedError(f"{self.get_name()} has no control parameters")

        def force_terms(
            self, g: ArrayLike, xi: ArrayLike, control: ArrayLike
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            """(F (..., k), ∂F/∂g (..., k, n, n), ∂F/∂ξ (..., k, k), ∂F/∂c (..., k, m)): the body force
            (Sec. 2.7) at configurations g, velocities ξ and control vectors c, and its derivatives with
            respect to the entries of g, to ξ and to c. Leading batch axes broadcast; floats, complex
            numbers (complex-step derivatives) and AutoDiffXd entries (subclasses)."""
            raise NotImplementedError

        def body_force(
            self, g: ArrayLike, xi: ArrayLike, control: ArrayLike
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """(F, dF/dδ, dF/dξ): the body force and its derivatives along g·exp(δ) and in ξ, from
            `force_terms` (the force model of the integrator, `LieGroupIntegrator.step`)."""
            F, dF_dg, dF_dxi, _ = self.force_terms(np.asarray(g), np.asarray(xi), np.asarray(control))
            return F, self.group.unchecked.left_derivative(np.asarray(g), dF_dg), dF_dxi

        def continuous_dynamics(self, g: ArrayLike, xi: ArrayLike, control: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
            """(ġ, ξ̇) of the forced Euler–Poincaré equations (2.3), ġ = g ξ̂ and 𝕀ξ̇ = ad_ξᵀ 𝕀ξ + F(g, ξ, u),
            with this vehicle's force model: the continuous reference for its discrete update."""
            force, _, _ = self.body_force(g, xi, control)
            I = self.integrator.inertia
            return g @ self.group.hat(xi), self.integrator.inertia_inv @ (self.group.ad(xi).T @ (I @ xi) + force)

        def initial_state(
            self, configuration: ArrayLike | None = None, velocity: ArrayLike | None = None
        ) -> np.ndarray:
            """The state vector for configuration g (default identity) and body velocity ν (default 0)."""
            g = (
                self.group.identity()
                if configuration is None
                else self.group.checked_element(configuration, "configuration")
            )
            nu = np.zeros(self.group.dim) if velocity is None else self.group.checked_algebra(velocity, "velocity")
            if g.ndim != 2 or nu.ndim != 1:
                raise ValueError(f"one state at a time: configuration {g.shape}, velocity {nu.shape}")
            return np.concatenate([_entries(np.asarray(g).ravel()), _entries(nu)])

        # ------------------------------------------------------------------ local coordinates
        @property
        def tangent_size(self) -> int:
            """2k: the length of δ = (δ_g, δ_ν) in `retract` and `local` (k = group.dim)."""
            return 2 * self.group.dim

        def retract(self, state: ArrayLike, delta: ArrayLike, map: str | None = None) -> np.ndarray:
            """state ⊕ δ = (g·τ(δ_g), ν + δ_ν), δ = (δ_g, δ_ν) ∈ R^{2k}, with τ the vehicle's map (or ``map``,
            "cay" or "exp"; Sec. 2.2.2): a state on the group for any δ (floats or AutoDiffXd)."""
            state, g = self._element_of(state, "state")
            delta, k = self._delta_argument(delta), self.group.dim
            moved = g @ self._chart(map, self.map)(delta[:k])
            return np.concatenate([_entries(moved.ravel()), _entries(self.velocity(state) + delta[k:])])

        def local(self, state: ArrayLike, reference: ArrayLike, map: str | None = None) -> np.ndarray:
            """state ⊖ reference = (τ⁻¹(g_ref⁻¹ g), ν − ν_ref): the δ with ``retract(reference, δ) == state``,
            the inverse of `retract` while the relative rotation stays below a half turn (τ⁻¹ = cay⁻¹ takes
            floats and AutoDiffXd; exp⁻¹ = log floats only)."""
            state, g = self._element_of(state, "state")
            reference, g_ref = self._element_of(reference, "reference")
            relative = self.group.inverse(g_ref) @ g
            return np.concatenate(
                [
                    _entries(self._chart(map, self.map).inv(relative)),
                    _entries(self.velocity(state) - self.velocity(reference)),
                ]
            )

        def step(
            self, state: ArrayLike, control: ArrayLike | None = None, external: ForceModel | None = None
        ) -> np.ndarray:
            """One step of the discrete dynamics outside a Diagram: the next state vector. The state's
            configuration must be a group element to `lie.MEMBERSHIP_TOLERANCE` (perturb it with `retract`).

            ``external`` (default none) is an additional force model ``(g, xi) -> (F, dF/dδ, dF/dξ)``
            (body covectors, as `body_force` returns) summed with the vehicle's own over the step, e.g. a
            disturbance (`Helicopter.world_force_model`)."""
            state = self._state_argument(state)
            force = self.force_model(self._control(control), external)
            g_next, nu_next, _ = self.integrator.step(self.configuration(state), self.velocity(state), force)
            return np.concatenate([g_next.ravel(), nu_next])

        def force_model(self, control: ArrayLike, external: ForceModel | None = None) -> ForceModel:
            """The integrator's force model ``(g, xi) -> (F, dF/dδ, dF/dξ)`` under the held ``control`` (one
            vector, or one per state of a batch): `body_force`, plus ``external`` (a force model of the same
            kind) when given."""
            if external is None:
                return lambda g, xi: self.body_force(g, xi, control)

            def force(g, xi):
                return tuple(a + b for a, b in zip(self.body_force(g, xi, control), external(g, xi)))

            return force

    return LieGroupVehicle


LieGroupVehicle = LieGroupVehicle_(float)


def applied_force_terms(
    g: ArrayLike, xi: ArrayLike, control: ArrayLike, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """`force_terms` of a vehicle whose control is its body force, F = c (every direction actuated, no other
    force), on a group of n×n matrices."""
    k = np.shape(control)[-1]
    batch, dtype, dF_dg, dF_dxi, dF_dc = force_arrays(g, xi, control, k, n, k)
    dF_dc[...] = np.eye(k)
    return np.broadcast_to(control, batch + (k,)).astype(dtype), dF_dg, dF_dxi, dF_dc


def force_arrays(
    g: ArrayLike, xi: ArrayLike, control: ArrayLike, k: int, n: int, m: int
) -> tuple[tuple[int, ...], np.dtype, np.ndarray, np.ndarray, np.ndarray]:
    """(batch shape, scalar type, zero ∂F/∂g, zero ∂F/∂ξ, zero ∂F/∂c) for `force_terms` of a vehicle on a
    k-dimensional group of n×n matrices with m controls, at the broadcast of the arguments."""
    batch = np.broadcast_shapes(np.shape(g)[:-2], np.shape(xi)[:-1], np.shape(control)[:-1])
    dtype = np.result_type(np.asarray(g), np.asarray(xi), np.asarray(control), np.float64)
    return (
        batch,
        dtype,
        np.zeros(batch + (k, n, n), dtype),
        np.zeros(batch + (k, k), dtype),
        np.zeros(batch + (k, m), dtype),
    )
