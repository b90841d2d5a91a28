"""Lie groups of the thesis (Ch. 2, Sec. 2.6): SO(3), SE(2), SE(3) and general matrix subgroups.

``SO3``, ``SE2``, ``SE3`` are ready instances, ``Translations(d)`` is Rᵈ; ``MatrixGroup(basis)`` builds any other.
All share the interface of `LieGroup` (hat, vee, exp, log, cay, cay_inv, dexp, dexp_inv, dcay, dcay_inv,
D_dexp_inv, D_dcay_inv, Ad, ad, ad_star, the truncated series, and ``tau("cay"|"exp")``); see
`dgmc_drake.lie.group` for conventions and which scalar types each map accepts.
"""

from dgmc_drake.lie.drake_conversions import (
    from_rigid_transform,
    from_rotation_matrix,
    to_rigid_transform,
    to_rotation_matrix,
)
from dgmc_drake.lie.group import MEMBERSHIP_TOLERANCE, TAU_MAPS, LieGroup, TauMap, UncheckedMaps, UncheckedTau
from dgmc_drake.lie.interpolation import geodesic, quadratic, quadratic_curve
from dgmc_drake.lie.matrix_group import MatrixGroup
from dgmc_drake.lie.se2 import SE2, SpecialEuclidean2
from dgmc_drake.lie.se3 import SE3, SpecialEuclidean3
from dgmc_drake.lie.so3 import SO3, SpecialOrthogonal3
from dgmc_drake.lie.translations import Translations

__all__ = [
    "SO3",
    "SE2",
    "SE3",
    "MatrixGroup",
    "LieGroup",
    "TauMap",
    "UncheckedMaps",
    "UncheckedTau",
    "TAU_MAPS",
    "MEMBERSHIP_TOLERANCE",
    "SpecialOrthogonal3",
    "SpecialEuclidean2",
    "SpecialEuclidean3",
    "Translations",
    "geodesic",
    "quadratic",
    "quadratic_curve",
    "to_rotation_matrix",
    "from_rotation_matrix",
    "to_rigid_transform",
    "from_rigid_transform",
]
