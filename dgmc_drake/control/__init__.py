"""Closed loop on the group (thesis Ch. 2's discrete dynamics as the plant): `TangentLqr` about an
equilibrium or a trim and `Tvlqr` along a trajectory, Drake `LeafSystem`s in the vehicles' local
coordinates (`linearize`, `retract`, `local`); `OrnsteinUhlenbeckForce`, a seeded gust or current for the
vehicles' ``disturbance`` input."""

from dgmc_drake.control.disturbances import OrnsteinUhlenbeckForce
from dgmc_drake.control.lqr import TangentLqr, Tvlqr, check_stabilizable

__all__ = ["OrnsteinUhlenbeckForce", "TangentLqr", "Tvlqr", "check_stabilizable"]
