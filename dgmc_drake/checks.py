"""The argument checks every package uses: numbers, arrays, time steps, segment counts, inertias.

Each public function and constructor checks its arguments here, so a caller gets one `ValueError` that
names the argument, its value or shape and what was expected, never a broadcasting error from deep
inside numpy. Object arrays (pydrake `AutoDiffXd` or `symbolic.Expression` entries) are checked for
shape only.
"""

import math
import numbers

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression, Variable

from dgmc_drake.limits import MAX_MAGNITUDE, MAX_SEGMENTS, MIN_TIME_STEP

SYMBOLIC_TYPES = (Expression, Variable)
"""Drake's symbolic scalar types."""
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
    if np.issubdtype(array.dtype, np.bool_) or not (
        np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)
    ):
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


ALGEBRA_TOLERANCE = 1e-9
"""Largest entry of X − hat(vee(X)) accepted for an algebra matrix X, relative to max(1, max |X|)."""


def in_algebra(X, name, hat, vee, group_name):
    """Refuses a matrix (batch) X that is not in the Lie algebra: its part off the span of the basis,
    X − hat(vee(X)), exceeds `ALGEBRA_TOLERANCE` · max(1, max |X|) (a `ValueError` naming it). Object
    arrays are checked by their values; symbolic entries are not checked."""
    values = numeric_values(X)
    if values is None or values.size == 0:
        return X
    scale = max(1.0, float(np.max(np.abs(values))))
    off = float(np.max(np.abs(values - hat(vee(values)))))
    if off > ALGEBRA_TOLERANCE * scale:
        raise ValueError(
            f"{name} with shape {X.shape} is not in the Lie algebra of {group_name}: its part off the algebra "
            f"(e.g. a non-skew rotation block or a nonzero bottom row) is {off:.3g} "
            f"(tolerance {ALGEBRA_TOLERANCE:g} x max(1, max |{name}|))"
        )
    return X


def is_symbolic(array):
    """True if an object array holds any `symbolic.Expression` or `Variable` entry."""
    return array.dtype == object and any(isinstance(e, SYMBOLIC_TYPES) for e in array.flat)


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


def moderate(array, name):
    """A float array whose entries are finite and at most `limits.MAX_MAGNITUDE` in magnitude (a state,
    a pose or a velocity given as input), or a `ValueError` naming it; other arrays pass unchanged."""
    values = np.asarray(array)
    if values.dtype.kind in "fiu" and values.size:
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name} must be finite, got an array of shape {values.shape} holding NaN or inf")
        largest = float(np.max(np.abs(values)))
        if largest > MAX_MAGNITUDE:
            raise ValueError(f"{name} must have entries of magnitude at most {MAX_MAGNITUDE:g}, got {largest:g}")
    return array


def finite(value, name):
    """A finite real number (anything ``float`` takes) as a float, or a `ValueError` naming it."""
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a number, got {str(value)[:40]}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number}")
    return number


def positive(value, name):
    """A positive finite real number of at most `limits.MAX_MAGNITUDE` as a float, or a `ValueError`
    naming it."""
    try:
        finite = not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(value)
    except OverflowError:  # an int too large for a float
        finite = False
    if not finite or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {str(value)[:40]}")
    if value > MAX_MAGNITUDE:
        raise ValueError(f"{name} must be at most {MAX_MAGNITUDE:g}, got {value!r}")
    return float(value)


def time_step(value, name="h"):
    """A time step: a `positive` number of at least `limits.MIN_TIME_STEP`, or a `ValueError` naming it."""
    value = positive(value, name)
    if value < MIN_TIME_STEP:
        raise ValueError(f"{name} must be at least {MIN_TIME_STEP:g} s, got {value:g}")
    return value


def nonnegative(value, name, shape=None):
    """A finite number ≥ 0 as a float or, with ``shape``, an array broadcast to ``shape`` whose entries
    are all finite and ≥ 0 (a copy); otherwise a `ValueError` naming it."""
    try:
        array = np.asarray(value, dtype=float)
        array = array if shape is None else np.broadcast_to(array, shape).copy()
    except (TypeError, ValueError, OverflowError):
        raise ValueError(
            f"{name} must be a number{'' if shape is None else f' or an array of shape {shape}'}, got {str(value)[:40]}"
        ) from None
    if (shape is None and array.ndim) or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
    return float(array) if shape is None else array


def inertia(value, dim, name="inertia"):
    """A symmetric positive definite (dim, dim) float matrix with entries of magnitude at most
    `limits.MAX_MAGNITUDE`, or a `ValueError` naming it."""
    matrix = as_array(value, name)
    if matrix.dtype == object or matrix.shape != (dim, dim):
        raise ValueError(f"{name} must be a ({dim}, {dim}) float matrix, got shape {matrix.shape}")
    if np.abs(matrix).max() > MAX_MAGNITUDE:
        raise ValueError(
            f"{name} must have entries of magnitude at most {MAX_MAGNITUDE:g}, got {np.abs(matrix).max():g}"
        )
    if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=1e-12 * np.abs(matrix).max()):
        raise ValueError(f"{name} must be symmetric, got {matrix.tolist()}")
    smallest = np.linalg.eigvalsh(matrix).min()
    if smallest <= 0:
        raise ValueError(f"{name} must be positive definite, but has eigenvalue {smallest:.6g}: {matrix.tolist()}")
    return matrix


def positive_integer(value, name):
    """A positive int, or a `ValueError` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def segments(value, name="N", minimum=2):
    """A number of trajectory segments or steps: an int in [minimum, `limits.MAX_SEGMENTS`], or a
    `ValueError` naming it (before anything of that size is allocated)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {value}")
    if value > MAX_SEGMENTS:
        raise ValueError(f"{name} must be at most {MAX_SEGMENTS} (the limit on trajectory segments), got {value}")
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
