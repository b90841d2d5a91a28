"""Structure-preserving discrete mechanics: the forced Lie-group LDAP integrator (Sec. 2.3, 2.7) and the
discrete reduced nonholonomic LDAP integrator (Sec. 3.3)."""

from dgmc_drake.mechanics.lie_group import (
    ConvergenceError,
    LieGroupIntegrator,
    check_fraction,
    check_inertia,
    check_positive,
    check_positive_integer,
    no_force,
)
from dgmc_drake.mechanics.nonholonomic import NonholonomicIntegrator, NonholonomicModel

__all__ = [
    "ConvergenceError",
    "LieGroupIntegrator",
    "NonholonomicIntegrator",
    "NonholonomicModel",
    "check_fraction",
    "check_inertia",
    "check_positive",
    "check_positive_integer",
    "no_force",
]
