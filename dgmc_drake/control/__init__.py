"""Closed loop on the group (thesis Ch. 2's discrete dynamics as the plant): `TangentLqr` about an
equilibrium or a trim, `Tvlqr` along a trajectory and `DmocMpc` re-solving DMOC every period: Drake
`LeafSystem`s in the vehicles' local coordinates (`linearize`, `retract`, `local`); `OrnsteinUhlenbeckForce`, a seeded
gust or current for the
vehicles' ``disturbance`` input."""

from dgmc_drake.control.disturbances import OrnsteinUhlenbeckForce
from dgmc_drake.control.lqr import TangentLqr, Tvlqr, check_stabilizable
from dgmc_drake.control.mpc import DmocMpc, MpcSolve

__all__ = ["DmocMpc", "MpcSolve", "OrnsteinUhlenbeckForce", "TangentLqr", "Tvlqr", "check_stabilizable"]
