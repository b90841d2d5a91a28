"""Vehicles, each a Drake LeafSystem whose discrete update is its structure-preserving integrator.

`RigidBody` (SO(3)), `Boat` (SE(2)), `Helicopter` (SE(3)), `PointMass` (Rᵈ), and the nonholonomic `Car`
and `Snakeboard` (S¹ × S¹ × SE(2)); see each class for its state layout and ports. All are
TemplateSystems over float and AutoDiffXd only (`ToAutoDiffXd()`, `Linearize`; `ToSymbolic` and symbolic
input to `step` raise `SymbolicNotSupported`); `RigidBody_` etc. are the templates. Each has
`retract(state, delta)` and `local(state, reference)`, exact inverses, for perturbing and differencing
states on the group (`VehicleSystem`).
"""

from dgmc_drake.vehicles._lie_group_vehicle import LieGroupVehicle
from dgmc_drake.vehicles._nonholonomic_vehicle import NonholonomicVehicle
from dgmc_drake.vehicles._vehicle_system import SymbolicNotSupported, VehicleSystem
from dgmc_drake.vehicles.boat import Boat, Boat_
from dgmc_drake.vehicles.car import Car, Car_
from dgmc_drake.vehicles.helicopter import Helicopter, Helicopter_
from dgmc_drake.vehicles.point_mass import PointMass, PointMass_
from dgmc_drake.vehicles.rigid_body import RigidBody, RigidBody_
from dgmc_drake.vehicles.snakeboard import Snakeboard, Snakeboard_

__all__ = [
    "VehicleSystem",
    "SymbolicNotSupported",
    "LieGroupVehicle",
    "NonholonomicVehicle",
    "RigidBody",
    "Boat",
    "Helicopter",
    "PointMass",
    "Car",
    "Snakeboard",
    "RigidBody_",
    "Boat_",
    "Helicopter_",
    "PointMass_",
    "Car_",
    "Snakeboard_",
]
