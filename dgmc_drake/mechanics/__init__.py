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

_MOVED = {
    "check_positive": "positive",
    "check_positive_integer": "positive_integer",
    "check_fraction": "fraction",
    "check_inertia": "inertia",
}


def __getattr__(name):
    """The argument checks' former names here, now in `dgmc_drake.checks` (a `DeprecationWarning`)."""
    if name in _MOVED:
        import warnings

        from dgmc_drake import checks

        warnings.warn(
            f"dgmc_drake.mechanics.{name} is now dgmc_drake.checks.{_MOVED[name]}", DeprecationWarning, stacklevel=2
        )
        return getattr(checks, _MOVED[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
