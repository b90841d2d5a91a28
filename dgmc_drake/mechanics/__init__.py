"""Structure-preserving discrete mechanics: the forced Lie-group LDAP integrator (Sec. 2.3, 2.7)."""

from dgmc_drake.mechanics.lie_group import ConvergenceError, LieGroupIntegrator, check_inertia, check_positive, no_force

__all__ = ["ConvergenceError", "LieGroupIntegrator", "check_inertia", "check_positive", "no_force"]
