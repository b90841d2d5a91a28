"""A discrete DMOC trajectory and its conversions: arrays, Drake trajectories, re-simulation.

Layout, force rule "midpoint" (Sec. 2.4.2, the rule of `LieGroupIntegrator`): N segments of length h,
configurations g_0..g_N at the nodes t_k = k h, and per segment k (the interval [t_k, t_{k+1})) the
segment velocity ξ_k (g_{k+1} = g_k τ(h ξ_k)) and the control vector c_k, whose force acts at the
segment's midpoint g_k τ(h ξ_k / 2) and is split equally onto its two nodes.

A continuous control signal: hold c_k constant on [t_k, t_{k+1}) (a zero-order hold,
`controls_piecewise`). That is exactly the signal the vehicle's LeafSystem samples at t_k and holds
over the step, so simulating the vehicle with it reproduces the trajectory to the integrator's
tolerance. The hold preserves each segment's impulse h c_k; a linear interpolation between segment
values does not, and re-simulates only to first order.

Force rule "galerkin" (`dgmc_drake.mechanics.galerkin`, order 2s): controls c_0..c_N at the nodes and
their first-order hold, the linear interpolation between node values, as the continuous signal (the
Galerkin forces are evaluated on exactly that signal at the Gauss stages). ``internal`` holds each
segment's internal node vectors β (N, s − 1, k).

Force rule "nodal" ((2.39), the rule of the indirect method, Prop. 2–3): controls c_0..c_N at the
nodes, each an impulse h F(g_k, c_k) applied at t_k. Its continuous signal is the impulse-preserving
hold: c_k on [t_k − h/2, t_k + h/2], with the end values doubled on their half intervals ([0, h/2] and
[T − h/2, T]) so that every node's impulse h c_k is kept.

The time step. A trajectory's ``h`` is the step it was solved at: T/N for ``DmocProblem(...,
duration=T)`` and the solved value for a free final time, not necessarily the vehicle's own ``h``. A
vehicle stepping at another h (its `simulate`, its LeafSystem's periodic update) does not reproduce the
trajectory from its controls. `resimulate` always steps at the trajectory's h; for the rest, build the
vehicle at that step (`vehicle_at_step`, or `DmocSolution.vehicle`), or check it (`check_vehicle`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydrake.trajectories import PiecewisePolynomial, PiecewisePose

from dgmc_drake import checks
from dgmc_drake.mechanics import LieGroupIntegrator
from dgmc_drake.mechanics.galerkin import GalerkinIntegrator, hold_force

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence
    from typing import Any

    from numpy.typing import ArrayLike
    from pydrake.math import RigidTransform

    from dgmc_drake.mechanics.galerkin import GalerkinScheme
    from dgmc_drake.vehicles import LieGroupVehicle, VehicleSystem

RESIMULATION_TOLERANCE = 1e-6
"""Largest `DiscreteTrajectory.endpoint_error` a solution counts as reaching its goal with, by default."""


@dataclass
class DiscreteTrajectory:
    """g (N+1, n, n), xi (N, k), controls — the vehicle's full control vector per segment, (N, m), or
    per node under the nodal rule, (N+1, m) — the time step h and the force rule ("midpoint", "nodal",
    or "held": controls held over each step of a `DiscreteUpdateProblem`). ``controls[:, j]``
    follows ``vehicle.control_names[j]``. ``h`` is the step the trajectory was solved at, which may
    differ from ``vehicle.h`` (module docstring: `vehicle_at_step`, `check_vehicle`)."""

    g: np.ndarray
    xi: np.ndarray
    controls: np.ndarray
    h: float
    force_rule: str = "midpoint"
    internal: np.ndarray = None

    @property
    def stages(self) -> int | None:
        """The Galerkin rule's s (from ``internal``), None under the other rules."""
        return None if self.internal is None else self.internal.shape[1] + 1

    @property
    def N(self) -> int:
        return len(self.xi)

    @property
    def time(self) -> np.ndarray:
        """t_0..t_N."""
        return self.h * np.arange(self.N + 1)

    @property
    def duration(self) -> float:
        return self.h * self.N

    def vehicle_at_step(self, vehicle: VehicleSystem) -> VehicleSystem:
        """``vehicle`` itself if it steps at this trajectory's h, else a new vehicle of the same model
        (`parameters()`) and name stepping at h, whose `simulate` and LeafSystem reproduce a midpoint-rule
        trajectory from its controls (`resimulate` covers the other rules)."""
        return vehicle if steps_at(vehicle, self.h) else rebuilt_vehicle(vehicle, self.h)

    def check_vehicle(self, vehicle: VehicleSystem) -> VehicleSystem:
        """Raises `StepMismatchError` if ``vehicle.h`` is not this trajectory's h (the controls would be
        held over steps of another length); returns ``vehicle`` otherwise."""
        if not steps_at(vehicle, self.h):
            raise StepMismatchError(
                f"vehicle {vehicle.get_name()!r} steps at h = {vehicle.h!r} s, the trajectory was solved at "
                f"h = {self.h!r} s: use solution.vehicle() or trajectory.vehicle_at_step(vehicle)"
            )
        return vehicle

    def resimulate(self, vehicle: LieGroupVehicle, initial_velocity: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(g, ν) at the nodes from stepping ``vehicle``'s integrator from (g_0, ν_0) with the controls
        (held per segment, or as node impulses under the nodal rule): an independent check of a
        solution, the optimiser never calls it. It steps at the trajectory's h, whatever ``vehicle.h``.
        ν_k is the node velocity (momentum 𝕀ν_k arriving at node k, after its impulse under the nodal
        rule), so ν_N is to be compared with ξ(T)."""
        integrator = _integrator(vehicle, self.h)
        g, nu = [self.g[0]], [np.asarray(initial_velocity, dtype=float)]
        if self.force_rule == "midpoint":
            for control in self.controls:
                g_next, nu_next, _ = integrator.step(
                    g[-1], nu[-1], lambda g_, xi_, c=control: vehicle.body_force(g_, xi_, c)
                )
                g.append(g_next)
                nu.append(nu_next)
            return np.array(g), np.array(nu)
        if self.force_rule == "galerkin":
            if self.internal is None:
                raise ValueError(
                    "resimulate: a 'galerkin' trajectory needs its internal nodes (N, s − 1, k), "
                    "which give the rule's s; got internal=None"
                )
            own = vehicle.integrator
            integrator = GalerkinIntegrator(own.group, own.inertia, self.h, self.stages, own.tau.name)
            for k in range(self.N):
                force = hold_force(vehicle.body_force, integrator.scheme, self.controls[k], self.controls[k + 1])
                g_next, nu_next, _, _ = integrator.step(g[-1], nu[-1], force)
                g.append(g_next)
                nu.append(nu_next)
            return np.array(g), np.array(nu)
        if self.force_rule != "nodal":
            raise ValueError(
                f"resimulate covers the midpoint, galerkin and nodal rules, not {self.force_rule!r} "
                "(a DiscreteUpdateProblem trajectory: step the vehicle itself, vehicle.simulate)"
            )
        # Nodal rule: at node k the impulse h F(g_k, c_k) joins the arriving momentum; the integrator's
        # Newton solve without force then gives the leaving segment velocity ξ_k.
        rest = np.zeros(integrator.group.dim)
        momentum = integrator.inertia @ nu[0]
        for k in range(self.N):
            momentum = momentum + self.h * vehicle.body_force(g[-1], rest, self.controls[k])[0]
            g_next, nu_next, _ = integrator.step(g[-1], integrator.inertia_inv @ momentum)
            g.append(g_next)
            momentum = integrator.inertia @ nu_next
            nu.append(
                integrator.inertia_inv @ (momentum + self.h * vehicle.body_force(g_next, rest, self.controls[k + 1])[0])
            )
        return np.array(g), np.array(nu)

    def endpoint_error(
        self, vehicle: LieGroupVehicle, initial_velocity: ArrayLike, goal: Sequence[ArrayLike | None]
    ) -> float:
        """max(|g_N − g_goal|∞, |ν_N − ξ(T)|∞) after `resimulate`: the goal missed when the vehicle's own
        integrator replays the controls, a check independent of the optimiser's constraints. Either entry
        of ``goal`` = (g(T), ξ(T)) may be None (free)."""
        if isinstance(goal, (str, bytes)) or len(goal) != 2:
            raise ValueError(f"goal must be a (configuration, velocity) pair, got {str(goal)[:40]}")
        group = vehicle.group
        g_goal = None if goal[0] is None else checks.square(goal[0], "goal configuration", group.n)
        xi_goal = None if goal[1] is None else checks.vector(goal[1], "goal velocity", group.dim)
        g, nu = self.resimulate(vehicle, initial_velocity)
        errors = [0.0]
        if g_goal is not None:
            errors.append(float(np.abs(g[-1] - g_goal).max()))
        if xi_goal is not None:
            errors.append(float(np.abs(nu[-1] - xi_goal).max()))
        return max(errors)

    def poses(self, vehicle: VehicleSystem) -> list[RigidTransform]:
        """The node configurations as Drake `RigidTransform`s (SE(2) in the plane z = 0)."""
        return [vehicle.pose(g) for g in self.g]

    def to_piecewise_pose(self, vehicle: VehicleSystem) -> PiecewisePose:
        """A Drake `PiecewisePose` through the node poses (linear in position, geodesic in rotation)."""
        return PiecewisePose.MakeLinear(list(self.time), self.poses(vehicle))

    def controls_piecewise(self, vehicle: VehicleSystem | None = None) -> PiecewisePolynomial:
        """The impulse-preserving hold of the controls as a Drake `PiecewisePolynomial` (see the module
        docstring): c_k on [t_k, t_{k+1}) (midpoint rule), the half-shifted hold (nodal rule), or the
        first-order hold through the node controls (Galerkin rule). A vehicle's LeafSystem reproduces the
        trajectory from it only if it steps at the trajectory's h: given ``vehicle``, that is checked
        first (`check_vehicle`)."""
        if vehicle is not None:
            self.check_vehicle(vehicle)
        if self.force_rule == "galerkin":
            return PiecewisePolynomial.FirstOrderHold(self.time, self.controls.T)
        if self.force_rule in ("midpoint", "held"):
            samples = np.vstack([self.controls, self.controls[-1:]]).T
            return PiecewisePolynomial.ZeroOrderHold(self.time, samples)
        breaks = np.concatenate([[0.0], self.time[:-1] + self.h / 2, [self.duration]])
        values = self.controls.copy()
        values[[0, -1]] *= 2
        return PiecewisePolynomial.ZeroOrderHold(breaks, np.vstack([values, values[-1:]]).T)


class StepMismatchError(ValueError):
    """A vehicle stepping at another h than the trajectory it is to reproduce."""


def steps_at(vehicle: VehicleSystem, h: float) -> bool:
    """Whether ``vehicle.h`` is the step h (to rounding: T/N computed twice)."""
    return abs(float(vehicle.h) - float(h)) <= 1e-12 * max(abs(float(h)), 1e-300)


def rebuilt_vehicle(vehicle: VehicleSystem, h: float, parameters: Mapping[str, Any] | None = None) -> VehicleSystem:
    """A new vehicle of ``vehicle``'s class and name from ``parameters`` (default its `parameters()`, the
    constructor's keywords) with the time step h."""
    parameters = vehicle.parameters() if parameters is None else parameters
    if "h" not in parameters:
        raise ValueError(
            f"vehicle {vehicle.get_name()!r}: its parameters() have no 'h', so it cannot be rebuilt at h = {h!r}"
        )
    fresh = type(vehicle)(**{**parameters, "h": float(h)})
    fresh.set_name(vehicle.get_name())
    return fresh


def straight_internal(scheme: GalerkinScheme, xi: ArrayLike) -> np.ndarray:
    """Internal node vectors β (N, s − 1, k) of the straight chart curve θ(t) = t ξ_k: β_j = (j/s) ξ_k."""
    xi = np.asarray(xi, dtype=float)
    return scheme.nodes[1:-1][None, :, None] * xi[:, None, :]


def _integrator(vehicle, h):
    """The vehicle's integrator at time step h (a free-time solution has its own h)."""
    own = vehicle.integrator
    if h == own.h:
        return own
    return LieGroupIntegrator(own.group, own.inertia, h, own.tau.name, own.tolerance, own.max_iterations)
