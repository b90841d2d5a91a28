"""Structure-preserving discrete mechanics: the forced Lie-group LDAP integrator (Sec. 2.3, 2.7) and the
discrete reduced nonholonomic LDAP integrator (Sec. 3.3)."""

from dgmc_drake.mechanics.lie_group import (
    ConvergenceError,
    LieGroupIntegrator,
    no_force,
)
from dgmc_drake.mechanics.nonholonomic import NonholonomicIntegrator, NonholonomicModel

__all__ = [
    "ConvergenceError",
    "LieGroupIntegrator",
    "NonholonomicIntegrator",
    "NonholonomicModel",
    "no_force",
]
