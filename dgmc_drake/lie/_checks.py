"""Argument checks shared by the Lie-group maps.

Every public map checks its arguments here, so a caller gets one `ValueError` that names the
argument, its shape and what was expected, never a broadcasting error from deep inside numpy.
Object arrays (pydrake `AutoDiffXd` or `symbolic.Expression` entries) are checked for shape only.
"""

import math
import numbers

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression, Variable

_SYMBOLIC_TYPES = (Expression, Variable)
_SCALAR_TYPES = (AutoDiffXd, Expression, Variable, numbers.Real)


def as_array(value, name):
    """Returns `value` as a float array, or as an object array if it holds Drake scalars."""
    try:
        array = np.asarray(value)
    except Exception as error:  # ragged lists and the like
        raise ValueError(f"{name}: cannot be read as an array ({error})") from None
    if array.dtype == object:
        for entry in array.flat:
            if not isinstance(entry, _SCALAR_TYPES) or isinstance(entry, bool):
                raise ValueError(
                    f"{name} with shape {array.shape} holds an entry of type {type(entry).__name__}; "
                    "expected real numbers, AutoDiffXd or symbolic.Expression"
                )
        return array
    if np.issubdtype(array.dtype, np.bool_) or not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise ValueError(f"{name}: expected real numbers, got dtype {array.dtype}")
    array = array.astype(float, copy=False)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} with shape {array.shape} holds NaN or infinite entries")
    return array


def vector(value, name, dim):
    """An array of shape (..., dim)."""
    array = as_array(value, name)
    if array.ndim < 1 or array.shape[-1] != dim:
        raise ValueError(f"{name} must have shape (..., {dim}), got shape {array.shape}")
    return array


def square(value, name, dim):
    """An array of shape (..., dim, dim)."""
    array = as_array(value, name)
    if array.ndim < 2 or array.shape[-2:] != (dim, dim):
        raise ValueError(f"{name} must have shape (..., {dim}, {dim}), got shape {array.shape}")
    return array


def is_symbolic(array):
    """True if an object array holds any `symbolic.Expression` or `Variable` entry."""
    return array.dtype == object and any(isinstance(e, _SYMBOLIC_TYPES) for e in array.flat)


def numeric_only(array, name, function):
    """Refuses symbolic entries for maps whose closed forms branch on the angle."""
    if is_symbolic(array):
        raise TypeError(
            f"{function}: {name} holds symbolic.Expression entries, but {function} branches on the "
            "rotation angle (small-angle series) and cannot be evaluated symbolically; use the Cayley "
            "map (cay, dcay, dcay_inv, D_dcay_inv) or the truncated series (dexp_series, "
            "dexp_inv_series, D_dexp_inv_series) in symbolic programs"
        )


def float_only(array, name, function):
    """Refuses any object array, for generic maps built on scipy/numpy linear algebra."""
    if array.dtype == object:
        raise TypeError(
            f"{function}: {name} holds Drake scalar objects, but this map is computed with "
            "numpy/scipy linear algebra on floats only"
        )


def positive(value, name):
    """A positive finite real number as a float, or a `ValueError` naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def positive_integer(value, name):
    """A positive int, or a `ValueError` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def fraction(value, name):
    """A real number in [0, 1] as a float, or a `ValueError` naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}")
    return float(value)


def values_and_jacobian(array, size):
    """(float values (n,), Jacobian (n, size)) of a flat array of floats and AutoDiffXd entries carrying
    ``size`` derivatives; floats and AutoDiffXd without derivatives get zero rows."""
    entries = np.asarray(array, dtype=object).reshape(-1)
    values = np.array([e.value() if isinstance(e, AutoDiffXd) else float(e) for e in entries])
    jacobian = np.zeros((len(entries), size))
    for row, e in enumerate(entries):
        if isinstance(e, AutoDiffXd) and len(e.derivatives()):
            jacobian[row] = e.derivatives()
    return values, jacobian


def numeric_values(array):
    """Float values of an array of floats and AutoDiffXd entries, or None if it holds symbolic entries."""
    array = np.asarray(array)
    if array.dtype != object:
        return array
    if is_symbolic(array):
        return None
    return np.vectorize(lambda e: e.value() if isinstance(e, AutoDiffXd) else float(e), otypes=[float])(array)
