"""Closed loop on the group (thesis Ch. 2's discrete dynamics as the plant): `TangentLqr` about an
equilibrium or a trim and `Tvlqr` along a trajectory, Drake `LeafSystem`s in the vehicles' local
coordinates (`linearize`, `retract`, `local`)."""

from dgmc_drake.control.lqr import TangentLqr, Tvlqr, check_stabilizable

__all__ = ["TangentLqr", "Tvlqr", "check_stabilizable"]
