"""A discrete DMOC trajectory and its conversions: arrays, Drake trajectories, re-simulation.

Layout (force rule "midpoint", Sec. 2.4.2, the rule of `LieGroupIntegrator`): N segments of length h,
configurations g_0..g_N at the nodes t_k = k h, and per segment k (the interval [t_k, t_{k+1})) the
segment velocity ξ_k (g_{k+1} = g_k τ(h ξ_k)) and the control vector c_k, whose force acts at the
segment's midpoint g_k τ(h ξ_k / 2) and is split equally onto its two nodes.

A continuous control signal: hold c_k constant on [t_k, t_{k+1}) (a zero-order hold,
`controls_piecewise`). That is exactly the signal the vehicle's LeafSystem samples at t_k and holds
over the step, so simulating the vehicle with it reproduces the trajectory to the integrator's
tolerance. The hold preserves each segment's impulse h c_k; a linear interpolation between segment
values does not, and re-simulates only to first order.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial, PiecewisePose

from dgmc_drake.mechanics import LieGroupIntegrator


@dataclass
class DiscreteTrajectory:
    """g (N+1, n, n), xi (N, k), controls (N, m) — the vehicle's full control vector per segment —
    and the time step h. ``controls[:, j]`` follows ``vehicle.control_names[j]``."""

    g: np.ndarray
    xi: np.ndarray
    controls: np.ndarray
    h: float

    @property
    def N(self):
        return len(self.xi)

    @property
    def time(self):
        """t_0..t_N."""
        return self.h * np.arange(self.N + 1)

    @property
    def duration(self):
        return self.h * self.N

    def node_velocities(self, vehicle):
        """ν_0..ν_N: the node velocities whose momenta 𝕀ν_k the segments exchange (ν_0 = ξ(0), ν_N = ξ(T)),
        by the midpoint-rule Legendre transforms of ``vehicle`` (its map and force model)."""
        integrator = _integrator(vehicle, self.h)
        tau = integrator.tau
        nu = []
        for k in range(self.N):
            g_mid = self.g[k] @ tau(self.h / 2 * self.xi[k])
            F = vehicle.body_force(g_mid, self.xi[k], self.controls[k])[0]
            leaving = tau.d_inv(self.h * self.xi[k]).T @ (integrator.inertia @ self.xi[k]) - self.h / 2 * F
            nu.append(integrator.inertia_inv @ leaving)
            if k == self.N - 1:
                arriving = tau.d_inv(-self.h * self.xi[k]).T @ (integrator.inertia @ self.xi[k]) + self.h / 2 * F
                nu.append(integrator.inertia_inv @ arriving)
        return np.array(nu)

    def resimulate(self, vehicle, initial_velocity):
        """(g, ν) at the nodes from stepping ``vehicle``'s integrator from (g_0, ν_0) with the controls
        held per segment: an independent check of a solution (the optimiser never calls it)."""
        integrator = _integrator(vehicle, self.h)
        g, nu = [self.g[0]], [np.asarray(initial_velocity, dtype=float)]
        for control in self.controls:
            g_next, nu_next, _ = integrator.step(g[-1], nu[-1], lambda g_, xi_, c=control: vehicle.body_force(g_, xi_, c))
            g.append(g_next)
            nu.append(nu_next)
        return np.array(g), np.array(nu)

    def poses(self, vehicle):
        """The node configurations as Drake `RigidTransform`s (SE(2) in the plane z = 0)."""
        return [vehicle.pose(g) for g in self.g]

    def to_piecewise_pose(self, vehicle):
        """A Drake `PiecewisePose` through the node poses (linear in position, geodesic in rotation)."""
        return PiecewisePose.MakeLinear(list(self.time), self.poses(vehicle))

    def controls_piecewise(self):
        """The zero-order hold of the segment controls as a Drake `PiecewisePolynomial` (see module
        docstring): value c_k on [t_k, t_{k+1})."""
        samples = np.vstack([self.controls, self.controls[-1:]]).T
        return PiecewisePolynomial.ZeroOrderHold(self.time, samples)


def _integrator(vehicle, h):
    """The vehicle's integrator at time step h (a free-time solution has its own h)."""
    own = vehicle.integrator
    if h == own.h:
        return own
    return LieGroupIntegrator(own.group, own.inertia, h, own.tau.name, own.tolerance, own.max_iterations)
