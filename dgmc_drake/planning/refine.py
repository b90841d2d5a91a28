"""Deprecated: the former name of `dgmc_drake.planning.path_optimization` (`refine_plan`, `plan_guess`)."""

import warnings

from dgmc_drake.planning.path_optimization import *  # noqa: F403
from dgmc_drake.planning.path_optimization import __all__  # noqa: F401

warnings.warn(
    "dgmc_drake.planning.refine is now dgmc_drake.planning.path_optimization", DeprecationWarning, stacklevel=2
)
